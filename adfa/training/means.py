"""Running means of the step metrics between log lines."""

from __future__ import annotations

from collections import defaultdict


class RunningMeans:
    """Sums metric dicts until `pop` returns their means and starts over."""

    def __init__(self):
        self._sums: dict[str, float] = defaultdict(float)
        self._count = 0

    def add(self, metrics: dict[str, float]) -> None:
        for k, v in metrics.items():
            self._sums[k] += v
        self._count += 1

    def pop(self) -> dict[str, float]:
        means = {k: v / max(self._count, 1) for k, v in self._sums.items()}
        self._sums.clear()
        self._count = 0
        return means
