"""The machine's limit, measured in the same run as the benchmark that quotes it.

The peak rate is the fastest of `repeats` 4096 x 4096 matrix products (2 * 4096^3 FLOP each) at the
benchmark's thread count: the best a dense kernel reaches here, in float32 or in bfloat16 (AMX where the CPU
has it). ../shared/facts/machine.md recorded 80-85 GFLOP/s fp32 on 2 threads; the same command gave ~200-320
GFLOP/s on the hosts of 2026-12-15, and bf16 5.7x fp32, so a constant would misstate the share of peak.
"""

from __future__ import annotations

import torch

from adfa.core.host import peak_gflops


def peaks() -> dict[str, float | None]:
    """{"fp32": GFLOP/s, "bf16": GFLOP/s, or None where the CPU has no native bf16 (emulated: no peak)}."""
    from adfa.core.precision import bf16_supported

    return {"fp32": peak_gflops(), "bf16": peak_gflops(dtype=torch.bfloat16) if bf16_supported("cpu") else None}


def describe(peak: dict[str, float | None]) -> str:
    """The peaks and the CPU's bf16 flags, for a benchmark's header."""
    from adfa.core.precision import cpu_bf16_flags

    bf16 = (f"bf16 {peak['bf16']:,.0f} GFLOP/s, native ({', '.join(cpu_bf16_flags())})" if peak["bf16"] else
            "bf16 not native on this CPU: bf16 autocast is off, its rows run fp32")
    return f"peak fp32 {peak['fp32']:,.0f} GFLOP/s, {bf16} (4096^2 matrix products, this run)"


def share_text(gflops: float, peak_gflops: float) -> str:
    """`gflops` as a share of the measured peak: whole percent from 10%, two significant digits below (a small
    input's bf16 rate is a fraction of a percent of the AMX peak, not 0%); "-" without a peak."""
    if not peak_gflops:
        return "-"
    percent = 100 * gflops / peak_gflops
    return f"{percent:.0f}%" if percent >= 10 else f"{percent:.2g}%"


def gflop_of(call) -> float:
    """GFLOP of one `call()`: its convolutions and matrix products, forward and backward, as torch's
    FlopCounterMode counts them."""
    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False) as counter:
        call()
    return counter.get_total_flops() / 1e9
