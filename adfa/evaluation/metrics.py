"""The seven depth metrics of Eigen et al. as Monodepth2's `compute_errors` defines them.

With d the ground truth and p the prediction over the N evaluated pixels of one image:
    abs_rel  = mean(|d - p| / d)            sq_rel = mean((d - p)^2 / d)
    rmse     = sqrt(mean((d - p)^2))        rmse_log = sqrt(mean((log d - log p)^2))
    a_k      = mean(max(d / p, p / d) < 1.25^k),  k = 1, 2, 3
The paper's Table 1 reports these (logRMSE = rmse_log, delta < 1.25^k = a_k) as means over images.
"""

from __future__ import annotations

import numpy as np

METRIC_NAMES = ("abs_rel", "sq_rel", "rmse", "rmse_log", "a1", "a2", "a3")
HIGHER_IS_BETTER = frozenset({"a1", "a2", "a3"})


def compute_errors(gt: np.ndarray, pred: np.ndarray) -> dict[str, float]:
    """The metrics of one image from its valid pixels (1-D arrays of positive depths, same length)."""
    gt = np.asarray(gt, dtype=np.float64)
    pred = np.asarray(pred, dtype=np.float64)
    if gt.shape != pred.shape or gt.ndim != 1 or gt.size == 0:
        raise ValueError(f"need two equal non-empty 1-D arrays, got {gt.shape} and {pred.shape}")
    thresh = np.maximum(gt / pred, pred / gt)
    diff = gt - pred
    return {
        "abs_rel": float(np.mean(np.abs(diff) / gt)),
        "sq_rel": float(np.mean(diff**2 / gt)),
        "rmse": float(np.sqrt(np.mean(diff**2))),
        "rmse_log": float(np.sqrt(np.mean((np.log(gt) - np.log(pred)) ** 2))),
        "a1": float(np.mean(thresh < 1.25)),
        "a2": float(np.mean(thresh < 1.25**2)),
        "a3": float(np.mean(thresh < 1.25**3)),
    }
