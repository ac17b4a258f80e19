"""Fault suite, killed writers: `adfa train-night`, `vpr-night index` and `query` and `adfa predict`, each
SIGKILLed half-way through one of its file writes in a real child process, then run again: the rerun (or the
resumed run) ends with the files of a run that was never killed, and no temporaries."""

import pytest
import torch
from depth_fixtures import make_day_run, write_day_night
from kill_fixtures import run_killed

from adfa.cli import main as adfa_main
from adfa.fileio import TEMP_MARK, load_checkpoint, state_digest
from adfa.runs import RunDir
from adfa.train_day.config import PROFILES as DAY_PROFILES

pytestmark = pytest.mark.usefixtures("one_thread")


def _litter(folder):
    return [p for p in folder.rglob("*") if TEMP_MARK in p.name]


@pytest.fixture(scope="module")
def day_night(tmp_path_factory):
    """A day run (untrained tiny weights), day and night traverses and an unbroken tiny train-night run."""
    root = tmp_path_factory.mktemp("night")
    day, night = write_day_night(root)
    day_run = make_day_run(root / "day-run", DAY_PROFILES["tiny"])
    argv = ["train-night", "--day-model", day_run, "--day", day.path, "--night", night.path, "--profile", "tiny"]
    argv = [str(a) for a in argv]
    assert adfa_main([*argv, "--out", str(root / "clean")]) == 0
    return argv, root / "clean"


@pytest.mark.parametrize("kill_at", [1, 2])
def test_train_night_killed_mid_checkpoint_resumes_to_the_unbroken_runs_weights(tmp_path, day_night, kill_at):
    """The tiny profile checkpoints at steps 2 and 4 (the last): SIGKILL half-way through writing either."""
    argv, clean = day_night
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
