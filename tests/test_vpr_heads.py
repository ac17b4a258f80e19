"""Heads trained on F_d's conv5 (issue 24): ours-vlad / ours-gem and their F_d controls md2-vlad / md2-gem. Training
resumes to an unbroken run's state, descriptors have the methods table's shapes, each domain goes through the
encoder its method names, and a head of another day model or a bad --method / --day-model pair is refused."""

import argparse
import dataclasses
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from depth_fixtures import make_day_run, make_night_run
from vpr_fixtures import synthetic_frames

from adfa.core.errors import UserError
from adfa.core.fileio import load_checkpoint, save_checkpoint
from adfa.core.paths import expand
from adfa.core.run_kinds import DAY_DEPTH, VPR_HEAD
from adfa.core.runs import RunDir
from adfa.inference.predictor import load_predictor
from adfa.train_day.config import PROFILES as DAY_PROFILES
from baselines.vpr.head_train import PROFILES, train_head
from baselines.vpr.heads import CONV5_CHANNELS, load_head
from baselines.vpr.triplets import TripletTask
from vpr_night import api
from vpr_night.commands import train_baseline
from vpr_night.extractors import Context, load_extractor
from vpr_night.index_spec import PRESETS, IndexParams
from vpr_night.methods import method_conf

pytestmark = pytest.mark.usefixtures("one_thread")
SIZE = (64, 128)
HEADS = ("vlad", "gem")


def _train(out, day_run, head, resume=False, **settings):
    """A tiny head on two day passes of the synthetic street (positives across them), validated on two others."""
    train = [synthetic_frames(24, 3.0, name="pass-1"), synthetic_frames(20, 3.0, offset_m=1.0, name="pass-2")]
    validation = (synthetic_frames(8, 4.0, offset_m=2.0, name="queries"), synthetic_frames(12, 3.0, name="database"))
    cfg = dataclasses.replace(PROFILES[head]["tiny"], **settings)
    return train_head(train, out, day_run, SIZE, cfg, "tiny", log=lambda _: None, validation=validation,
                      resume=resume)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A day run (F_d), a night run whose F_n is F_d nudged, and a head of each kind trained on F_d."""
    root = tmp_path_factory.mktemp("heads")
    day = make_day_run(root / "md2-day", DAY_PROFILES["tiny"])
    found = {"root": root, "day": day, "night": make_night_run(root / "adfa", day)}
    return found | {head: _train(root / f"head-{head}", day, head) for head in HEADS}


def _extractor(runs, method, **weights):
    ctx = Context(day_model=runs["day"], night_model=runs["night"], size=SIZE,
                  weights=weights or {f"ours-{h}": runs[h] for h in HEADS})
    return load_extractor(method_conf(method), ctx)


def _log(out):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in RunDir(out).read_log()]


@pytest.mark.parametrize("head", HEADS)
def test_an_interrupted_training_resumes_to_the_unbroken_runs_state(runs, tmp_path, monkeypatch, head):
    hard = {"epochs": 3, "margin": 1.0}   # every epoch mines triplets (unit descriptors are at most 2 apart)
    whole = _train(tmp_path / "whole", runs["day"], head, **hard)
    real_step = TripletTask.step

    def stopped_in_the_second_epoch(self, k):   # Ctrl-C after checkpoint 1
        if k == 1:
            raise KeyboardInterrupt
        return real_step(self, k)

    monkeypatch.setattr(TripletTask, "step", stopped_in_the_second_epoch)
    with pytest.raises(KeyboardInterrupt):
        _train(tmp_path / "broken", runs["day"], head, **hard)
    monkeypatch.undo()
    assert [p.name for p in (tmp_path / "broken" / "checkpoints").iterdir()] == ["step-00000001.pt"]
    assert not (tmp_path / "broken" / "head.pt").exists()
    with pytest.raises(UserError, match="pass --resume"):
        _train(tmp_path / "broken", runs["day"], head, **hard)
    resumed = _train(tmp_path / "broken", runs["day"], head, resume=True, **hard)
    assert RunDir(tmp_path / "broken").info()["kind"] == VPR_HEAD
    assert _log(tmp_path / "broken") == _log(tmp_path / "whole")
    assert [r["epoch"] for r in _log(tmp_path / "whole") if "val_r1" in r] == [0, 1, 2, 3]
    assert [r["triplets"] > 0 for r in _log(tmp_path / "whole") if "triplets" in r] == [True] * 3
    (model, record), (again, _) = load_head(whole), load_head(resumed)
    assert record["head"] == head and expand(record["day_model"], whole.parent).resolve() == runs["day"].resolve()
    trained = model.state_dict()
    for key, value in again.state_dict().items():
        assert torch.equal(value, trained[key]), key


@pytest.mark.parametrize("method, dim", [("ours-vlad", 43), ("md2-vlad", 43), ("ours-gem", CONV5_CHANNELS),
                                         ("md2-gem", CONV5_CHANNELS)])
def test_descriptors_have_the_documented_shape_and_unit_norm(runs, method, dim):
    # vlad: WPCA to at most 4096, here the rank of the 44 training frames' VLADs; gem: F_d's 512 channels
    extractor = _extractor(runs, method)
    for domain in ("day", "night"):
        out = extractor(torch.rand(3, 3, *SIZE), domain)
        assert out.shape == (3, dim) and out.dtype == torch.float32
        assert torch.allclose(out.norm(dim=1), torch.ones(3), atol=1e-5)
    assert "head trained here on memory:pass-1 + memory:pass-2 for" in extractor.weights


@pytest.mark.parametrize("head", HEADS)
def test_ours_describes_night_images_with_f_n_and_md2_with_f_d(runs, head, monkeypatch):
    monkeypatch.setenv("VPR_NIGHT_BF16", "0")   # the extractor in fp32, as the head applied here
    ours, md2 = _extractor(runs, f"ours-{head}"), _extractor(runs, f"md2-{head}")
    images = torch.rand(2, 3, *SIZE)
    assert torch.allclose(ours(images, "day"), md2(images, "day"))       # F_d by day for both
    assert torch.allclose(md2(images, "night"), md2(images, "day"))      # md2-*: F_d by night too
    assert not torch.allclose(ours(images, "night"), md2(images, "night"), atol=1e-4)
    f_n = load_predictor(runs["night"]).encoder.eval()
    trained, _ = load_head(runs[head])
    with torch.inference_mode():
        assert torch.allclose(ours(images, "night"), trained(f_n(images)[-1]), atol=1e-5)   # the head on F_n
    assert ours.fingerprint() != md2.fingerprint()


def _other_day_model(path, day_run):
    """A copy of `day_run` whose F_d has every weight nudged: another day model."""
    shutil.copytree(day_run, path)
    checkpoint = RunDir(path).require_checkpoint()
    state, meta = load_checkpoint(checkpoint, DAY_DEPTH)
    state["day_encoder"] = {k: v + 0.01 if v.is_floating_point() else v for k, v in state["day_encoder"].items()}
    save_checkpoint(checkpoint, DAY_DEPTH, state, meta)
    return path


def test_a_head_of_another_day_model_or_kind_is_refused_naming_the_file(runs, tmp_path):
    copy = shutil.copytree(runs["day"], tmp_path / "copy")     # the same F_d weights elsewhere: the same F_d
    ctx = Context(day_model=copy, size=SIZE, weights={"ours-vlad": runs["vlad"]})
    assert load_extractor(method_conf("md2-vlad"), ctx)(torch.rand(1, 3, *SIZE), "night").shape == (1, 43)
    other = _other_day_model(tmp_path / "other", runs["day"])
    for method in ("ours-vlad", "md2-vlad"):
        ctx = Context(day_model=other, night_model=runs["night"], size=SIZE, weights={"ours-vlad": runs["vlad"]})
        with pytest.raises(UserError, match=f"{runs['vlad']}: a head trained on the F_d of .*md2-day, not on this "
                                            f"F_d \\({other}\\)"):
            load_extractor(method_conf(method), ctx)
    with pytest.raises(UserError, match="holds a gem head, not a vlad one"):
        _extractor(runs, "ours-vlad", **{"ours-vlad": runs["gem"]})
    with pytest.raises(UserError, match="md2-gem needs a trained GeM head: pass --weights ours-gem=FILE"):
        _extractor(runs, "md2-gem", **{"ours-vlad": runs["vlad"]})
    with pytest.raises(UserError, match="not a trained head"):
        _extractor(runs, "ours-gem", **{"ours-gem": RunDir(runs["day"]).require_checkpoint()})


def _parse(*argv):
    parser = argparse.ArgumentParser()
    train_baseline.configure(parser)
    return parser.parse_args([str(a) for a in argv])


def test_train_baseline_refuses_bad_method_and_day_model_pairs(runs, tmp_path, capsys):
    with pytest.raises(UserError, match="--method ours-gem trains a head on F_d's conv5: pass --day-model RUN"):
        train_baseline.run(_parse("--method", "ours-gem", "--out", tmp_path / "a"))
    with pytest.raises(UserError, match="--day-model is for the heads on F_d .ours-vlad, ours-gem.; --method nv"):
        train_baseline.run(_parse("--method", "nv", "--day-model", runs["day"], "--out", tmp_path / "b"))
    with pytest.raises(UserError, match="--day-model .*adfa: holds a 'night-encoder' run; a 'day-depth' run"):
        train_baseline.run(_parse("--method", "ours-vlad", "--day-model", runs["night"], "--out", tmp_path / "c"))
    with pytest.raises(SystemExit):
        _parse("--method", "md2-vlad", "--day-model", runs["day"])
    assert "invalid choice: 'md2-vlad'" in capsys.readouterr().err
    assert not any((tmp_path / name).exists() for name in "abc")


def test_train_baseline_trains_a_head_on_the_town_for_the_weights_flag(tiny_town, runs, tmp_path, capsys):
    out = tmp_path / "ours-gem"
    train_baseline.run(_parse("--method", "ours-gem", "--day-model", runs["day"], "--traverse", tiny_town / "day-train",
                              tiny_town / "day-train-2", "--val-traverse", tiny_town / "day-test",
                              "--val-database", tiny_town / "day-ref", "--profile", "tiny", "--out", out))
    assert f"--weights ours-gem={out / 'head.pt'}" in capsys.readouterr().out
    info = RunDir(out).info()
    assert info["kind"] == VPR_HEAD and info["inputs"]["day_model"].endswith("md2-day")
    assert [Path(f).name for f in info["inputs"]["frames"]] == ["day-train", "day-train-2"]
    val = RunDir(out).records("val_r1")
    assert [r["epoch"] for r in val] == [0, 1, 2] and all(0 <= r["val_r1"] <= 1 for r in val)
    model, record = load_head(out / "head.pt")
    assert record["head"] == "gem" and model(torch.rand(2, CONV5_CHANNELS, 2, 4)).shape == (2, CONV5_CHANNELS)


@pytest.mark.parametrize("head", HEADS)
def test_head_descriptors_are_indexed_by_every_preset(runs, tmp_path, head):
    refs = api.describe(_extractor(runs, f"ours-{head}"), synthetic_frames(240, 2.0), tmp_path / "index",
                        settings=api.VPRConfig(*SIZE))
    assert refs.array.dtype == np.float32 and refs.array.shape[1] <= 4096
    for preset in PRESETS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # numbers the 240 references cannot support are lowered
            info = api.build_index(refs, IndexParams(kind=preset))
        assert info["kind"] == preset and api.open_index(refs.folder).index.ntotal == 240
