"""The machine's limit, measured in the same run as the benchmark that quotes it.

The peak fp32 rate is the fastest of `repeats` 4096 x 4096 matrix products (2 * 4096^3 FLOP each) at the
benchmark's thread count: the best a dense kernel reaches here. ../shared/facts/machine.md recorded 80-85
GFLOP/s on 2 threads; the same command gave ~200 GFLOP/s on the host of 2026-12-15, so a constant would
misstate the share of peak by 2.4x.
"""

from __future__ import annotations

import time

import torch

SIDE = 4096


def peak_gflops(repeats: int = 5) -> float:
    """Fastest fp32 matrix-product rate in GFLOP/s at the current `torch.get_num_threads()`."""
    gen = torch.Generator().manual_seed(0)
    a, b = torch.randn(SIDE, SIDE, generator=gen), torch.randn(SIDE, SIDE, generator=gen)
    a @ b  # warm-up
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - start)
    return 2 * SIDE**3 / best / 1e9
