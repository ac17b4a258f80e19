"""Per-image median scaling (Zhou et al. 2017, as the paper's Sec. 4.1 says) and the spread of the ratios.

A monocular model predicts depth up to scale, so each prediction is multiplied by
    s = median(d) / median(p)
over the image's evaluated pixels. Monodepth2 reports the median of the ratios and the standard deviation
of ratio / median: a small spread means the model's scale is consistent from image to image.
"""

from __future__ import annotations

import numpy as np


def median_ratio(gt: np.ndarray, pred: np.ndarray) -> float:
    """s = median(gt) / median(pred) over matching 1-D arrays of valid pixels."""
    return float(np.median(gt) / np.median(pred))


def ratio_stats(ratios: np.ndarray) -> dict[str, float | None]:
    """Median, relative spread (std of ratio / median, Monodepth2's), min and max; None where none given."""
    ratios = np.asarray(ratios, dtype=np.float64)
    ratios = ratios[np.isfinite(ratios)]
    if ratios.size == 0:
        return {"median": None, "std_rel": None, "min": None, "max": None}
    med = float(np.median(ratios))
    return {"median": med, "std_rel": float(np.std(ratios / med)), "min": float(ratios.min()),
            "max": float(ratios.max())}
