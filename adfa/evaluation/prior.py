"""The median-depth prior: one depth map for every frame, the per-pixel median of a traverse's ground truth.

It knows where the road and the sky usually are and nothing about the image. A method that does not beat it
reads nothing useful from its input; the night-depth study (docs/results/night-depth.md) uses it to tell a
domain gap from a model that has fallen back to its prior.
"""

from __future__ import annotations

import warnings

import numpy as np

from adfa.core.errors import UserError


def median_depth_prior(depths: np.ndarray, what: str = "ground truth") -> np.ndarray:
    """(N, H, W) depths (0 = no ground truth) -> (H, W) per-pixel median of the valid ones; pixels without
    any (the sky) get the largest valid depth."""
    if depths.ndim != 3 or len(depths) == 0:
        raise UserError(f"{what}: need a non-empty N x H x W depth array for the prior, got shape {depths.shape}")
    valid = np.isfinite(depths) & (depths > 0)
    if not valid.any():
        raise UserError(f"{what}: no valid ground-truth depth to build the prior from")
    with warnings.catch_warnings():  # pixels without any GT are all-NaN columns, handled below
        warnings.simplefilter("ignore", RuntimeWarning)
        prior = np.nanmedian(np.where(valid, depths, np.nan).astype(np.float32), axis=0)
    return np.where(np.isfinite(prior), prior, np.float32(depths[valid].max())).astype(np.float32)
