"""The resumable loop of the adversarial trainers (train-night's ADFA and paired reference, train-cyclegan).

A trainer starts its run (`RunDir.start`), seeds and builds its networks, and hands this loop a `Game`: one
update on a batch of day and a batch of night images. The loop continues from the run's newest checkpoint,
sets the learning rates of each step (`schedule`), logs the interval means of the game's metrics every
`log_every` steps, the held-out error every `validation.every` steps (and at step 0 and the end), and writes a
checkpoint and the curves every `checkpoint_every` steps and at the end.

Batch k of either stream depends only on (seed, k) (`endless_batches`), so a resumed run sees the batches an
unbroken one would. The night stream's seed is offset by NIGHT_SEED_OFFSET, so the two streams visit the
images in unrelated orders; a `paired` game takes one seed for both (batch k holds the same frames by day and
by night).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any, Protocol

from torch import Tensor, nn
from torch.utils.data import Dataset
from tqdm import tqdm

from adfa.core.runs import RunDir
from adfa.training.batches import endless_batches
from adfa.training.means import RunningMeans
from adfa.training.memory import keep_freed_memory
from adfa.training.validation import FrozenDecoderValidation

NIGHT_SEED_OFFSET = 1_000_003


class Game(Protocol):
    def __call__(self, day: Tensor, night: Tensor) -> dict[str, float]: ...
    def train_mode(self) -> None: ...
    def state(self) -> dict[str, Any]: ...
    def load_state(self, state: dict[str, Any]) -> None: ...


class LoopSettings(Protocol):
    """The fields of a trainer config the loop reads (NightConfig, CycleGANConfig)."""

    steps: int
    batch_size: int
    log_every: int
    checkpoint_every: int
    keep_checkpoints: int
    num_workers: int


class Monitor(Protocol):
    def check(self, record: dict[str, float]) -> list[dict[str, Any]]: ...


def run_adversarial(run: RunDir, game: Game, day_images: Dataset, night_images: Dataset, config: LoopSettings,
                    seed: int, *, name: str, schedule: Callable[[int], dict[str, float]],
                    postfix: Callable[[dict[str, float]], str], curves: Callable[[RunDir], None],
                    meta: dict[str, Any], paired: bool = False, monitor: Monitor | None = None,
                    validation: FrozenDecoderValidation | None = None, encoder: nn.Module | None = None,
                    device: str = "cpu", progress: bool = True) -> None:
    """Train `game` in `run` up to `config.steps`. `schedule(step)` sets the optimisers' rates of a step and
    returns them for the log; `monitor.check(record)` turns a log record into warning events (logged too);
    `encoder` is what `validation` reads through its frozen decoder; `meta` goes into every checkpoint."""
    keep_freed_memory()
    state, start = run.resume(device)
    if state is not None:
        game.load_state(state)
    if start >= config.steps:
        tqdm.write(f"{run.path}: already trained for {start} steps")
        return
    day_batches = endless_batches(day_images, config.batch_size, seed, "day images", start, config.num_workers,
                                  device)
    night_batches = endless_batches(night_images, config.batch_size, seed if paired else seed + NIGHT_SEED_OFFSET,
                                    "night images", start, config.num_workers, device)
    means = RunningMeans()

    def validate(done: int) -> None:
        if validation is not None:
            record = validation.record(encoder, done, done * config.batch_size)
            run.log(record)
            tqdm.write(f"step {done}: {validation.held_out.name} Abs Rel {record['val_abs_rel']:.4f}")

    game.train_mode()
    if start == 0:
        validate(0)
    bar = tqdm(range(start, config.steps), initial=start, total=config.steps, desc=name, unit="step",
               dynamic_ncols=True, disable=not progress)
    for step in bar:
        rates = schedule(step)
        means.add(game(next(day_batches), next(night_batches)))
        done = step + 1
        if done % config.log_every == 0 or done == config.steps:
            record = {"step": done, **rates, **means.pop()}
            run.log(record)
            for event in monitor.check(record) if monitor is not None else []:
                run.log({"step": done, **event})
                tqdm.write(f"warning: step {done}: {event['message']}", file=sys.stderr)
            bar.set_postfix_str(postfix(record))
        if validation is not None and (done % validation.every == 0 or done == config.steps):
            validate(done)
        if done % config.checkpoint_every == 0 or done == config.steps:
            run.save(done, game.state(), config.keep_checkpoints, {"total_steps": config.steps, **meta})
            curves(run)
