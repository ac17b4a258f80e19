"""train-day: the day-depth model trained by the training loop (adfa.training.loop) into a "day-depth" run,
one process or torchrun's N.

Adam at the profile's rate (the paper's 1e-4; higher in the demo profile), halved at 3/5 and 4/5 of the
steps (Sec. 4.2). The loop writes the folder on rank 0: run.json, log.jsonl every `log_every` steps (means over
the interval and the ranks), a loss-curve PNG and atomic checkpoints every `checkpoint_every` steps and at the
end. A SIGKILL loses the steps since the last checkpoint; `resume` continues from it with the same samples,
schedule and RNG states.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import Any

import torch
from torch.utils.data import DataLoader, Dataset

from adfa.core import precision
from adfa.core.config import config_to_dict
from adfa.core.preprocessing import Preprocessing
from adfa.core.run_kinds import DAY_DEPTH
from adfa.core.runs import RunDir, seed_everything
from adfa.nets.day_depth import DayDepthModel
from adfa.train_day import state as ckpt
from adfa.train_day.config import TrainDayConfig
from adfa.train_day.sample_order import StepBatches
from adfa.train_day.step import make_optimizer, train_step
from adfa.training.curves import plot_curves
from adfa.training.distributed import Context, gather, mean_over_ranks
from adfa.training.loop import Cadence, Opening, TrainingTask, train
from adfa.training.schedule import halving_factor
from adfa.training.stopping import Score
from adfa.training.validation import HeldOutDepth

LOSS_CURVE = "loss.png"
LOGGED = ("loss", "photometric", "smoothness", "automask_kept")
CURVE_PANELS = {"loss": ["loss", "photometric"], "automask": ["automask_kept"], "held-out Abs Rel": ["val_abs_rel"]}


@dataclass
class TrainResult:
    model: DayDepthModel
    step: int
    record: dict[str, Any]  # the last log record


def total_steps(config: TrainDayConfig, num_samples: int) -> int:
    return config.steps or config.epochs * (num_samples // config.batch_size)


def _to_device(batch: dict[str, torch.Tensor], device: torch.device) -> dict[str, torch.Tensor]:
    return {k: v.to(device, non_blocking=True) if isinstance(v, torch.Tensor) else v for k, v in batch.items()}


class DayTask(TrainingTask):
    """train-day's part of the loop: the four networks, Adam and its halving schedule, the sample order."""

    name = "train-day"

    def __init__(self, run: RunDir, config: TrainDayConfig, dataset: Dataset, ctx: Context, seed: int, total: int,
                 validation: HeldOutDepth | None):
        self.run, self.config, self.dataset, self.ctx, self.seed, self.total = run, config, dataset, ctx, seed, total
        self.validation = validation
        if validation is not None:
            self.score = Score("val_abs_rel", False, validation.name)

    def build(self) -> None:
        config, ctx = self.config, self.ctx
        self.model = DayDepthModel(config.architecture).to(ctx.device)
        if config.channels_last:
            self.model = self.model.to(memory_format=torch.channels_last)
        self.optimizer = make_optimizer(self.model, config)
        self.scheduler = torch.optim.lr_scheduler.LambdaLR(self.optimizer,
                                                           lambda step: halving_factor(step, self.total))
        seed_everything(self.seed * 1000 + ctx.rank)  # each rank its own noise and augmentation

    def load_state(self, state: dict[str, Any], step: int) -> None:
        ckpt.restore(state, step, self.run.checkpoint_path(step), self.model, self.optimizer, self.scheduler,
                     self.ctx.rank, self.ctx.world_size)

    def begin(self, start: int, fresh: bool) -> None:
        config, ctx, seed = self.config, self.ctx, self.seed
        self.net = self.model
        if ctx.distributed:
            self.net = torch.nn.parallel.DistributedDataParallel(
                self.model, device_ids=[ctx.device.index] if ctx.device.type == "cuda" else None)
        sampler = StepBatches(len(self.dataset), config.batch_size, seed, start, self.total, ctx.rank,
                              ctx.world_size)
        # the loader's own generator seeds its workers, so the global RNG stream is the same after a resume
        self.loader = DataLoader(self.dataset, batch_sampler=sampler, num_workers=config.num_workers,
                                 pin_memory=ctx.device.type == "cuda",
                                 generator=torch.Generator().manual_seed(seed * 1000 + ctx.rank + start))
        self.batches = None
        self.precision = precision.autocast(config.amp, ctx.device)
        self.count, self.tick = 0, time.perf_counter()
        self.model.train()

    def step(self, k: int) -> dict[str, Any]:
        if self.batches is None:
            self.batches = iter(self.loader)
        self.lr = self.optimizer.param_groups[0]["lr"]
        loss, parts = train_step(self.net, self.optimizer, _to_device(next(self.batches), self.ctx.device),
                                 self.config, self.precision)
        self.scheduler.step()
        parts["loss"] = loss
        self.count += 1
        return {key: parts[key] for key in LOGGED}

    def summary(self, means: dict[str, Any]) -> dict[str, Any]:
        """The interval's means over the ranks, the rate of its last step and its samples per second."""
        now = time.perf_counter()
        record = {**mean_over_ranks(self.ctx, means), "lr": self.lr,
                  "samples_per_s": self.count * self.config.batch_size / (now - self.tick)}
        self.count, self.tick = 0, now
        return record

    def postfix(self, record: dict[str, Any]) -> str:
        return f"loss={record['loss']:.4f}, samples_s={record['samples_per_s']:.1f}"

    def validate(self, step: int) -> dict[str, Any] | None:
        if self.validation is None:
            return None
        metrics = self.validation.score(self.model.day_encoder, self.model.depth_decoder, self.config.disparity,
                                        self.config.depth_unit_m, self.ctx.device)
        return self.validation.record(step, step * self.config.batch_size, metrics)

    def describe(self, record: dict[str, Any]) -> str:
        return f"step {record['step']}: {self.validation.name} Abs Rel {record['val_abs_rel']:.4f}"

    def state(self) -> dict[str, Any]:
        return ckpt.checkpoint_state(self.model, self.optimizer, self.scheduler, gather(self.ctx, ckpt.rng_state()))

    def curves(self, run: RunDir) -> None:
        plot_curves(run.read_log(), CURVE_PANELS, run.path / LOSS_CURVE, f"day depth: {run.path.name}")

    def already_trained(self, run: RunDir, step: int, total: int) -> None:
        print(f"{run.path}: already trained for {step} of {total} steps", file=sys.stderr)


def train_day(run: RunDir, config: TrainDayConfig, dataset: Dataset, ctx: Context, inputs: dict[str, Any] | None = None,
              preprocessing: dict[str, Any] | None = None, profile: str = "custom", seed: int = 0,
              resume: bool = False, validation: HeldOutDepth | None = None) -> TrainResult:
    """Train F_d, G_d and the pose network on `dataset` (TripletDataset samples, made with `preprocessing`:
    default, uncropped at the config's size), recording `inputs` (the traverses) in run.json; with
    `validation`, log the held-out depth error of F_d, G_d every `validation.spec.every` steps and at the end
    (rank 0)."""
    config.validate()
    preprocessing = preprocessing or Preprocessing((config.height, config.width)).to_dict()
    StepBatches.check(len(dataset), config.batch_size, ctx.world_size)  # before the run folder is made
    total = total_steps(config, len(dataset))
    task = DayTask(run, config, dataset, ctx, seed, total, validation)
    cadence = Cadence(total, config.log_every, config.checkpoint_every, config.keep_checkpoints,
                      None if validation is None else validation.spec.every,
                      {"config": config_to_dict(config), "world_size": ctx.world_size}, config.stopping)
    outcome = train(run, task, Opening(DAY_DEPTH, inputs or {}, config, seed, resume, preprocessing, profile),
                    cadence, ctx, samples_per_step=config.batch_size)
    return TrainResult(task.model, outcome.step, outcome.record)


def describe_run(config: TrainDayConfig, num_samples: int) -> str:
    """A one-line summary of the run's length for the command's start message."""
    total = total_steps(config, num_samples)
    epochs = total * config.batch_size / max(num_samples, 1)
    return f"{total} steps of {config.batch_size} samples ({epochs:.1f} epochs of {num_samples}, " \
           f"{math.ceil(total / config.checkpoint_every)} checkpoints)"
