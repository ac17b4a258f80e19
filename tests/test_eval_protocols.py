"""Each protocol on hand-made frames whose numbers follow by hand, and on cases that tell them apart."""

import math

import numpy as np
import pytest

from adfa.core.errors import UserError
from adfa.evaluation.evaluate import cap_key, evaluate_depths
from adfa.evaluation.protocols import PROTOCOLS, get_protocol

# One frame of 1 x 7 pixels; 0 = no ground truth. Predictions: half the GT, except 6 (for 8) and 100 (for 16).
GT = np.array([[[5e-4, 2, 4, 8, 16, 50, 0]]], dtype=np.float32)
PRED = np.array([[[1e-4, 1, 2, 6, 100, 25, 3]]], dtype=np.float32)


def run(name, gt=GT, pred=PRED, caps=(40,), timestamps=None):
    return evaluate_depths(gt, pred, get_protocol(name), caps, timestamps=timestamps)


def test_monodepth2_scales_then_clamps_to_the_cap():
    res = run("monodepth2").caps["40"]
    # pixels 1e-3 < gt < 40: gt 2 4 8 16, pred 1 2 6 100; ratio = median(gt) 6 / median(pred) 4 = 1.5
    # scaled 1.5 3 9 150 -> clamped to 40: errors |.5|/2 |1|/4 |1|/8 |24|/16
    assert res.ratios[0] == pytest.approx(1.5)
    assert res.metrics["abs_rel"] == pytest.approx((0.25 + 0.25 + 0.125 + 1.5) / 4)  # 0.53125
    assert res.metrics["sq_rel"] == pytest.approx((0.25 / 2 + 1 / 4 + 1 / 8 + 24**2 / 16) / 4)
    assert res.metrics["rmse"] == pytest.approx(math.sqrt((0.25 + 1 + 1 + 24**2) / 4))
    # ratios max(d/p, p/d): 4/3, 4/3, 9/8, 2.5
    assert (res.metrics["a1"], res.metrics["a2"], res.metrics["a3"]) == (0.25, 0.75, 0.75)
    assert res.pixels[0] == 4


def test_adfa_clamps_before_scaling_and_never_after():
    res = run("adfa").caps["40"]
    # clamp first: 1 2 6 40 (median 4, ratio 1.5), scaled 1.5 3 9 60, left above the cap
    assert res.ratios[0] == pytest.approx(1.5)
    assert res.metrics["abs_rel"] == pytest.approx((0.25 + 0.25 + 0.125 + 44 / 16) / 4)  # 0.84375
    assert res.metrics["sq_rel"] == pytest.approx((0.125 + 0.25 + 0.125 + 44**2 / 16) / 4)


def test_adds_scales_on_all_gt_and_caps_afterwards():
    res = run("adds").caps["40"]
    # scale pixels gt > 0: 5e-4 2 4 8 16 50 vs 1e-4 1 2 6 100 25; medians 6 and 4 -> ratio 1.5
    # scaled 1.5e-4 1.5 3 9 150 37.5, clamped to [1e-3, 80]: 1e-3 1.5 3 9 80 37.5; then gt <= 40 drops 50
    assert res.ratios[0] == pytest.approx(1.5)
    assert res.metrics["abs_rel"] == pytest.approx((1.0 + 0.25 + 0.25 + 0.125 + 64 / 16) / 5)  # 1.125
    assert res.pixels[0] == 5


def test_rnw_keeps_gt_down_to_1e5():
    res = run("rnw").caps["40"]
    # pixels 1e-5 < gt < 40: 5e-4 2 4 8 16 vs 1e-4 1 2 6 100; medians 4 and 2 -> ratio 2
    # scaled 2e-4 2 4 12 200 -> clamped to [1e-5, 40]
    assert res.ratios[0] == pytest.approx(2.0)
    assert res.metrics["abs_rel"] == pytest.approx((0.6 + 0 + 0 + 0.5 + 1.5) / 5)  # 0.52
    assert res.metrics["a1"] == pytest.approx(2 / 5)  # 2.5 (5e-4 vs 2e-4), 1, 1, 1.5, 2.5


def test_protocols_give_different_numbers_on_the_same_frame():
    abs_rel = {name: run(name).caps["40"].metrics["abs_rel"] for name in PROTOCOLS}
    assert abs_rel == pytest.approx({"monodepth2": 0.53125, "adfa": 0.84375, "adds": 1.125, "rnw": 0.52})


def test_caps_change_the_mask_and_are_keyed_in_metres():
    evaluation = run("monodepth2", caps=(40, 60))
    assert list(evaluation.caps) == ["40", "60"] and cap_key(12.5) == "12.5"
    at60 = evaluation.caps["60"]
    # at 60 m the 50 m pixel joins: gt 2 4 8 16 50, pred 1 2 6 100 25; ratio 8 / 6; 100 -> 133 -> 60
    assert at60.ratios[0] == pytest.approx(8 / 6) and at60.pixels[0] == 5
    assert at60.metrics["abs_rel"] == pytest.approx(
        (abs(2 - 4 / 3) / 2 + abs(4 - 8 / 3) / 4 + 0 + abs(16 - 60) / 16 + abs(50 - 100 / 3) / 50) / 5)


def test_frames_without_gt_are_skipped_not_averaged_as_zero():
    gt = np.concatenate([GT, np.zeros_like(GT)])
    pred = np.concatenate([PRED, PRED])
    evaluation = run("monodepth2", gt, pred)
    res = evaluation.caps["40"]
    assert res.evaluated.tolist() == [True, False]
    assert res.metrics["abs_rel"] == pytest.approx(0.53125)
    assert evaluation.to_dict()["counts"]["per_cap"]["40"]["skipped_no_gt"] == 1


def test_adfa_skips_frames_with_one_gt_point_and_its_excluded_frame():
    one_point = np.zeros_like(GT)
    one_point[0, 0, 1] = 2.0
    gt = np.concatenate([GT, one_point, GT])
    pred = np.concatenate([PRED, PRED, PRED])
    stamps = np.array([1, 2, 1418757429014730])
    adfa = run("adfa", gt, pred, timestamps=stamps)
    assert adfa.caps["40"].evaluated.tolist() == [True, False, False]
    counts = adfa.to_dict()["counts"]
    assert counts["excluded_frames"] == [1418757429014730]
    assert counts["per_cap"]["40"]["skipped_frames"] == [2]
    md2 = run("monodepth2", gt, pred, timestamps=stamps)
    assert md2.caps["40"].evaluated.tolist() == [True, True, True]  # one pixel is enough; nothing excluded
    assert md2.caps["40"].metrics["abs_rel"] == pytest.approx((0.53125 * 2 + 0.0) / 3)


def test_nonfinite_values_are_masked_and_counted():
    gt = GT.copy()
    pred = PRED.copy()
    pred[0, 0, 4] = np.nan  # the 16 m pixel, which made the big error
    gt[0, 0, 6] = np.inf
    evaluation = run("monodepth2", gt, pred)
    # left: gt 2 4 8 vs pred 1 2 6; ratio 4 / 2 = 2; scaled 2 4 12
    assert evaluation.caps["40"].metrics["abs_rel"] == pytest.approx(0.5 / 3)
    assert (evaluation.gt_nonfinite_pixels, evaluation.pred_invalid_pixels) == (1, 1)
    assert np.isfinite(evaluation.caps["40"].metrics["rmse"])


def test_raw_robotcar_gt_is_cropped_by_rnw_and_adds_only():
    gt = np.full((1, 960, 1280), 15.0, dtype=np.float32)
    gt[0, 160:800, 64:1216] = 10.0  # the region the RNW network sees
    gt[0, 400:, 600:] *= 2  # lower right quadrant of the crop is twice as far
    pred = np.full((1, 320, 576), 1.0, dtype=np.float32)
    pred[0, 120:, 268:] = 2.0  # same layout at half the crop's resolution
    rnw = run("rnw", gt, pred)
    assert rnw.gt_cropped and rnw.caps["40"].pixels[0] == 640 * 1152
    assert rnw.caps["40"].metrics["abs_rel"] == pytest.approx(0.0, abs=1e-6)
    assert rnw.caps["40"].ratios[0] == pytest.approx(10.0)
    adds = run("adds", gt, pred)  # rows 160:800 but all 1280 columns: the side strips are in
    assert adds.gt_cropped and adds.caps["40"].pixels[0] == 640 * 1280
    md2 = run("monodepth2", gt, pred)  # no crop: the whole frame
    assert not md2.gt_cropped and md2.caps["40"].pixels[0] == 960 * 1280
    assert 0 < adds.caps["40"].metrics["abs_rel"] < md2.caps["40"].metrics["abs_rel"]
    small = run("rnw", gt[:, ::2, ::2], pred)  # GT at another size is taken as already cropped
    assert not small.gt_cropped and small.caps["40"].pixels[0] == 480 * 640


def test_bad_input_is_refused_clearly():
    with pytest.raises(UserError, match="empty"):
        run("monodepth2", GT[:0], PRED[:0])
    with pytest.raises(UserError, match="2 predictions for 1 ground-truth frames"):
        run("monodepth2", GT, np.concatenate([PRED, PRED]))
    with pytest.raises(UserError, match="no frame has valid ground truth under the 40 m cap"):
        run("monodepth2", np.zeros_like(GT), PRED)
    with pytest.raises(UserError, match="caps .* must be positive metres, got \\[0\\]"):
        run("monodepth2", caps=(0,))
    with pytest.raises(UserError, match="unknown protocol 'kitti'.*monodepth2"):
        get_protocol("kitti")


def test_json_form_has_results_by_cap_counts_and_ratios():
    out = run("adds", caps=(40, 60)).to_dict()
    assert out["protocol"] == "adds"
    assert set(out["results"]) == {"40", "60"} and set(out["results"]["40"]) == {
        "abs_rel", "sq_rel", "rmse", "rmse_log", "a1", "a2", "a3"}
    # ADDS scales before the cap: the same ratio at both caps
    assert out["scale_ratios"]["40"]["median"] == out["scale_ratios"]["60"]["median"] == pytest.approx(1.5)
    assert out["counts"]["frames"] == 1 and out["counts"]["per_cap"]["60"]["pixels"] == 6
    assert "evaluated gt <= 60" in out["protocol_details"]["60"]
