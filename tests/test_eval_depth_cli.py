"""`adfa eval-depth` on saved predictions and on a (stand-in) model: numbers, JSON, printing, bad input."""

import argparse
import json

import numpy as np
import pytest
from depth_fixtures import write_image_traverse

import adfa.inference.predict as p
from adfa.commands import eval_depth
from adfa.core.errors import UserError

# The hand-made frame of test_eval_protocols: monodepth2 gives abs_rel 0.53125 and ratio 1.5 at 40 m.
GT = np.array([[[5e-4, 2, 4, 8, 16, 50, 0]]], dtype=np.float32)
PRED = np.array([[[1e-4, 1, 2, 6, 100, 25, 3]]], dtype=np.float32)


def parse(*argv):
    parser = argparse.ArgumentParser()
    eval_depth.configure(parser)
    return parser.parse_args(list(argv))


def write_inputs(tmp_path, gt=GT, pred=PRED, timestamps=None):
    stamps = np.arange(len(gt), dtype=np.int64) if timestamps is None else timestamps
    np.savez(tmp_path / "gt.npz", depth=gt, timestamps=stamps)
    np.save(tmp_path / "preds.npy", pred)
    return str(tmp_path / "gt.npz"), str(tmp_path / "preds.npy")


def test_saved_predictions_give_the_table_and_json(tmp_path, capsys):
    gt, pred = write_inputs(tmp_path)
    out = tmp_path / "res.json"
    eval_depth.run(parse("--pred-depths", pred, "--gt-depths", gt, "--max-depth", "40", "60", "--json", str(out)))
    result = json.loads(out.read_text())
    assert result["protocol"] == "monodepth2" and list(result["results"]) == ["40", "60"]
    assert result["results"]["40"]["abs_rel"] == pytest.approx(0.53125)
    assert result["scale_ratios"]["40"]["median"] == pytest.approx(1.5)
    assert result["gt_depths"].endswith("gt.npz") and result["pred_depths"] == "preds.npy" and result["model"] is None
    printed = capsys.readouterr().out
    assert "**Max depth 40 m**" in printed and "| preds.npy | 0.5312 |" in printed
    assert ("40 m: 1 frames evaluated, 0 without GT and 0 with too few valid predictions skipped, 4 pixels; "
            "scale ratio median 1.500") in printed


def test_protocol_switch_changes_the_numbers(tmp_path):
    gt, pred = write_inputs(tmp_path)
    out = tmp_path / "res.json"
    eval_depth.run(parse("--pred-depths", pred, "--gt-depths", gt, "--max-depth", "40", "--protocol", "adfa",
                         "--json", str(out)))
    assert json.loads(out.read_text())["results"]["40"]["abs_rel"] == pytest.approx(0.84375)


def test_predictions_at_another_resolution_are_resized(tmp_path):
    gt = np.full((2, 4, 8), 10.0, dtype=np.float32)
    gt[:, :, 4:] = 20.0
    pred = np.full((2, 2, 4), 1.0, dtype=np.float32)
    pred[:, :, 2:] = 2.0
    gt_path, pred_path = write_inputs(tmp_path, gt, pred)
    out = tmp_path / "res.json"
    eval_depth.run(parse("--pred-depths", pred_path, "--gt-depths", gt_path, "--protocol", "rnw",
                         "--max-depth", "40", "--json", str(out)))
    result = json.loads(out.read_text())
    assert result["results"]["40"]["abs_rel"] == pytest.approx(0.0, abs=1e-6)  # nearest keeps the step
    assert result["counts"]["per_cap"]["40"]["pixels"] == 64


def test_bad_inputs_name_the_files(tmp_path):
    gt, pred = write_inputs(tmp_path, GT, np.concatenate([PRED, PRED]))
    with pytest.raises(UserError, match="preds.npy vs .*gt.npz: 2 predictions for 1 ground-truth frames"):
        eval_depth.run(parse("--pred-depths", pred, "--gt-depths", gt))
    with pytest.raises(UserError, match="nothing.npy: predictions file not found"):
        eval_depth.run(parse("--pred-depths", str(tmp_path / "nothing.npy"), "--gt-depths", gt))
    gt, pred = write_inputs(tmp_path, np.zeros_like(GT), PRED)
    with pytest.raises(UserError, match="no frame has valid ground truth under the 40 m cap"):
        eval_depth.run(parse("--pred-depths", pred, "--gt-depths", gt))
    with pytest.raises(UserError, match="--model needs --traverse"):
        eval_depth.run(parse("--model", "run", "--gt-depths", gt))


class HalfDepthPredictor:
    """Depth = half the red value at 2 x 4: half the true depth of step_traverse's frames."""

    input_size = (2, 4)

    def predict_depth(self, images):
        return images[:, :1] * 255 / 2


def step_traverse(root):
    """Frames 10, 20, 30 of 4 x 8 pixels: frame i's left half has value 4 + i, its right half i + 2 times that."""
    images = {}
    for i in range(3):
        image = np.full((4, 8, 3), 4 + i, dtype=np.uint8)
        image[:, 4:] *= i + 2
        images[10 * (i + 1)] = image
    return write_image_traverse(root, images)


def test_a_model_is_evaluated_on_the_gt_frames_in_gt_order(tmp_path, monkeypatch):
    monkeypatch.setattr(p, "load_model", lambda run, device: HalfDepthPredictor())
    traverse = str(step_traverse(tmp_path / "night-test").path)
    gt = np.stack([np.full((4, 8), 4.0 + i, dtype=np.float32) for i in (2, 0)])  # frames 30 and 10
    gt[0, :, 4:] *= 4
    gt[1, :, 4:] *= 2
    gt_path, _ = write_inputs(tmp_path, gt, PRED, timestamps=np.array([30, 10]))
    out = tmp_path / "res.json"
    eval_depth.run(parse("--model", str(tmp_path / "day"), "--traverse", traverse, "--gt-depths", gt_path,
                         "--profile", "tiny", "--max-depth", "40", "--protocol", "rnw", "--json", str(out)))
    result = json.loads(out.read_text())
    assert result["results"]["40"]["abs_rel"] == pytest.approx(0.0, abs=1e-6)  # nearest resize keeps the step
    assert result["scale_ratios"]["40"]["median"] == pytest.approx(2.0)
    assert result["name"] == "day" and result["traverse"] == "night-test"   # relative to the JSON's folder
    gt_wrong = gt[::-1].copy()  # the same frames in the other order no longer match
    np.savez(tmp_path / "gt.npz", depth=gt_wrong, timestamps=np.array([30, 10]))
    eval_depth.run(parse("--model", "day", "--traverse", traverse, "--gt-depths", gt_path, "--profile", "tiny",
                         "--max-depth", "40", "--protocol", "rnw", "--json", str(out)))
    assert json.loads(out.read_text())["results"]["40"]["abs_rel"] > 0.1


def test_median_prior_predicts_the_per_pixel_median_for_every_frame(tmp_path, capsys):
    from adfa.evaluation.prior import median_depth_prior

    train = np.array([[[2, 4, 0]], [[4, 8, 0]], [[6, 0, 0]]], dtype=np.float32)  # 0 = no GT; the last pixel is sky
    assert median_depth_prior(train).tolist() == [[4.0, 6.0, 8.0]]
    np.savez(tmp_path / "train.npz", depth=train, timestamps=np.arange(3))
    test = np.array([[[4, 6, 0]], [[8, 12, 0]]], dtype=np.float32)
    np.savez(tmp_path / "test.npz", depth=test, timestamps=np.arange(2))
    out = tmp_path / "prior.json"
    eval_depth.run(parse("--prior", str(tmp_path / "train.npz"), "--gt-depths", str(tmp_path / "test.npz"),
                         "--max-depth", "40", "--json", str(out)))
    result = json.loads(out.read_text())
    # frame 1 matches the prior after median scaling; frame 2 is twice it: also exact after scaling
    assert result["results"]["40"]["abs_rel"] == pytest.approx(0.0, abs=1e-6)
    assert result["scale_ratios"]["40"]["median"] == pytest.approx(1.5)  # ratios 1.0 and 2.0
    assert result["name"] == "median prior (train)" and result["prior"].endswith("train.npz")
    with pytest.raises(UserError, match="no valid ground-truth depth"):
        median_depth_prior(np.zeros((2, 1, 3), np.float32), "empty.npz")


def test_resolution_floor_scores_the_ground_truth_reduced_to_a_network_size(tmp_path, capsys):
    from adfa.evaluation.resolution import reduced_ground_truth

    depth = np.array([[2.0, 2.0, 8.0, 8.0], [2.0, 2.0, 0.0, 0.0]], dtype=np.float32)  # 0: sky, infinitely far
    # each 2x2 block's mean disparity: (1/2 * 4) / 4 and (1/8 + 1/8 + 0 + 0) / 4
    assert reduced_ground_truth(depth[None], (1, 2))[0].tolist() == [[2.0, 16.0]]
    assert np.isinf(reduced_ground_truth(np.zeros((1, 2, 2), np.float32), (1, 1))).all()
    rng = np.random.default_rng(0)
    gt = rng.uniform(2, 30, (3, 16, 32)).astype(np.float32)
    gt[:, :4] = 0  # a band of sky
    np.savez(tmp_path / "gt.npz", depth=gt, timestamps=np.arange(3))
    abs_rel = {}
    for size in ((16, 32), (8, 16), (4, 8)):
        out = tmp_path / f"{size[0]}.json"
        eval_depth.run(parse("--gt-at", *map(str, size), "--gt-depths", str(tmp_path / "gt.npz"),
                             "--max-depth", "40", "--json", str(out)))
        result = json.loads(out.read_text())
        assert result["gt_at"] == list(size) and result["name"] == f"ground truth at {size[0]}x{size[1]}"
        abs_rel[size] = result["results"]["40"]["abs_rel"]
    assert abs_rel[(16, 32)] == pytest.approx(0.0, abs=1e-6)  # at full size it is the ground truth
    assert 0 < abs_rel[(8, 16)] < abs_rel[(4, 8)]  # coarser outputs lose more
    with pytest.raises(UserError, match="within the ground truth's 16x32"):
        eval_depth.run(parse("--gt-at", "32", "64", "--gt-depths", str(tmp_path / "gt.npz")))
