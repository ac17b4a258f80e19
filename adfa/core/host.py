"""The machine a timing came from: the CPU's name and vector extension, and its fp32 matrix-product peak,
measured, since the development hosts' CPUs differ from session to session (docs/benchmarks.md)."""

from __future__ import annotations

import time
from pathlib import Path

SIDE = 4096


def cpu_name(cpuinfo: str = "/proc/cpuinfo") -> str:
    """The CPU's model name and its widest vector extension (AVX-512, AVX2), from /proc/cpuinfo; the machine
    type where there is none (another OS)."""
    import platform

    try:
        text = Path(cpuinfo).read_text(errors="replace")
    except OSError:
        return platform.processor() or platform.machine()
    fields = dict(line.partition(":")[::2] for line in text.splitlines() if ":" in line)
    fields = {k.strip(): v.strip() for k, v in fields.items()}
    flags = set(fields.get("flags", "").split())
    vector = next((name for flag, name in (("avx512f", "AVX-512"), ("avx2", "AVX2")) if flag in flags), "no AVX2")
    return f"{fields.get('model name', platform.machine())} ({vector})"


def peak_gflops(repeats: int = 5, dtype=None, side: int = SIDE) -> float:
    """Fastest `dtype` (default float32) `side` x `side` matrix-product rate in GFLOP/s at the current
    `torch.get_num_threads()`: the best a dense kernel reaches on this machine now."""
    import torch

    gen = torch.Generator().manual_seed(0)
    a, b = (torch.randn(side, side, generator=gen).to(dtype or torch.float32) for _ in range(2))
    a @ b  # warm-up
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - start)
    return 2 * side**3 / best / 1e9
