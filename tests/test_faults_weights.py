"""Fault suite, shipped weights: `adfa export-weights` never destroys a run nor mixes two exports, checks its
inputs before writing, and a weights folder that a manifest lists loads only as shipped."""

import dataclasses
import json
import shutil

import pytest
import torch
from depth_fixtures import make_day_run, make_night_run
from kill_fixtures import hold_lock, output_files

from adfa.cli import main as adfa_main
from adfa.core.errors import UserError
from adfa.core.fileio import TEMP_MARK, save_checkpoint
from adfa.core.locks import lock_path
from adfa.inference.manifest import write_manifest
from adfa.inference.predictor import load_predictor
from adfa.inference.weights import export_weights
from adfa.train_day.config import PROFILES


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    day = make_day_run(root / "md2-day", dataclasses.replace(PROFILES["tiny"], poses="vo"))
    return day, make_night_run(root / "adfa", day)


@pytest.fixture(scope="module")
def shipped(runs, tmp_path_factory):
    """weights/{md2-day,adfa} exported from `runs`, with a manifest."""
    weights = tmp_path_factory.mktemp("shipped") / "weights"
    export_weights(runs[0], weights / "md2-day")
    export_weights(runs[1], weights / "adfa", day_model="../md2-day")
    write_manifest(weights, ["md2-day", "adfa"], {"command": "test"})
    return weights


def export(*argv):
    return adfa_main(["export-weights", *map(str, argv)])


def test_export_never_writes_into_around_or_over_a_run(runs, tmp_path, capsys):
    day, night = runs
    before = {run: output_files(run) for run in runs}
    for out, message in ((day, "is the --run folder"), (day / "exported", "lies inside the --run folder"),
                         (day.parent, "lies inside --out"), (night, "holds a 'night-encoder' training run")):
        assert export("--run", day, "--out", out, "--overwrite") == 2
        assert message in capsys.readouterr().err
    export_weights(day, tmp_path / "dm")
    assert export("--run", night, "--out", day, "--day-model", tmp_path / "dm", "--overwrite") == 2
    assert "holds a 'day-depth' training run; export-weights never overwrites a run" in capsys.readouterr().err
    assert {run: output_files(run) for run in runs} == before
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    assert export("--run", day, "--out", tmp_path / "other") == 2
    assert "not empty and not exported weights (holds notes.txt)" in capsys.readouterr().err
    assert output_files(tmp_path / "other") == {"notes.txt": b"mine"}


def test_exported_weights_are_replaced_only_with_overwrite(runs, tmp_path, capsys):
    day, night = runs
    out = tmp_path / "w" / "md2-day"
    assert export("--run", day, "--out", out) == 0
    first = output_files(out)
    assert export("--run", day, "--out", out) == 2
    assert "already holds exported weights" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        adfa_main(["export-weights", "--help"])
    assert "--overwrite" in capsys.readouterr().out
    assert output_files(out) == first
    assert export("--run", day, "--out", out, "--overwrite") == 0
    assert output_files(out).keys() == first.keys()
    (out / "predictions.npz").write_bytes(b"x")  # something the export did not write: not replaced
    assert export("--run", day, "--out", out, "--overwrite") == 2
    assert "holds predictions.npz" in capsys.readouterr().err


@pytest.mark.parametrize(("day_model", "message"), [
    ("../no-such", r"--day-model \.\./no-such \(relative to --out\): .*no-such: not a run folder"),
    ("../adfa-old", r"adfa-old holds a 'night-encoder' run; a night encoder's day model is a 'day-depth'"),
    (".", "lies inside --out, which the export replaces"),
])
def test_a_night_export_checks_its_day_model_before_writing(runs, tmp_path, capsys, day_model, message):
    day, night = runs
    export_weights(night, tmp_path / "adfa-old", day_model=str(day))
    assert export("--run", night, "--out", tmp_path / "adfa", "--day-model", day_model) == 2
    assert capsys.readouterr().err.count("\n") == 1
    with pytest.raises(UserError, match=message):
        export_weights(night, tmp_path / "adfa", day_model=day_model)
    assert not (tmp_path / "adfa").exists() and not lock_path(tmp_path / "adfa", folder=False).exists()


def test_an_export_that_fails_leaves_the_old_weights_and_no_staging(runs, tmp_path, monkeypatch):
    day, _ = runs
    out = tmp_path / "md2-day"
    export_weights(day, out)
    before = output_files(out)

    def full_disk(*_):
        raise UserError(f"{out}: could not be written (No space left on device)")

    monkeypatch.setattr("adfa.inference.weights.save_checkpoint", full_disk)
    with pytest.raises(UserError, match="No space left"):
        export_weights(day, out, overwrite=True)
    assert output_files(out) == before
    assert [p.name for p in tmp_path.iterdir() if TEMP_MARK in p.name] == []
    monkeypatch.undo()
    killed = tmp_path / f".md2-day{TEMP_MARK}abc"  # the staging folder of a killed export
    (killed / "checkpoints").mkdir(parents=True)
    (killed / "run.json").write_text("{}")
    export_weights(day, out, overwrite=True)
    assert not killed.exists() and output_files(out).keys() == before.keys()


def test_a_second_export_into_the_same_out_is_refused_while_one_runs(runs, tmp_path, capsys):
    day, night = runs
    out = tmp_path / "w" / "adfa"
    out.parent.mkdir()
    holder = hold_lock(out, folder=False)
    try:
        assert export("--run", night, "--out", out, "--day-model", str(day)) == 2
        err = capsys.readouterr().err
        assert f"{out}: in use by another process" in err and "--wait" in err
        assert not out.exists()
    finally:
        holder.kill()
        holder.wait()
    assert export("--run", night, "--out", out, "--day-model", str(day)) == 0
    assert json.loads((out / "run.json").read_text())["kind"] == "night-encoder"


def test_a_modified_shipped_folder_does_not_load(shipped, tmp_path, capsys):
    copy = tmp_path / "weights"
    shutil.copytree(shipped, copy)
    images = torch.rand(1, 3, 64, 64)
    load_predictor(copy / "adfa").predict_depth(images)  # as shipped: loads
    info = json.loads((copy / "md2-day" / "run.json").read_text())
    info["config"]["pose_unit_m"] = 2.0
    (copy / "md2-day" / "run.json").write_text(json.dumps(info))
    for name in ("md2-day", "adfa"):  # the night model loads its day model: checked too
        with pytest.raises(UserError, match=r"md2-day/run.json: sha256 differs from .*manifest.json"):
            load_predictor(copy / name)
    assert adfa_main(["predict", "--model", str(copy / "md2-day"), "--images", str(tmp_path),
                      "--out", str(tmp_path / "p")]) == 2
    assert "md2-day/run.json: sha256 differs" in capsys.readouterr().err
    shutil.copy2(shipped / "md2-day" / "run.json", copy / "md2-day" / "run.json")
    (ckpt,) = (copy / "adfa" / "checkpoints").glob("*.pt")
    swapped = torch.load(ckpt, weights_only=True)["state"]
    save_checkpoint(ckpt, "night-encoder", {"night_encoder": {k: v * 0 for k, v in swapped["night_encoder"].items()}},
                    {"step": 2})
    with pytest.raises(UserError, match=f"{ckpt}: sha256 differs"):
        load_predictor(copy / "adfa")
    shutil.copy2(shipped / "adfa" / "checkpoints" / ckpt.name, ckpt)
    save_checkpoint(ckpt.with_name("step-99999999.pt"), "night-encoder", swapped, {"step": 99999999})
    with pytest.raises(UserError, match="step-99999999.pt: not listed in .*manifest.json"):
        load_predictor(copy / "adfa")
    ckpt.with_name("step-99999999.pt").unlink()
    load_predictor(copy / "adfa")
    (copy / "manifest.json").unlink()  # no manifest: nothing is claimed, nothing checked
    (copy / "md2-day" / "run.json").write_text(json.dumps(info))
    assert load_predictor(copy / "md2-day").input_size == (64, 64)


def test_export_refuses_a_folder_that_a_manifest_lists(shipped, runs, tmp_path, capsys):
    copy = tmp_path / "weights"
    shutil.copytree(shipped, copy)
    before = output_files(copy)
    assert export("--run", runs[0], "--out", copy / "md2-day", "--overwrite") == 2
    assert f"shipped weights listed in {copy / 'manifest.json'}" in capsys.readouterr().err
    assert output_files(copy) == before
