"""Mixed precision: bfloat16 autocast of the networks where the hardware multiplies bf16 natively.

CUDA always; a CPU only with AMX (`amx_bf16`) or AVX512-BF16 (`avx512_bf16`), read from /proc/cpuinfo at run
time (the development hosts differ: one has both, an earlier one neither, where bf16 would be emulated and
slower than fp32). `VPR_NIGHT_BF16=0` or `=1` overrides the detection. Only the networks' forward passes run
under autocast; the disparity heads (adfa.nets.depth_decoder) and the losses stay in float32.
"""

from __future__ import annotations

import contextlib
import functools
import os
from pathlib import Path

import torch

BF16_CPU_FLAGS = ("amx_bf16", "avx512_bf16")


@functools.cache
def cpu_bf16_flags(cpuinfo: str = "/proc/cpuinfo") -> tuple[str, ...]:
    """The bf16 matrix-instruction flags this CPU reports (empty where it has none, or on another OS)."""
    try:
        text = Path(cpuinfo).read_text(errors="replace")
    except OSError:
        return ()
    flags = set()
    for line in text.splitlines():
        if line.startswith("flags"):
            flags.update(line.partition(":")[2].split())
    return tuple(f for f in BF16_CPU_FLAGS if f in flags)


def bf16_supported(device: torch.device | str) -> bool:
    """Whether bf16 autocast pays on `device`: CUDA, or a CPU with native bf16 matrix products."""
    override = os.environ.get("VPR_NIGHT_BF16")
    if override in ("0", "1"):
        return override == "1"
    kind = torch.device(device).type
    return kind == "cuda" or (kind == "cpu" and bool(cpu_bf16_flags()))


def autocast(enabled: bool, device: torch.device | str):
    """A bf16 autocast context for the networks where `enabled` and supported, else a no-op context."""
    device = torch.device(device)
    if enabled and bf16_supported(device):
        return torch.autocast(device.type, dtype=torch.bfloat16)
    return contextlib.nullcontext()
