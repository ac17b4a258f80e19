"""The adversarial trainers' part of the training loop (train-night's ADFA and paired reference, train-cyclegan):
a `GameTask` plays a `Game`, one update on a batch of day and a batch of night images, each step.

A trainer subclasses GameTask with `build` (its networks and the game, after the loop seeded), `schedule` (the
optimisers' rates of a step, returned for the log), its curves and progress-bar text; the loop
(adfa.training.loop) does the rest. The log record of an interval holds the last step's rates and the means of
the game's metrics; validation reads `encoder` (F_n, or the CycleGAN cascade) through its frozen decoder.

Batch k of either stream depends only on (seed, k) (`endless_batches`), so a resumed run sees the batches an
unbroken one would. The night stream's seed is offset by NIGHT_SEED_OFFSET, so the two streams visit the
images in unrelated orders; a `paired` game takes one seed for both (batch k holds the same frames by day and
by night).
"""

from __future__ import annotations

from typing import Any, Protocol

from torch import Tensor, nn
from torch.utils.data import Dataset

from adfa.training.batches import endless_batches
from adfa.training.loop import Cadence, TrainingTask
from adfa.training.stopping import Score, StoppingSettings
from adfa.training.validation import FrozenDecoderValidation

NIGHT_SEED_OFFSET = 1_000_003


class Game(Protocol):
    def __call__(self, day: Tensor, night: Tensor) -> dict[str, float]: ...
    def train_mode(self) -> None: ...
    def state(self) -> dict[str, Any]: ...
    def load_state(self, state: dict[str, Any]) -> None: ...


class GameSettings(Protocol):
    """The fields of a trainer config the game task reads (NightConfig, CycleGANConfig)."""

    steps: int
    batch_size: int
    log_every: int
    checkpoint_every: int
    keep_checkpoints: int
    num_workers: int

    @property
    def stopping(self) -> StoppingSettings: ...


class GameTask(TrainingTask):
    """Day and night batches into `game` (made by `build`), one update per step."""

    game: Game
    encoder: nn.Module | None = None  # what validation reads through its frozen decoder

    def __init__(self, day_images: Dataset, night_images: Dataset, config: GameSettings, seed: int, device: str,
                 validation: FrozenDecoderValidation | None, paired: bool = False):
        self.day_images, self.night_images, self.config, self.seed = day_images, night_images, config, seed
        self.device, self.validation, self.paired = device, validation, paired
        if validation is not None:
            self.score = Score("val_abs_rel", False, validation.held_out.name)

    def cadence(self, meta: dict[str, Any]) -> Cadence:
        """The loop's cadence from the config; `meta` goes into every checkpoint."""
        c = self.config
        return Cadence(c.steps, c.log_every, c.checkpoint_every, c.keep_checkpoints,
                       None if self.validation is None else self.validation.every, {"total_steps": c.steps, **meta},
                       c.stopping)

    def schedule(self, step: int) -> dict[str, float]:
        raise NotImplementedError

    def load_state(self, state: dict[str, Any], step: int) -> None:
        self.game.load_state(state)

    def begin(self, start: int, fresh: bool) -> None:
        c, seed = self.config, self.seed
        self.day_batches = endless_batches(self.day_images, c.batch_size, seed, "day images", start, c.num_workers,
                                           self.device)
        self.night_batches = endless_batches(self.night_images, c.batch_size,
                                             seed if self.paired else seed + NIGHT_SEED_OFFSET, "night images",
                                             start, c.num_workers, self.device)
        self.game.train_mode()

    def step(self, k: int) -> dict[str, float]:
        self.rates = self.schedule(k)
        return self.game(next(self.day_batches), next(self.night_batches))

    def summary(self, means: dict[str, Any]) -> dict[str, Any]:
        return {**self.rates, **means}

    def validate(self, step: int) -> dict[str, Any] | None:
        if self.validation is None:
            return None
        return self.validation.record(self.encoder, step, step * self.config.batch_size)

    def describe(self, record: dict[str, Any]) -> str:
        return f"step {record['step']}: {self.validation.held_out.name} Abs Rel {record['val_abs_rel']:.4f}"

    def state(self) -> dict[str, Any]:
        return self.game.state()
