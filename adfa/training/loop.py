"""The training loop: every trainer (train-day, train-night's ADFA and paired reference, train-cyclegan, NetVLAD,
Obj-C5, Sem-C5) is a `TrainingTask` handed to `train`.

The loop alone owns what a run folder holds and when (adfa.core.runs): it starts or reopens the run (rank 0),
seeds, has the task build its networks and continues them from the newest checkpoint; then it runs the steps
with the progress bar, logs the task's interval summary every `log_every` steps (and the task's warning
events), validates at step 0 (a fresh run), every `validate_every` steps and at the end, writes a checkpoint
and the task's curves every `checkpoint_every` steps and at the end, and applies the stopping and selection
rule (adfa.training.stopping). Ctrl-C (one process) is deferred to the end of the step, and a checkpoint of
that whole step is written before KeyboardInterrupt propagates, so `--resume` goes on from it.

Under torchrun every rank runs the loop (adfa.training.distributed): rank 0 alone writes the folder, validates
and shows the bar; the task's `step`, `summary` and `state` run on every rank (they may reduce over ranks),
and what rank 0 decides (the start step, the rule's verdicts) is broadcast.
"""

from __future__ import annotations

import contextlib
import dataclasses
import signal
import sys
import threading
import time
from collections.abc import Iterable, Iterator
from typing import Any

import torch
from tqdm import tqdm

from adfa.core.errors import UserError
from adfa.core.runs import RunDir, seed_everything
from adfa.training.distributed import Context, on_main
from adfa.training.means import RunningMeans
from adfa.training.memory import keep_freed_memory
from adfa.training.stopping import Score, StoppingSettings, Verdict


def alone(device: str | torch.device = "cpu") -> Context:
    """The context of a run in one process on `device`."""
    return Context(0, 1, torch.device(device))


@dataclasses.dataclass(frozen=True)
class Opening:
    """What run.json records of a run (adfa.core.runs.RunDir.start); `resume` None: never continued."""

    kind: str
    inputs: dict[str, Any]
    config: Any
    seed: int
    resume: bool | None
    preprocessing: dict[str, Any] | None
    profile: str


@dataclasses.dataclass(frozen=True)
class Cadence:
    """How long a run trains and how often the loop logs, validates and checkpoints it."""

    total: int                         # steps; their samples are the run's budget
    log_every: int
    checkpoint_every: int
    keep_checkpoints: int
    validate_every: int | None = None  # None: the task does not validate
    meta: dict[str, Any] = dataclasses.field(default_factory=dict)  # into every checkpoint
    stopping: StoppingSettings = StoppingSettings()
    checkpoint_at_start: bool = False  # a fresh run's state before its first step is checkpoint 0


@dataclasses.dataclass
class Outcome:
    step: int | None                   # the last step trained; None: the task was already finished
    record: dict[str, Any]             # the last interval summary logged (or the log's last record)
    selected_step: int | None = None   # the checkpoint the task now holds, where validation selected one


class TrainingTask:
    """One trainer's part of a run. `build` makes the networks (after the loop seeded), `load_state` continues
    them from a checkpoint's `state()`; `begin(start, fresh)` readies the batches of steps start.., `step(k)`
    does the update of step k (0-based) and returns its metrics, whose means over a log interval `summary`
    turns into the logged record. `validate(step)` (rank 0) returns a validation record or None."""

    name = "train"                     # the progress bar's label
    unit = "step"
    score: Score | None = None         # what the stopping and selection rule reads

    def finished(self) -> bool:
        """Whether the run's result is already there (then nothing is built or trained)."""
        return False

    def build(self) -> None:
        raise NotImplementedError

    def load_state(self, state: dict[str, Any], step: int) -> None:
        raise NotImplementedError

    def begin(self, start: int, fresh: bool) -> None:
        """Ready the steps from `start`; `fresh`: no checkpoint was continued."""

    def step(self, k: int) -> dict[str, Any]:
        raise NotImplementedError

    def summary(self, means: dict[str, Any]) -> dict[str, Any]:
        """The log record (less its step) of an interval whose step metrics had these means."""
        return means

    def events(self, record: dict[str, Any]) -> list[dict[str, Any]]:
        """Warning events of a logged record ({"message": ...}), each logged and printed."""
        return []

    def validate(self, step: int) -> dict[str, Any] | None:
        return None

    def describe(self, record: dict[str, Any]) -> str:
        """The line printed for a validation record."""
        return f"step {record['step']}: " + ", ".join(f"{k} {v:.4f}" for k, v in record.items()
                                                       if k.startswith("val_") and isinstance(v, float))

    def say(self, line: str) -> None:
        tqdm.write(line)

    def state(self) -> dict[str, Any]:
        raise NotImplementedError

    def curves(self, run: RunDir) -> None:
        """Redraw the run's curves (after each checkpoint)."""

    def postfix(self, record: dict[str, Any]) -> str:
        return ""

    def already_trained(self, run: RunDir, step: int, total: int) -> None:
        tqdm.write(f"{run.path}: already trained for {step} steps")


def progress(items: Iterable, desc: str, unit: str = "step") -> Iterator:
    """A progress bar over the parts of one step (NetVLAD's triplet batches of an epoch)."""
    return tqdm(items, desc=desc, unit=unit)


@contextlib.contextmanager
def _deferred_interrupt(enabled: bool):
    """Turn Ctrl-C into a flag checked between steps, so the checkpoint written on it is a whole step."""
    flag = {"set": False}
    if not enabled or threading.current_thread() is not threading.main_thread():
        yield flag
        return
    previous = signal.signal(signal.SIGINT, lambda *_: flag.update(set=True))
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


def _open(run: RunDir, task: TrainingTask, opening: Opening, device: str, opened: dict) -> tuple[int, bool] | None:
    """Start or reopen the run (rank 0): (the step to continue from, whether a checkpoint holds it); None when
    the task is already finished. The checkpoint's state goes into `opened`."""
    run.start(opening.kind, opening.inputs, opening.config, opening.seed, opening.resume,
              preprocessing=opening.preprocessing, profile=opening.profile)
    if task.finished():
        return None
    opened["state"], step = run.resume(device)
    return step, opened["state"] is not None


class _Run:
    """One call of `train`: the run, its task, cadence and process context, and the rule's verdict."""

    def __init__(self, run: RunDir, task: TrainingTask, cadence: Cadence, ctx: Context):
        self.run, self.task, self.cadence, self.ctx = run, task, cadence, ctx
        records = run.read_log() if ctx.is_main else []
        self.verdict = Verdict(task.score, cadence.stopping, records)
        self.stopped = any("stopped" in r for r in records)
        # training wall time over every call of the run, carried by its validation and stop records
        self.wall_before = max((float(r.get("wall_s", 0.0)) for r in records), default=0.0)
        self.clock = time.perf_counter()

    def wall_s(self) -> float:
        return round(self.wall_before + time.perf_counter() - self.clock, 1)

    def decide(self, fn) -> Any:
        """What rank 0 decides, on every rank (no collective while the rule is off)."""
        return on_main(self.ctx, fn) if self.cadence.stopping.active else fn()

    def checkpoint(self, step: int) -> None:
        state = self.task.state()
        if self.ctx.is_main:
            self.run.save(step, state, self.cadence.keep_checkpoints, self.cadence.meta or None)
            self.task.curves(self.run)

    def validate(self, step: int) -> tuple[bool, bool]:
        """Validate at `step` (rank 0): (stop by the rule, checkpoint it as the selected step)."""
        def on_rank0() -> tuple[bool, bool]:
            record = self.task.validate(step)
            if record is None:
                return False, False
            record["wall_s"] = self.wall_s()
            best = self.verdict.add(record)
            self.run.log(record)
            self.task.say(self.task.describe(record))
            return self.verdict.should_stop(step / self.cadence.total), best and self.cadence.stopping.select_best

        return self.decide(lambda: on_rank0() if self.ctx.is_main else (False, False))

    def log(self, record: dict[str, Any]) -> None:
        if not self.ctx.is_main:
            return
        self.run.log(record)
        for event in self.task.events(record):
            self.run.log({"step": record["step"], **event})
            tqdm.write(f"warning: step {record['step']}: {event['message']}", file=sys.stderr)

    def stop_record(self, step: int, why: str, samples: int) -> None:
        """The rule's verdict at the run's last step: "plateau" or "budget", and the samples seen."""
        if self.cadence.stopping.stop_at_plateau and self.ctx.is_main:
            seen = self.verdict.points[-1][0] if self.verdict.points else samples
            self.run.log({"step": step, "stopped": why, "samples": seen, "wall_s": self.wall_s()})

    def select(self, held: int) -> int | None:
        """Load the selected checkpoint into the task (every rank), which holds step `held`'s weights; the
        selected step, or None without a selection."""
        selected = self.decide(lambda: self.verdict.selected_step if self.ctx.is_main else None)
        if selected is not None and selected != held:
            self.task.load_state(self.run.load(self.run.checkpoint_path(selected), self.ctx.device)[0], selected)
        return selected


def train(run: RunDir, task: TrainingTask, opening: Opening, cadence: Cadence, ctx: Context | None = None,
          progress_bar: bool = True, samples_per_step: int = 1) -> Outcome:
    """Train `task` in `run` for `cadence.total` steps (or until the rule stops it), continuing the run's
    newest checkpoint; `ctx`: torchrun's processes, or one on the CPU. `samples_per_step`: a step's samples (all
    ranks), for the stop record where no validation counted them."""
    ctx = ctx or alone()
    keep_freed_memory()
    opened: dict[str, Any] = {}
    begun = on_main(ctx, lambda: _open(run, task, opening, str(ctx.device), opened))
    if begun is None:
        return Outcome(None, {})
    start, resumed = begun
    seed_everything(opening.seed)
    task.build()
    if resumed:
        state = opened["state"] if ctx.is_main else run.load(run.checkpoint_path(start), ctx.device)[0]
        task.load_state(state, start)
    this = _Run(run, task, cadence, ctx)
    if start >= cadence.total or this.decide(lambda: this.stopped):
        if ctx.is_main:
            task.already_trained(run, start, cadence.total)
        records = run.read_log()
        return Outcome(start, records[-1] if records else {"step": start}, this.select(start))
    task.begin(start, not resumed)
    if not resumed:
        keep = bool(cadence.validate_every) and this.validate(0)[1]  # the untrained networks may be the best
        if cadence.checkpoint_at_start or keep:
            this.checkpoint(0)
    done, record = _steps(this, start, progress_bar and ctx.is_main, samples_per_step)
    return Outcome(done, record, this.select(done))


def _steps(this: _Run, start: int, shown: bool, samples_per_step: int) -> tuple[int, dict[str, Any]]:
    """Steps start.. of the run: the last step trained and the last interval record."""
    task, cadence, total = this.task, this.cadence, this.cadence.total
    bar = tqdm(total=total, initial=start, desc=task.name, unit=task.unit, disable=not shown, dynamic_ncols=True)
    means = RunningMeans()
    record: dict[str, Any] = {"step": start}
    done = saved = start
    with _deferred_interrupt(not this.ctx.distributed) as interrupt:
        try:
            for k in range(start, total):
                try:
                    means.add(task.step(k))
                except UserError as err:
                    raise UserError(f"{this.run.path}: step {k + 1}: {err}") from None
                done = k + 1
                bar.update(1)
                if done % cadence.log_every == 0 or done == total:
                    record = {"step": done, **task.summary(means.pop())}
                    bar.set_postfix_str(task.postfix(record))
                    this.log(record)
                stop = keep = False
                if cadence.validate_every and (done % cadence.validate_every == 0 or done == total):
                    stop, keep = this.validate(done)
                if stop or done == total:
                    this.stop_record(done, "plateau" if stop else "budget", done * samples_per_step)
                if stop or keep or done % cadence.checkpoint_every == 0 or done == total:
                    this.checkpoint(done)
                    saved = done
                if stop or interrupt["set"]:
                    break
        except RuntimeError:
            if not interrupt["set"]:  # a DataLoader worker stopped by the same Ctrl-C is no error of its own
                raise
        finally:
            bar.close()
        if interrupt["set"]:
            if done > saved:
                this.checkpoint(done)
            raise KeyboardInterrupt
    return done, record
