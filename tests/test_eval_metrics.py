"""Metric definitions, median-ratio statistics and depth resizing on examples small enough to do by hand."""

import math

import numpy as np
import pytest

from adfa.evaluation.metrics import METRIC_NAMES, compute_errors
from adfa.evaluation.scaling import median_ratio, ratio_stats
from adfa.inference.resize import resize_depth


def test_metrics_match_hand_computation():
    gt = np.array([1.0, 2.0, 4.0, 10.0])
    pred = np.array([1.0, 3.0, 2.0, 10.0])
    err = compute_errors(gt, pred)
    assert list(err) == list(METRIC_NAMES)
    # |d-p|/d: 0, 0.5, 0.5, 0 ; (d-p)^2/d: 0, 0.5, 1, 0 ; (d-p)^2: 0, 1, 4, 0
    assert err["abs_rel"] == pytest.approx(1.0 / 4)
    assert err["sq_rel"] == pytest.approx(1.5 / 4)
    assert err["rmse"] == pytest.approx(math.sqrt(5 / 4))
    assert err["rmse_log"] == pytest.approx(math.sqrt((math.log(2 / 3) ** 2 + math.log(2) ** 2) / 4))
    # max(d/p, p/d): 1, 1.5, 2, 1 -> below 1.25: 2 of 4; below 1.5625: 3 (1.5); below 1.953: 3 (2 > 1.953)
    assert (err["a1"], err["a2"], err["a3"]) == (0.5, 0.75, 0.75)


def test_metrics_are_symmetric_only_where_defined_so():
    gt, pred = np.array([2.0]), np.array([4.0])
    forward, backward = compute_errors(gt, pred), compute_errors(pred, gt)
    assert forward["abs_rel"] == 1.0 and backward["abs_rel"] == 0.5  # relative to the ground truth
    assert forward["rmse"] == backward["rmse"] == 2.0
    assert forward["rmse_log"] == pytest.approx(backward["rmse_log"])
    assert forward["a3"] == 0.0  # ratio 2 is above 1.25^3


def test_metrics_refuse_mismatched_or_empty_input():
    with pytest.raises(ValueError):
        compute_errors(np.ones(3), np.ones(2))
    with pytest.raises(ValueError):
        compute_errors(np.ones(0), np.ones(0))


def test_median_ratio_and_spread():
    assert median_ratio(np.array([2.0, 4.0, 100.0]), np.array([1.0, 1.0, 2.0])) == 4.0
    stats = ratio_stats(np.array([1.0, 2.0, 4.0, np.nan]))  # NaN = frame not evaluated
    assert stats["median"] == 2.0 and (stats["min"], stats["max"]) == (1.0, 4.0)
    assert stats["std_rel"] == pytest.approx(np.std([0.5, 1.0, 2.0]))
    assert ratio_stats(np.array([np.nan]))["median"] is None


def test_resize_interpolates_disparity_not_depth():
    depth = np.array([[1.0, 2.0]], dtype=np.float32)
    # cv2's half-pixel bilinear from 2 to 4 columns samples x = -0.25, 0.25, 0.75, 1.25 (edges clamped)
    # in disparity [1, 0.5]: 1, 0.875, 0.625, 0.5
    np.testing.assert_allclose(resize_depth(depth, (1, 4)), [[1, 1 / 0.875, 1 / 0.625, 2]], rtol=1e-6)
    np.testing.assert_array_equal(resize_depth(depth, (1, 4), "nearest"), [[1, 1, 2, 2]])
    same = resize_depth(depth.astype(np.float64), (1, 2))
    assert same.dtype == np.float32
    np.testing.assert_array_equal(same, depth)


def test_resize_keeps_invalid_pixels_invalid():
    depth = np.array([[1.0, np.inf, 2.0, 2.0]], dtype=np.float32)
    out = resize_depth(depth, (1, 8))
    assert np.isnan(out[0, 2:4]).all()  # around the infinite value
    assert np.isfinite(out[0, -2:]).all() and out[0, -1] == pytest.approx(2.0)
    with pytest.raises(ValueError, match="unknown resize mode"):
        resize_depth(depth, (1, 8), "cubic")
