"""Held-out validation during training: train-day logs the day-test error from step 0, every N steps and at
the end, against the GT file, with the networks' train/eval modes left as they were."""


import numpy as np
import pytest
from cli_fixtures import parse
from depth_fixtures import make_day_run

from adfa.commands import export_gt, train_day, train_night
from adfa.core.errors import UserError
from adfa.core.runs import RunDir
from adfa.data.frame_sampling import spread_indices
from adfa.evaluation.depth_files import load_gt_depths
from adfa.inference.predictor import load_predictor
from adfa.nets.depth_decoder import DepthDecoder
from adfa.nets.resnet import ResNetEncoder
from adfa.train_day.config import PROFILES
from adfa.training.validation import HeldOutDepth, ValidationSpec
from baselines.depth.commands import train_cyclegan

pytestmark = pytest.mark.usefixtures("one_thread")


def _export_gt(town, name, folder):
    out = folder / f"{name}.npz"
    export_gt.run(parse(export_gt, "--traverse", town / name, "--split", town / "splits" / f"{name}.txt",
                        "--out", out))
    return out


@pytest.fixture(scope="module")
def day_test_gt(tiny_town, tmp_path_factory):
    return _export_gt(tiny_town, "day-test", tmp_path_factory.mktemp("gt"))


@pytest.fixture(scope="module")
def night_test_gt(tiny_town, tmp_path_factory):
    return _export_gt(tiny_town, "night-test", tmp_path_factory.mktemp("gt"))


def test_train_day_logs_held_out_error(tiny_town, day_test_gt, tmp_path):
    out = tmp_path / "run"
    train_day.run(parse(train_day, "--traverse", tiny_town / "day-train", "--profile", "tiny", "--steps", 5,
                        "--poses", "vo", "--val-traverse", tiny_town / "day-test", "--val-gt", day_test_gt,
                        "--val-every", 2, "--out", out))
    val = [r for r in RunDir(out).read_log() if "val_abs_rel" in r]
    assert [r["step"] for r in val] == [0, 2, 4, 5]
    assert [r["samples"] for r in val] == [0, 4, 8, 10]  # tiny: batch 2
    assert all(r["val_traverse"] == "day-test" and 0 < r["val_abs_rel"] < 5 and 0 <= r["val_a1"] <= 1
               for r in val)
    assert len({r["val_abs_rel"] for r in val}) > 1  # the weights changed between validations


def test_validation_restores_each_module_mode(tiny_town, day_test_gt):
    spec = ValidationSpec(str(tiny_town / "day-test"), str(day_test_gt), every=1, max_frames=3)
    held_out = HeldOutDepth(spec, "tiny", (64, 64))
    assert held_out.images.shape == (3, 64, 64, 3)
    assert set(held_out.timestamps) <= set(load_gt_depths(day_test_gt).timestamps)
    encoder, decoder = ResNetEncoder(18), DepthDecoder(ResNetEncoder(18).num_ch_enc)
    encoder.train()
    encoder.bn1.eval()  # F_n's BatchNorm stays in eval mode while it trains
    before = [m.training for m in encoder.modules()]
    metrics = held_out.score(encoder, decoder, "monodepth2", 20.0)
    assert [m.training for m in encoder.modules()] == before and decoder.training
    assert set(metrics) == {"val_abs_rel", "val_rmse", "val_a1"} and np.isfinite(list(metrics.values())).all()


def test_frame_subset_spreads_over_the_split():
    assert list(spread_indices(10, 3)) == [0, 4, 9]
    assert list(spread_indices(4, 10)) == [0, 1, 2, 3]


def test_bad_validation_settings_are_named(tmp_path):
    with pytest.raises(UserError, match="missing.npz: ground-truth file for validation not found"):
        ValidationSpec("day-test", str(tmp_path / "missing.npz"), every=10).check()
    with pytest.raises(UserError, match="must be positive"):
        ValidationSpec("day-test", str(tmp_path / "x.npz"), every=0).check()


def test_train_night_logs_held_out_error_through_the_frozen_decoder(tiny_town, night_test_gt, tmp_path):
    day_run = make_day_run(tmp_path / "day", PROFILES["tiny"])
    out = tmp_path / "adfa"
    train_night.run(parse(train_night, "--day-model", day_run, "--day", tiny_town / "day-train", "--night",
                          tiny_town / "night-train", "--profile", "tiny", "--steps", 3, "--night-learning-rate",
                          "1e-3", "--val-traverse", tiny_town / "night-test", "--val-gt", night_test_gt,
                          "--val-every", 2, "--out", out))
    val = [r for r in RunDir(out).read_log() if "val_abs_rel" in r]
    assert [r["step"] for r in val] == [0, 2, 3] and val[0]["val_traverse"] == "night-test"
    # step 0 is the unadapted day model: the same error as G_d(F_d) on the same frames
    held_out = HeldOutDepth(ValidationSpec(str(tiny_town / "night-test"), str(night_test_gt), every=1), "tiny",
                            (64, 64))
    day = load_predictor(day_run)
    assert held_out.score(day.encoder, day.decoder, day.disparity, day.depth_unit_m)["val_abs_rel"] == \
        pytest.approx(val[0]["val_abs_rel"], rel=1e-5)
    assert val[-1]["val_abs_rel"] != val[0]["val_abs_rel"]


def test_train_cyclegan_logs_the_cascades_held_out_error(tiny_town, night_test_gt, tmp_path):
    day_run = make_day_run(tmp_path / "day", PROFILES["tiny"])
    out = tmp_path / "cyclegan"
    train_cyclegan.run(parse(train_cyclegan, "--day-model", day_run, "--day", tiny_town / "day-train", "--night",
                             tiny_town / "night-train", "--profile", "tiny", "--steps", 3, "--val-traverse",
                             tiny_town / "night-test", "--val-gt", night_test_gt, "--val-every", 2, "--out", out))
    val = [r for r in RunDir(out).read_log() if "val_abs_rel" in r]
    assert [r["step"] for r in val] == [0, 2, 3] and all(0 < r["val_abs_rel"] < 5 for r in val)
    assert (out / "curves.png").exists()
