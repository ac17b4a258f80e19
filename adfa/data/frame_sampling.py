"""Frame sampling: GPS-uniform for place recognition (paper, Sec. 4.1: first 6000 frames, one every ~2 m), and
evenly spread over an index range."""

from __future__ import annotations

import numpy as np


def sample_by_distance(positions: np.ndarray, spacing_m: float = 2.0, first_n: int | None = None) -> np.ndarray:
    """Indices of frames kept so that consecutive kept frames are about `spacing_m` apart.

    Greedy along the traverse: the first frame is kept, then each frame at least `spacing_m` (straight-line,
    so GPS jitter while the car waits does not add up) from the last kept one. `first_n` limits the pool to
    the first N frames, as the paper does before sampling. Frames with a NaN position are never kept.
    """
    positions = np.asarray(positions, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] != 2:
        raise ValueError(f"positions must be (N, 2), got {positions.shape}")
    if spacing_m <= 0:
        raise ValueError("spacing_m must be positive")
    if first_n is not None:
        positions = positions[:first_n]
    kept: list[int] = []
    last = None
    for i, point in enumerate(positions):
        if np.isnan(point).any():
            continue
        if last is None or np.hypot(*(point - last)) >= spacing_m:
            kept.append(i)
            last = point
    return np.array(kept, dtype=np.int64)


def spread_indices(count: int, limit: int) -> np.ndarray:
    """Up to `limit` indices spread evenly over range(count), first and last included (all when count <= limit)."""
    return np.unique(np.linspace(0, count - 1, min(count, limit)).round().astype(np.int64))
