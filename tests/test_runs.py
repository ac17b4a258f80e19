"""The run protocol (`adfa.core.runs`): start / resume / save / require_checkpoint, and run folders of earlier
versions."""

import json
import shutil
from pathlib import Path

import pytest
import torch

from adfa.core.errors import UserError
from adfa.core.runs import RunDir, upgrade_info, weights_source

WEIGHTS = Path(__file__).resolve().parents[1] / "weights" / "reference"
PRE = {"crop": None, "size": [64, 64], "resize": "area", "normalisation": "monodepth2"}


def _start(run, resume=False, **changes):
    parts = {"inputs": {"day": "day-train"}, "config": {"steps": 4}, "seed": 0, "preprocessing": PRE, **changes}
    run.start("night-encoder", parts["inputs"], parts["config"], parts["seed"], resume,
              preprocessing=parts["preprocessing"], profile="tiny")


def test_resume_trims_the_log_to_the_checkpoint_and_save_keeps_the_newest(tmp_path):
    run = RunDir(tmp_path / "run")
    _start(run)
    for step in (1, 2, 3):
        run.log({"step": step, "loss": step})
        if step < 3:
            run.save(step, {"w": torch.full((2,), float(step))}, keep=1)
    assert [p.name for p in run.checkpoint_dir.iterdir()] == ["step-00000002.pt"]
    with pytest.raises(UserError, match="pass --resume"):
        _start(run)
    for part, change, message in (("seed", 1, "another seed .changed: seed"),
                                  ("config", {"steps": 5}, "another config .changed: steps"),
                                  ("inputs", {"day": "other"}, "another inputs .changed: day"),
                                  ("preprocessing", {**PRE, "crop": "centre"}, "another preprocessing .changed: crop")):
        with pytest.raises(UserError, match=message):
            _start(run, resume=True, **{part: change})
    _start(run, resume=True)
    state, step = run.resume()
    assert step == 2 and torch.equal(state["w"], torch.full((2,), 2.0))
    assert [r["step"] for r in run.read_log()] == [1, 2]  # step 3 runs again


def test_resume_without_a_checkpoint_starts_over_and_require_checkpoint_says_so(tmp_path):
    run = RunDir(tmp_path / "run")
    _start(run)
    run.log({"step": 0, "val_abs_rel": 0.5})
    with pytest.raises(UserError, match="run: the night-encoder run has no checkpoint yet"):
        run.require_checkpoint()
    _start(run, resume=True)
    assert run.resume() == (None, 0) and run.read_log() == []


def test_the_shipped_weights_read_in_this_schema():
    day, night = RunDir(WEIGHTS / "md2-day").info(), RunDir(WEIGHTS / "adfa").info()
    assert day["config"]["steps"] == 4000
    assert day["inputs"] == {"split": None, "traverses": ["$VPR_NIGHT_DATA/town-reference/day-train"]}
    assert day["preprocessing"] == {"crop": None, "size": [64, 128], "resize": "area", "normalisation": "monodepth2"}
    assert night["inputs"]["day_model"] == "../md2-day" and night["config"]["adapt_stages"] == [3, 4, 5]
    assert "seed" not in night["config"] and night["seed"] == 0 and night["preprocessing"]["size"] == [64, 128]
    assert RunDir(WEIGHTS / "adfa").day_model() == WEIGHTS / "md2-day"
    # validation chose ADFA's step 7000 of 8000
    assert RunDir(WEIGHTS / "adfa").provenance() == "trained here on day-train + night-train for 56,000 samples"
    assert weights_source(WEIGHTS / "md2-day") == "trained here on day-train for 32,000 samples"


@pytest.mark.parametrize(("old", "inputs", "config", "size", "resize"), [
    ({"kind": "cyclegan", "config": {"day_model": "d", "day": "a", "night": "b", "input_size": [32, 64],
                                     "train": {"steps": 4, "seed": 3}}},
     {"day_model": "d", "day": "a", "night": "b"}, {"steps": 4}, [32, 64], "area"),
    ({"kind": "netvlad", "config": {"epochs": 1, "seed": 0, "size": [32, 64], "frames": ["f"], "validation": None,
                                    "vgg_weights": None}},
     {"frames": ["f"], "validation": None, "vgg_weights": None}, {"epochs": 1}, [32, 64], "area"),
    ({"kind": "monodepth2", "config": {"height": 96, "width": 320, "use_stereo": False, "encoder_layers": 18,
                                       "source": "/m", "depth_unit_m": 1.0, "preprocessing": {"resize": "lanczos"}}},
     {"source": "/m"}, {"height": 96, "width": 320, "use_stereo": False, "encoder_layers": 18, "depth_unit_m": 1.0},
     [96, 320], "lanczos"),
    ({"kind": "obj-c5-classifier", "config": {"crops": {"crop_size": 32}, "traverses": ["t"], "val_traverse": "v",
                                              "train": {"steps": 3, "seed": 0}}},
     {"traverses": ["t"], "val_traverse": "v"}, {"steps": 3, "crops": {"crop_size": 32}}, None, "area"),
])
def test_earlier_run_records_are_upgraded(old, inputs, config, size, resize):
    new = upgrade_info({**old, "seed": 0, "profile": "tiny"})
    assert (new["inputs"], new["config"], new["preprocessing"]["size"]) == (inputs, config, size)
    assert new["preprocessing"]["crop"] is None and new["preprocessing"]["resize"] == resize
    assert upgrade_info(new) == new


# the shipped ADFA's run.json as exported on 2026-12-20, before run.json split inputs from settings
EARLIER_ADFA_INFO = {
    "code_version": "0.1.0+8b17ac4", "kind": "night-encoder", "profile": "reference", "seed": 0,
    "config": {"day": "$VPR_NIGHT_DATA/day-train", "day_model": "../md2-day", "input_size": [64, 128],
               "night": "$VPR_NIGHT_DATA/night-train",
               "train": {"adapt_stages": [3, 4, 5], "batch_size": 8, "seed": 0, "steps": 8000}}}


def test_a_run_of_an_earlier_version_loads_but_is_not_resumed(tmp_path):
    shutil.copytree(WEIGHTS / "adfa", tmp_path / "adfa")
    run = RunDir(tmp_path / "adfa")
    run.info_path.write_text(json.dumps(EARLIER_ADFA_INFO))
    info = EARLIER_ADFA_INFO
    with pytest.raises(UserError, match="written by an earlier version.*train into another --out"):
        run.start(info["kind"], {}, {}, 0, True, preprocessing=None, profile="reference")
    state, step = run.load(run.require_checkpoint())
    assert step == 7000 and "night_encoder" in state


def test_the_shipped_weights_serve_the_commands_that_take_a_run(tmp_path):
    import cv2
    import numpy as np
    from vpr_fixtures import write_traverse

    from adfa.cli import main as adfa_main
    from vpr_night.cli import main as vpr_main

    images = tmp_path / "images"
    images.mkdir()
    cv2.imwrite(str(images / "frame.png"), np.random.default_rng(0).integers(0, 256, (48, 96, 3), dtype=np.uint8))
    assert adfa_main(["predict", "--model", str(WEIGHTS / "adfa"), "--images", str(images), "--out",
                      str(tmp_path / "depth")]) == 0
    assert np.load(tmp_path / "depth" / "frame.npy").shape == (48, 96)
    write_traverse(tmp_path / "day", 6)
    assert vpr_main(["index", "--traverse", str(tmp_path / "day"), "--method", "ours-c5", "--day-model",
                     str(WEIGHTS / "md2-day"), "--night-model", str(WEIGHTS / "adfa"), "--profile", "tiny",
                     "--workdir", str(tmp_path / "vpr")]) == 0
    assert (tmp_path / "vpr" / "ours-c5" / "index" / "index.faiss").is_file()


def test_run_json_names_no_machine_folder_and_runs_of_absolute_records_resume(tmp_path, monkeypatch):
    monkeypatch.setenv("VPR_NIGHT_DATA", str(tmp_path / "data"))
    run = RunDir(tmp_path / "work" / "runs" / "adfa")
    inputs = {"day_model": str(tmp_path / "work" / "runs" / "md2-day"), "day": str(tmp_path / "data" / "day-train"),
              "night": [str(tmp_path / "elsewhere" / "night-train")], "vgg_weights": None}
    _start(run, inputs=inputs)
    recorded = json.loads(run.info_path.read_text())["inputs"]
    assert recorded == {"day_model": "../md2-day", "day": "$VPR_NIGHT_DATA/day-train",
                        "night": ["../../../elsewhere/night-train"], "vgg_weights": None}
    assert run.day_model() == tmp_path / "work" / "runs" / "md2-day"
    info = json.loads(run.info_path.read_text())
    run.info_path.write_text(json.dumps({**info, "inputs": inputs}))   # an earlier version's absolute paths
    run.log({"step": 1})
    _start(run, resume=True, inputs=inputs)



def test_a_path_among_the_settings_is_recorded_portable_and_resumes_from_either_form(tmp_path, monkeypatch):
    monkeypatch.setenv("VPR_NIGHT_DATA", str(tmp_path / "data"))
    run = RunDir(tmp_path / "work" / "runs" / "md2-day")
    config = {"steps": 4, "pretrained": str(tmp_path / "data" / "resnet18.pth")}
    _start(run, config=config)
    assert json.loads(run.info_path.read_text())["config"] == {"steps": 4,
                                                               "pretrained": "$VPR_NIGHT_DATA/resnet18.pth"}
    run.log({"step": 1})
    _start(run, resume=True, config=config)
    info = json.loads(run.info_path.read_text())
    run.info_path.write_text(json.dumps({**info, "config": config}))   # an earlier version's absolute path
    _start(run, resume=True, config=config)
    with pytest.raises(UserError, match="another config"):
        _start(run, resume=True, config={**config, "pretrained": str(tmp_path / "other.pth")})

def test_weights_say_whether_they_were_trained_here(tmp_path):
    run = RunDir(tmp_path / "baseline-obj-c5")
    run.start("obj-c5-classifier", {"traverses": [str(tmp_path / "day-train"), str(tmp_path / "day-train-2")]},
              {"batch_size": 16}, 0, False, preprocessing=None, profile="tiny")
    run.log({"step": 50, "samples": 800})
    run.log({"step": 60, "stopped": "plateau", "samples": 960})
    (run.path / "encoder.pth").write_bytes(b"")
    assert weights_source(run.path / "encoder.pth") == "trained here on day-train + day-train-2 for 960 samples"
    assert weights_source(tmp_path / "resnet50.pth") == "file resnet50.pth"
    assert weights_source(tmp_path / "x.pth.tar", "Patch-NetVLAD file x.pth.tar") == "Patch-NetVLAD file x.pth.tar"
