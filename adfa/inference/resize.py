"""Resizing depth maps to the ground truth's size, the way each protocol's reference code does it."""

from __future__ import annotations

import numpy as np

RESIZE_MODES = ("bilinear-disparity", "nearest")


def resize_depth(depth: np.ndarray, size: tuple[int, int], mode: str = "bilinear-disparity") -> np.ndarray:
    """`depth` (h, w) resized to `size` (H, W) as float32.

    "bilinear-disparity" interpolates 1 / depth bilinearly and inverts, as Monodepth2's evaluate_depth.py
    resizes the predicted disparity before converting it; "nearest" copies the nearest depth (RNW). Pixels
    that are not finite positive depths become NaN before resizing, so they stay invalid (and may spread
    to the neighbours they touch) instead of being blended into finite values.
    """
    import cv2

    if mode not in RESIZE_MODES:
        raise ValueError(f"unknown resize mode {mode!r}; choose one of {', '.join(RESIZE_MODES)}")
    depth = np.asarray(depth, dtype=np.float32)
    height, width = size
    if depth.shape == (height, width):
        return depth
    with np.errstate(invalid="ignore"):
        depth = np.where(np.isfinite(depth) & (depth > 0), depth, np.float32(np.nan))
    if mode == "nearest":
        return cv2.resize(depth, (width, height), interpolation=cv2.INTER_NEAREST)
    disp = cv2.resize(np.ascontiguousarray(1.0 / depth), (width, height), interpolation=cv2.INTER_LINEAR)
    with np.errstate(divide="ignore"):
        return (1.0 / disp).astype(np.float32)
