"""Shipped weights (issue 13): float16 networks in a run folder any command reads, relative day models, a
manifest of sha256 digests; the format is pinned here so that later refactors keep loading it."""

import dataclasses
import json
import shutil
from pathlib import Path

import pytest
import torch
from depth_fixtures import make_day_run, make_night_run

from adfa.core.errors import UserError
from adfa.core.fileio import load_checkpoint, save_checkpoint, write_json
from adfa.core.runs import RunDir
from adfa.inference.manifest import verify_manifest, write_manifest
from adfa.inference.predictor import load_predictor
from adfa.inference.weights import export_weights
from adfa.nets.resnet import ResNetEncoder
from adfa.train_day.config import PROFILES


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    root = tmp_path_factory.mktemp("w")
    day_run = make_day_run(root / "runs" / "md2-day", dataclasses.replace(PROFILES["tiny"], poses="vo"))
    night_run = make_night_run(root / "runs" / "adfa", day_run)
    weights = root / "weights"
    export_weights(day_run, weights / "md2-day")
    export_weights(night_run, weights / "adfa", day_model="../md2-day")
    write_manifest(weights, ["md2-day", "adfa"], {"command": "test", "town": {"profile": "tiny", "seed": 0}})
    return day_run, night_run, weights


def test_format_is_plain_float16_state_dicts(shipped):
    _, _, weights = shipped
    (day_ckpt,) = (weights / "md2-day" / "checkpoints").glob("step-*.pt")
    payload = torch.load(day_ckpt, weights_only=True)
    assert set(payload) == {"kind", "meta_json", "state", "sha256"} and payload["kind"] == "day-depth"
    assert set(payload["state"]) == {"day_encoder", "depth_decoder"}  # no optimiser, schedule or RNG
    floats = [v for net in payload["state"].values() for v in net.values() if v.is_floating_point()]
    assert floats and all(v.dtype == torch.float16 for v in floats)
    (night_ckpt,) = (weights / "adfa" / "checkpoints").glob("step-*.pt")
    night = torch.load(night_ckpt, weights_only=True)
    assert set(night["state"]) == {"night_encoder"}  # the discriminators are not shipped
    info = json.loads((weights / "adfa" / "run.json").read_text())
    assert info["kind"] == "night-encoder" and info["inputs"]["day_model"] == "../md2-day"


def test_shipped_weights_predict_as_the_runs_do(shipped):
    day_run, night_run, weights = shipped
    images = torch.rand(2, 3, 64, 64)
    for run, shipped_run in ((day_run, weights / "md2-day"), (night_run, weights / "adfa")):
        ours, theirs = load_predictor(shipped_run).predict_depth(images), load_predictor(run).predict_depth(images)
        assert torch.allclose(ours, theirs, rtol=5e-3)  # float16 rounding of the weights only
    day, night = load_predictor(weights / "md2-day"), load_predictor(weights / "adfa")
    assert not torch.allclose(day.predict_depth(images), night.predict_depth(images))
    assert isinstance(night.encoder, ResNetEncoder)


def test_manifest_catches_a_damaged_file(shipped, tmp_path):
    _, _, weights = shipped
    manifest = verify_manifest(weights)
    assert set(manifest["files"]) == {"md2-day/run.json", "adfa/run.json",
                                      *(str(p.relative_to(weights)) for p in weights.rglob("*.pt"))}
    copy = tmp_path / "copy"
    shutil.copytree(weights, copy)
    (ckpt,) = (copy / "adfa" / "checkpoints").glob("*.pt")
    data = bytearray(ckpt.read_bytes())
    data[-100] ^= 0xFF
    ckpt.write_bytes(bytes(data))
    with pytest.raises(UserError, match="sha256 differs"):
        verify_manifest(copy)


def test_export_refuses_other_runs(tmp_path, shipped):
    day_run, night_run, _ = shipped
    with pytest.raises(UserError, match="need `day_model`"):
        export_weights(night_run, tmp_path / "a")
    run = RunDir(tmp_path / "cg")
    run.start("cyclegan", {}, {}, 0, False, preprocessing=None, profile="tiny")
    with pytest.raises(UserError, match="a 'cyclegan' run"):
        export_weights(run.path, tmp_path / "b")
    empty = RunDir(tmp_path / "empty")
    write_json(empty.info_path, {"kind": "day-depth", "config": {}})
    with pytest.raises(UserError, match="no checkpoint yet"):
        export_weights(empty.path, tmp_path / "c")



def test_export_names_no_machine_folder_among_the_settings(tmp_path):
    """A day run trained from a local --pretrained file: the export's run.json and checkpoint name it relative
    to the weights, and the weights load without reading it."""
    pretrained = tmp_path / "models" / "resnet18.pth"
    pretrained.parent.mkdir()
    pretrained.write_bytes(b"not read by the export")
    config = dataclasses.replace(PROFILES["tiny"], poses="vo")
    run = make_day_run(tmp_path / "runs" / "md2-day", config)
    info = json.loads((run / "run.json").read_text())
    write_json(run / "run.json", {**info, "config": {**info["config"], "pretrained": str(pretrained)}})
    (ckpt,) = (run / "checkpoints").glob("*.pt")
    state, meta = load_checkpoint(ckpt, "day-depth")
    save_checkpoint(ckpt, "day-depth", state, {**meta, "config": {**meta["config"], "pretrained": str(pretrained)}})
    out = tmp_path / "weights" / "md2-day"
    written = export_weights(run, out)
    recorded = json.loads((out / "run.json").read_text())["config"]["pretrained"]
    assert recorded == "../../models/resnet18.pth" and str(tmp_path) not in (out / "run.json").read_text()
    _, shipped_meta = load_checkpoint(written, "day-depth")
    assert shipped_meta["config"]["pretrained"] == recorded
    assert load_predictor(out).predict_depth(torch.rand(1, 3, 64, 64)).shape[-2:] == (64, 64)

SHIPPED = Path(__file__).resolve().parent.parent / "weights" / "reference"
# The shipped files' sha256, pinned: a change to any of them (re-export, retraining, another format) fails
# here, since every binary stays in the history and they are committed once.
PINNED = {
    "adfa/checkpoints/step-00007000.pt": "e35c661118efcf0c29daea10d1ee8b1e045e821f4e4b3daa6a9f440c20c9dd2b",
    "adfa/run.json": "c99d68e6a3bdd0ab405492bde5964c786e2f805720b2aa833f564ba6eff25251",
    "md2-day/checkpoints/step-00004000.pt": "3573e0c0b898cce6a18783e289673cc0b39b3e0fdb203d55bfe2f1fa5de4f9ca",
    "md2-day/run.json": "8869650cc24d37d16e3123b0a324360f1adfdef8039a8675a4317d05aeb4df83",
}


def test_the_shipped_reference_weights_are_pinned_and_load_as_runs():
    manifest = verify_manifest(SHIPPED)  # every file present with its recorded sha256
    assert {name: entry["sha256"] for name, entry in manifest["files"].items()} == PINNED
    assert sum(entry["bytes"] for entry in manifest["files"].values()) <= 60e6
    assert manifest["town"] == {"profile": "reference", "seed": 0}
    images = torch.rand(1, 3, 64, 128)
    depths = {}
    for name, kind in (("md2-day", "day-depth"), ("adfa", "night-encoder")):
        (ckpt,) = (SHIPPED / name / "checkpoints").glob("step-*.pt")
        payload = torch.load(ckpt, weights_only=True)
        assert payload["kind"] == kind
        assert all(v.dtype == torch.float16 for net in payload["state"].values() for v in net.values()
                   if v.is_floating_point())
        predictor = load_predictor(SHIPPED / name)
        assert predictor.input_size == (64, 128)
        depths[name] = predictor.predict_depth(images)
        assert torch.isfinite(depths[name]).all() and (depths[name] > 0).all()
    assert not torch.allclose(depths["md2-day"], depths["adfa"])  # F_n is not F_d
