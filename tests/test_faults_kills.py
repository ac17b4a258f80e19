"""Fault suite, killed writers: `adfa train-night`, `vpr-night index` and `query` and `adfa predict`, each
SIGKILLed half-way through one of its file writes in a real child process, or out of disk space, then run again:
the rerun (or the resumed run) ends with the files of a run that never failed, and no temporaries."""

import dataclasses
import json
import shutil
import signal
from pathlib import Path

import pytest
import torch
from depth_fixtures import make_day_run, write_day_night
from kill_fixtures import output_files, python_child, run_killed, run_out_of_space
from vpr_fixtures import write_traverse

from adfa.cli import main as adfa_main
from adfa.core.fileio import TEMP_MARK, load_checkpoint, state_digest
from adfa.core.paths import expand
from adfa.core.runs import RunDir
from adfa.train_day.config import PROFILES as DAY_PROFILES
from vpr_night.cli import main as vpr_main
from vpr_night.recall_summary import PATH_FIELDS

pytestmark = pytest.mark.usefixtures("one_thread")


def _litter(folder):
    return [p for p in folder.rglob("*") if TEMP_MARK in p.name]


def _final_weights(run) -> tuple[dict, str]:
    """(meta, state digest) of a night-encoder run's last checkpoint."""
    state, meta = load_checkpoint(RunDir(run).latest_checkpoint(), "night-encoder")
    return meta, state_digest(state)


def _named(path: Path, out: Path) -> str:
    path, out = path.resolve(), out.resolve()
    return path.relative_to(out).as_posix() if path.is_relative_to(out) else path.name


# the fields of each record that name a path relative to the record's folder (adfa.core.paths.portable)
RECORDED_PATHS = {"predict.json": ("model", "source"), "descriptors.json": ("traverse",),
                  "index.json": ("traverse",), "matches.json": PATH_FIELDS}


@dataclasses.dataclass
class Command:
    """A writer's command line and what its unbroken run wrote."""

    prog: str                   # "adfa" or "vpr_night"
    argv: list[str]             # without the output
    out_flag: str               # --out or --workdir
    clean: Path                 # the output of an unbroken run
    start: Path | None = None   # what the output holds before the run (copied), else nothing

    def args(self, out: Path) -> list[str]:
        if self.start is not None and not out.exists():
            shutil.copytree(self.start, out)
        return [*self.argv, self.out_flag, str(out)]

    def run(self, out: Path, *extra: str) -> int:
        return (adfa_main if self.prog == "adfa" else vpr_main)([*self.args(out), *extra])

    def result(self, out: Path):
        """What a rerun must equal: a run's last weights, another output's files (the paths the records name
        relative to themselves read back: inside the output relative to it, else by name, since a copied start
        is not where it was written)."""
        if self.argv[0] == "train-night":
            return _final_weights(out)
        files = output_files(out)
        for name, data in files.items():
            fields = RECORDED_PATHS.get(Path(name).name, ())
            if fields:
                record = json.loads(data)
                files[name] = {**record, **{k: _named(expand(record[k], (out / name).parent), out)
                                            for k in fields if k in record}}
        return files


def _killed_then_rerun(tmp_path, command: Command, writer, at, path_arg=0, match="", again=()) -> Path:
    out = tmp_path / "out"
    run_killed(command.prog, command.args(out), writer, at, path_arg, match)
    assert _litter(out)
    assert command.run(out, *again) == 0
    assert not _litter(out) and command.result(out) == command.result(command.clean)
    return out


@pytest.fixture(scope="module")
def day_night(tmp_path_factory):
    """A day run (untrained tiny weights) and day and night traverses."""
    root = tmp_path_factory.mktemp("night")
    day, night = write_day_night(root)
    return root, day.path, night.path, make_day_run(root / "day-run", DAY_PROFILES["tiny"])


@pytest.fixture(scope="module")
def night_run(day_night):
    """A tiny train-night run."""
    root, day, night, day_run = day_night
    command = Command("adfa", [str(a) for a in ["train-night", "--day-model", day_run, "--day", day, "--night",
                                                night, "--profile", "tiny"]], "--out", root / "clean")
    assert command.run(command.clean) == 0
    return command


@pytest.mark.parametrize("kill_at", [1, 2])
def test_train_night_killed_mid_checkpoint_resumes_to_the_unbroken_runs_weights(tmp_path, night_run, kill_at):
    """The tiny profile checkpoints at steps 2 and 4 (the last): SIGKILL half-way through writing either."""
    out = _killed_then_rerun(tmp_path, night_run, ("torch", "save"), kill_at, path_arg=1, again=["--resume"])
    assert [p.name for p in RunDir(out).checkpoint_dir.iterdir()] == ["step-00000004.pt"]
    assert torch.equal(*(load_checkpoint(RunDir(r).latest_checkpoint(), "night-encoder")[0]["night_encoder"]
                         ["conv1.weight"] for r in (out, night_run.clean)))
    assert [r["step"] for r in RunDir(out).records("loss_d")] == [2, 4]


def test_train_night_killed_mid_log_line_resumes_with_every_step_logged(tmp_path, night_run):
    """A log line cut short (step 4's: a full disk, a crash) is skipped, and the steps logged after it on
    resuming are read."""
    out = tmp_path / "run"
    proc = python_child(f"""
        import json, os, signal
        from adfa.cli import main
        from adfa.core.runs import RunDir
        real = RunDir.log

        def dying(self, record):
            if record["step"] == 4:
                with open(self.log_path, "a") as f:
                    f.write(json.dumps(record)[:20])
                os.kill(os.getpid(), signal.SIGKILL)
            real(self, record)

        RunDir.log = dying
        main({night_run.args(out)!r})
    """)
    assert proc.wait() == -signal.SIGKILL, proc.stderr.read()
    assert not (out / "log.jsonl").read_text().endswith("\n")
    assert night_run.run(out, "--resume") == 0
    assert RunDir(out).records("loss_d") == RunDir(night_run.clean).records("loss_d")
    assert [r["step"] for r in RunDir(out).records("loss_d")] == [2, 4]


@pytest.fixture(scope="module")
def indexing(tmp_path_factory):
    """`vpr-night index` of a day street traverse, run once unbroken (beside it the night traverse)."""
    root = tmp_path_factory.mktemp("street")
    write_traverse(root / "day", 20, spacing_m=2.0)
    write_traverse(root / "night", 8, spacing_m=4.0, night=True, offset_m=1.0)
    command = Command("vpr_night", ["index", "--traverse", str(root / "day"), *STREET], "--workdir",
                      root / "indexed")
    assert command.run(command.clean) == 0
    return command


@pytest.fixture(scope="module")
def querying(indexing):
    """`vpr-night query` of the night street traverse on that index, run once unbroken."""
    root = indexing.clean.parent
    command = Command("vpr_night", ["query", "--traverse", str(root / "night"), *STREET], "--workdir",
                      root / "queried", start=indexing.clean)
    assert command.run(command.clean) == 0
    return command


STREET = ["--profile", "tiny", "--size", "64", "64", "--method", "obj-c5", "--batch-size", "4"]
JSON_WRITE = ("pathlib", "Path.write_bytes")   # write_json's bytes, into atomic_path's temporary
CSV_WRITE = ("pandas", "DataFrame.to_csv")


@pytest.mark.parametrize(("writer", "path_arg", "match", "at"), [
    (JSON_WRITE, 0, "descriptors.partial.json", 2),   # mid extraction: two of five batches done
    (JSON_WRITE, 0, "descriptors.json", 1),           # descriptors.npy in place, its record not yet
    (CSV_WRITE, 1, "frames.csv", 1),
    (("faiss", "write_index"), 1, "index.faiss", 1),
    (JSON_WRITE, 0, "index.json", 1),
])
def test_vpr_index_killed_mid_write_then_rerun_equals_a_clean_run(tmp_path, indexing, writer, path_arg, match,
                                                                  at):
    _killed_then_rerun(tmp_path, indexing, writer, at, path_arg, match)


@pytest.mark.parametrize(("writer", "path_arg", "match"), [
    (JSON_WRITE, 0, "descriptors.partial.json"), (CSV_WRITE, 1, "matches.csv"), (JSON_WRITE, 0, "matches.json")])
def test_vpr_query_killed_mid_write_then_rerun_equals_a_clean_run(tmp_path, querying, writer, path_arg, match):
    _killed_then_rerun(tmp_path, querying, writer, 1, path_arg, match)


def test_an_index_killed_while_replacing_an_older_cache_does_not_poison_it(tmp_path, indexing):
    """Killed between moving new descriptors into place and recording them, over a cache of other frames:
    a rerun for the older frames recomputes them instead of finding a cache that disagrees with its record."""
    index, out = indexing, tmp_path / "w"
    assert index.run(out, "--first-n", "12") == 0
    first = output_files(out)
    run_killed("vpr_night", index.args(out), JSON_WRITE, 1, 0, "descriptors.json")
    assert index.run(out, "--first-n", "12") == 0
    assert output_files(out) == first


@pytest.fixture(scope="module")
def predicted(day_night):
    """`adfa predict` on the night traverse (four images), in batches of two."""
    root, _, night, day_run = day_night
    command = Command("adfa", ["predict", "--model", str(day_run), "--traverse", str(night), "--batch-size", "2"],
                      "--out", root / "predicted")
    assert command.run(command.clean) == 0
    return command


@pytest.mark.parametrize(("writer", "path_arg", "match", "at"), [
    (JSON_WRITE, 0, "predict.json", 1),
    (("numpy", "save"), 0, ".npy", 2),          # the second image's depth
    (("cv2", "imwrite"), 0, ".png", 1),         # the first image's PNG, which marks it done
    (("cv2", "imwrite"), 0, ".png", 4),         # the last one
])
def test_predict_killed_mid_write_then_rerun_equals_a_clean_run(tmp_path, predicted, writer, path_arg, match, at):
    _killed_then_rerun(tmp_path, predicted, writer, at, path_arg, match)


@pytest.mark.parametrize(("command", "max_bytes", "refused", "again"), [
    ("indexing", 100_000, "obj-c5/index/descriptors.partial.npy", []),
    ("predicted", 5_000, "2000.npy", []),                     # 40 x 60 float32 depths: 9.7 kB
    ("night_run", 300_000, "checkpoints/step-00000002.pt", ["--resume"]),
])
def test_a_full_disk_names_the_file_and_the_rerun_equals_a_clean_run(tmp_path, request, command, max_bytes,
                                                                      refused, again):
    command, out = request.getfixturevalue(command), tmp_path / "out"
    err = run_out_of_space(command.prog, command.args(out), max_bytes)
    assert f"{out / refused}: could not be written (" in err and not _litter(out)
    assert command.run(out, *again) == 0
    assert command.result(out) == command.result(command.clean)
