"""The paper's learning-rate schedule (Sec. 4.2): the initial rate, halved after 3/5 and again after 4/5 of
the iterations."""

from __future__ import annotations


def halving_factor(step: int, total_steps: int) -> float:
    """Multiplier of the initial learning rate at `step` (0-based) of `total_steps`."""
    if step >= total_steps * 4 / 5:
        return 0.25
    if step >= total_steps * 3 / 5:
        return 0.5
    return 1.0


def set_lr(optimizer, lr: float) -> None:
    for group in optimizer.param_groups:
        group["lr"] = lr
