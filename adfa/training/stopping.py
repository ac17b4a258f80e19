"""The stopping and selection rule of every trainer, which the training loop applies (adfa.training.loop).

Plateau: a run stops once its validation score improved by less than TOLERANCE (1%) relative over the last
quarter of the samples it has seen, and over no fewer than its last PATIENCE validations (the best score so
far against the best of the validations before that window), after at least MIN_VALIDATIONS validations and
never before MIN_SHARE of its budget; otherwise it stops at its sample budget (its steps times its batch). The
patience and the share keep one noisy validation early in a run from stopping it: in the reference rerun of
2026-12-24 the quarter-only rule stopped Monodepth2 (Night) at 1,500 of 4,000 steps and CycleGAN at 2,000 of
8,000, each after a single validation that did not improve. Selection: the validation with the best score so
far names the run's selected checkpoint (`selected_step`, `selected_on` in each validation record), which the
loop keeps and readers load. Both are off by default (`StoppingSettings`), so a run trains for its steps and
readers take its newest checkpoint.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

from adfa.core.config import RECORDED_WHEN_SET

TOLERANCE = 0.01
WINDOW = 0.25
MIN_VALIDATIONS = 4
PATIENCE = 3
MIN_SHARE = 0.5


@dataclasses.dataclass(frozen=True)
class StoppingSettings:
    """A stage's switches of the rule (each trainer's config inherits them); recorded in run.json when set."""

    stop_at_plateau: bool = dataclasses.field(default=False, metadata=RECORDED_WHEN_SET)
    select_best: bool = dataclasses.field(default=False, metadata=RECORDED_WHEN_SET)

    @property
    def stopping(self) -> StoppingSettings:
        return StoppingSettings(self.stop_at_plateau, self.select_best)

    @property
    def active(self) -> bool:
        return self.stop_at_plateau or self.select_best


@dataclasses.dataclass(frozen=True)
class Score:
    """The validation metric the rule reads: its key in a validation record, its direction and what it
    scores (the validation traverse, recorded as `selected_on`)."""

    key: str
    higher_is_better: bool
    on: str


def relative_gain(before: float, now: float, higher_is_better: bool) -> float:
    """How much better `now` is than `before`, relative to `before` (negative: worse)."""
    gain = now - before if higher_is_better else before - now
    if before == 0:
        return math.inf if gain > 0 else 0.0
    return gain / abs(before)


def plateaued(points: Sequence[tuple[int, float]], higher_is_better: bool, tolerance: float = TOLERANCE,
              window: float = WINDOW, min_validations: int = MIN_VALIDATIONS, patience: int = PATIENCE) -> bool:
    """Whether validations (samples seen, score), in order, say the curve has flattened: at least
    `min_validations` of them, and the best score gained less than `tolerance` over the last `window` of the
    samples and over the last `patience` validations, whichever reaches further back."""
    if len(points) < max(min_validations, 1):
        return False
    seen = points[-1][0]
    before_window = points[:max(0, len(points) - patience)]
    earlier = [score for samples, score in before_window if samples <= (1 - window) * seen]
    if not earlier:
        return False
    best = max if higher_is_better else min
    return relative_gain(best(earlier), best(s for _, s in points), higher_is_better) < tolerance


class Verdict:
    """The rule's state over one run: its validations so far, the selected one, and whether to stop."""

    def __init__(self, score: Score | None, settings: StoppingSettings, records: Sequence[dict] = ()):
        self.score, self.settings = score, settings
        self.points: list[tuple[int, float]] = []
        self.selected: tuple[int, float] | None = None
        for record in records:
            if score is not None and score.key in record:
                self.add(record)

    def add(self, record: dict) -> bool:
        """Take in a validation record (with its step and samples); True when it is the best so far. With
        `select_best`, the record gains the selection's fields."""
        if self.score is None:
            return False
        value = float(record[self.score.key])
        self.points.append((int(record.get("samples", record["step"])), value))
        best = self.selected is None or relative_gain(self.selected[1], value, self.score.higher_is_better) > 0
        if best:
            self.selected = (int(record["step"]), value)
        if self.settings.select_best:
            record.update(selected_step=self.selected[0], selected_on=self.score.on)
        return best

    def should_stop(self, share: float) -> bool:
        """Whether the rule stops the run, `share` of its budget trained."""
        return self.settings.stop_at_plateau and self.score is not None and share >= MIN_SHARE and \
            plateaued(self.points, self.score.higher_is_better)

    @property
    def selected_step(self) -> int | None:
        return self.selected[0] if self.settings.select_best and self.selected is not None else None
