"""The resolution floor: the ground truth itself reduced to a network's output size, as a network would
predict it (disparity averaged over each output pixel's area, the sky at disparity 0), then scored against
the full-size ground truth. Its error is what the resolution alone costs, before anything is learnt."""

from __future__ import annotations

import numpy as np

from adfa.core.errors import UserError


def reduced_ground_truth(depths: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(N, H, W) depths (0 or non-finite = no ground truth, read as the sky: infinitely far) -> (N, h, w)
    depths of the area-averaged disparity; output pixels with no finite depth under them are infinite."""
    import cv2

    height, width = size
    if depths.ndim != 3 or len(depths) == 0:
        raise UserError(f"need a non-empty N x H x W depth array, got shape {depths.shape}")
    if not (0 < height <= depths.shape[1] and 0 < width <= depths.shape[2]):
        raise UserError(f"the reduced size {height}x{width} must lie within the ground truth's "
                        f"{depths.shape[1]}x{depths.shape[2]}")
    with np.errstate(divide="ignore", invalid="ignore"):
        disparity = np.where(np.isfinite(depths) & (depths > 0), 1.0 / depths, 0.0).astype(np.float32)
    reduced = np.stack([cv2.resize(d, (width, height), interpolation=cv2.INTER_AREA) for d in disparity])
    with np.errstate(divide="ignore"):
        return (1.0 / reduced).astype(np.float32)
