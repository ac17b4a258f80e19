"""Discriminator-collapse detection.

A D_i has collapsed, for the adaptation, in either of two ways:
- "separates": it tells day from night features (almost) perfectly for several log intervals in a row, so
  -log D_i(f_n) saturates and F_n learns little from it;
- "constant": its logits no longer depend on the input (spread ~0), so it gives F_n no signal at all.
Each onset is reported once; a D_i that recovers may be reported again later.
"""

from __future__ import annotations

CONSTANT_LOGIT_STD = 1e-4


class CollapseMonitor:
    """Watches each stage's interval means `acc_<k>` and `logit_std_<k>`; `check` returns new collapse events."""

    def __init__(self, stage_keys, accuracy: float, patience: int):
        self.keys = list(stage_keys)
        self.accuracy = accuracy
        self.patience = patience
        self._streak = dict.fromkeys(self.keys, 0)
        self._reported: dict[str, str | None] = dict.fromkeys(self.keys)

    def check(self, means: dict[str, float]) -> list[dict]:
        events = []
        for k in self.keys:
            if means[f"logit_std_{k}"] < CONSTANT_LOGIT_STD:
                kind = "constant"
            else:
                self._streak[k] = self._streak[k] + 1 if means[f"acc_{k}"] >= self.accuracy else 0
                kind = "separates" if self._streak[k] >= self.patience else None
            if kind is not None and self._reported[k] != kind:
                events.append({"event": "discriminator-collapse", "stage": k, "kind": kind,
                               "accuracy": means[f"acc_{k}"], "message": self._message(k, kind, means)})
            self._reported[k] = kind
        return events

    def _message(self, k: str, kind: str, means: dict[str, float]) -> str:
        if kind == "constant":
            return f"discriminator {k} collapsed: its output no longer depends on its input (F_n gets no signal)"
        return (f"discriminator {k} collapsed: it separates day from night features ({means[f'acc_{k}']:.1%} "
                f"accurate for {self._streak[k]} log intervals), so F_n's loss saturates; consider a lower "
                "learning rate or fewer adapted stages")
