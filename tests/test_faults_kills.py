"""Fault suite, killed writers: `adfa train-night`, `vpr-night index` and `query` and `adfa predict`, each
SIGKILLed half-way through one of its file writes in a real child process, then run again: the rerun (or the
resumed run) ends with the files of a run that was never killed, and no temporaries."""

import shutil
import signal

import pytest
import torch
from depth_fixtures import make_day_run, write_day_night
from kill_fixtures import output_files, python_child, run_killed
from test_vpr_helpers import write_traverse

from adfa.cli import main as adfa_main
from adfa.fileio import TEMP_MARK, load_checkpoint, state_digest
from adfa.runs import RunDir
from adfa.train_day.config import PROFILES as DAY_PROFILES
from adfa.training.checkpoints import step_records
from vpr_night.cli import main as vpr_main

pytestmark = pytest.mark.usefixtures("one_thread")


def _litter(folder):
    return [p for p in folder.rglob("*") if TEMP_MARK in p.name]


@pytest.fixture(scope="module")
def day_night(tmp_path_factory):
    """A day run (untrained tiny weights) and day and night traverses."""
    root = tmp_path_factory.mktemp("night")
    day, night = write_day_night(root)
    return root, day.path, night.path, make_day_run(root / "day-run", DAY_PROFILES["tiny"])


@pytest.fixture(scope="module")
def night_run(day_night):
    """The argv of a tiny train-night run and its unbroken run folder."""
    root, day, night, day_run = day_night
    argv = [str(a) for a in ["train-night", "--day-model", day_run, "--day", day, "--night", night, "--profile",
                             "tiny"]]
    assert adfa_main([*argv, "--out", str(root / "clean")]) == 0
    return argv, root / "clean"


@pytest.mark.parametrize("kill_at", [1, 2])
def test_train_night_killed_mid_checkpoint_resumes_to_the_unbroken_runs_weights(tmp_path, night_run, kill_at):
    """The tiny profile checkpoints at steps 2 and 4 (the last): SIGKILL half-way through writing either."""
    argv, clean = night_run
    out = tmp_path / "run"
    run_killed("adfa", [*argv, "--out", out], ("torch", "save"), kill_at, path_arg=1)
    run = RunDir(out)
    assert _litter(out) and (run.latest_checkpoint() is None if kill_at == 1 else
                             run.latest_checkpoint().name == "step-00000002.pt")
    assert adfa_main([*argv, "--out", str(out), "--resume"]) == 0
    assert [p.name for p in run.checkpoint_dir.iterdir()] == ["step-00000004.pt"] and not _litter(out)
    (state, meta), (want, want_meta) = (load_checkpoint(RunDir(r).latest_checkpoint(), "night-encoder")
                                        for r in (out, clean))
    assert meta == want_meta and state_digest(state) == state_digest(want)
    assert torch.equal(state["night_encoder"]["conv1.weight"], want["night_encoder"]["conv1.weight"])


def test_train_night_killed_mid_log_line_resumes_with_every_step_logged(tmp_path, night_run):
    """A log line cut short (step 4's: a full disk, a crash) is skipped, and the steps logged after it on
    resuming are read."""
    argv, clean = night_run
    out = tmp_path / "run"
    proc = python_child(f"""
        import json, os, signal
        from adfa.cli import main
        from adfa.runs import RunDir
        real = RunDir.log

        def dying(self, record):
            if record["step"] == 4:
                with open(self.log_path, "a") as f:
                    f.write(json.dumps(record)[:20])
                os.kill(os.getpid(), signal.SIGKILL)
            real(self, record)

        RunDir.log = dying
        main({[*argv, "--out", str(out)]!r})
    """)
    assert proc.wait() == -signal.SIGKILL, proc.stderr.read()
    assert not (out / "log.jsonl").read_text().endswith("\n")
    assert adfa_main([*argv, "--out", str(out), "--resume"]) == 0
    assert step_records(RunDir(out), "loss_d") == step_records(RunDir(clean), "loss_d")
    assert [r["step"] for r in step_records(RunDir(out), "loss_d")] == [2, 4]


@pytest.fixture(scope="module")
def street(tmp_path_factory):
    """Day and night street traverses, and the workdirs of an unbroken `vpr-night index` and then `query`."""
    root = tmp_path_factory.mktemp("street")
    write_traverse(root / "day", 20, spacing_m=2.0)
    write_traverse(root / "night", 8, spacing_m=4.0, night=True, offset_m=1.0)
    common = ["--profile", "tiny", "--size", "64", "64", "--method", "obj-c5", "--batch-size", "4"]
    index = ["index", "--traverse", str(root / "day"), *common]
    query = ["query", "--traverse", str(root / "night"), *common]
    assert vpr_main([*index, "--workdir", str(root / "indexed")]) == 0
    shutil.copytree(root / "indexed", root / "queried")
    assert vpr_main([*query, "--workdir", str(root / "queried")]) == 0
    return index, query, root


JSON_WRITE = ("pathlib", "Path.write_bytes")   # write_json's bytes, into atomic_path's temporary
CSV_WRITE = ("pandas", "DataFrame.to_csv")


@pytest.mark.parametrize(("writer", "path_arg", "match", "at"), [
    (JSON_WRITE, 0, "descriptors.partial.json", 2),   # mid extraction: two of five batches done
    (JSON_WRITE, 0, "descriptors.json", 1),           # descriptors.npy in place, its record not yet
    (CSV_WRITE, 1, "frames.csv", 1),
    (("faiss", "write_index"), 1, "index.faiss", 1),
    (JSON_WRITE, 0, "index.json", 1),
])
def test_vpr_index_killed_mid_write_then_rerun_equals_a_clean_run(tmp_path, street, writer, path_arg, match, at):
    index, _, root = street
    work = ["--workdir", str(tmp_path / "w")]
    run_killed("vpr_night", [*index, *work], writer, at, path_arg, match)
    assert _litter(tmp_path / "w")
    assert vpr_main([*index, *work]) == 0
    assert output_files(tmp_path / "w") == output_files(root / "indexed")


@pytest.mark.parametrize(("writer", "path_arg", "match"), [
    (JSON_WRITE, 0, "descriptors.partial.json"), (CSV_WRITE, 1, "matches.csv"), (JSON_WRITE, 0, "matches.json")])
def test_vpr_query_killed_mid_write_then_rerun_equals_a_clean_run(tmp_path, street, writer, path_arg, match):
    _, query, root = street
    shutil.copytree(root / "indexed", tmp_path / "w")
    work = ["--workdir", str(tmp_path / "w")]
    run_killed("vpr_night", [*query, *work], writer, 1, path_arg, match)
    assert _litter(tmp_path / "w")
    assert vpr_main([*query, *work]) == 0
    assert output_files(tmp_path / "w") == output_files(root / "queried")


def test_an_index_killed_while_replacing_an_older_cache_does_not_poison_it(tmp_path, street):
    """Killed between moving new descriptors into place and recording them, over a cache of other frames:
    a rerun for the older frames recomputes them instead of finding a cache that disagrees with its record."""
    index, _, root = street
    work = ["--workdir", str(tmp_path / "w")]
    assert vpr_main([*index, *work, "--first-n", "12"]) == 0
    first = output_files(tmp_path / "w")
    run_killed("vpr_night", [*index, *work], JSON_WRITE, 1, 0, "descriptors.json")
    assert vpr_main([*index, *work, "--first-n", "12"]) == 0
    assert output_files(tmp_path / "w") == first


@pytest.fixture(scope="module")
def predicted(day_night):
    """The argv of `adfa predict` on the night traverse (four images) and its unbroken output folder."""
    root, _, night, day_run = day_night
    argv = ["predict", "--model", str(day_run), "--traverse", str(night), "--batch-size", "2"]
    assert adfa_main([*argv, "--out", str(root / "predicted")]) == 0
    return argv, root / "predicted"


@pytest.mark.parametrize(("writer", "path_arg", "match", "at"), [
    (JSON_WRITE, 0, "predict.json", 1),
    (("numpy", "save"), 0, ".npy", 2),          # the second image's depth
    (("cv2", "imwrite"), 0, ".png", 1),         # the first image's PNG, which marks it done
    (("cv2", "imwrite"), 0, ".png", 4),         # the last one
])
def test_predict_killed_mid_write_then_rerun_equals_a_clean_run(tmp_path, predicted, writer, path_arg, match, at):
    argv, clean = predicted
    out = ["--out", str(tmp_path / "out")]
    run_killed("adfa", [*argv, *out], writer, at, path_arg, match)
    assert _litter(tmp_path / "out")
    assert adfa_main([*argv, *out]) == 0
    assert output_files(tmp_path / "out") == output_files(clean)
