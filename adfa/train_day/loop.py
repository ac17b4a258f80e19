"""The day-depth training loop: a resumable "day-depth" run folder, one process or torchrun's N.

Adam at the profile's rate (the paper's 1e-4; higher in the demo profile), halved at 3/5 and 4/5 of the
steps (Sec. 4.2). Rank 0 writes the folder: run.json, log.jsonl every `log_every` steps (means over the
interval and the ranks), a loss-curve PNG and atomic checkpoints every `checkpoint_every` steps and at the
end. A SIGKILL loses the steps since the last checkpoint; `resume` continues from it with the same samples,
schedule and RNG states.
"""

from __future__ import annotations

import contextlib
import math
import signal
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any

import torch
from torch.utils.data import DataLoader, Dataset
from tqdm import tqdm

from adfa.core import precision
from adfa.core.config import config_to_dict
from adfa.core.errors import UserError
from adfa.core.preprocessing import Preprocessing
from adfa.core.run_kinds import DAY_DEPTH
from adfa.core.runs import RunDir, seed_everything
from adfa.nets.day_depth import DayDepthModel
from adfa.train_day import state as ckpt
from adfa.train_day.config import TrainDayConfig
from adfa.train_day.distributed import Context, gather, mean_over_ranks, on_main
from adfa.train_day.sample_order import StepBatches
from adfa.train_day.step import make_optimizer, train_step
from adfa.training.curves import plot_curves
from adfa.training.memory import keep_freed_memory
from adfa.training.schedule import halving_factor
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


def _open_run(run: RunDir, config: TrainDayConfig, inputs: dict[str, Any], preprocessing: dict[str, Any],
              profile: str, seed: int, resume: bool, device: str, opened: dict[str, Any]) -> int:
    """Start or reopen the folder (rank 0): the step of the newest checkpoint to continue from (its state goes
    into `opened`), 0 for a new run."""
    run.start(DAY_DEPTH, inputs, config, seed, resume, preprocessing=preprocessing, profile=profile)
    opened["state"], step = run.resume(device)
    return step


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


def _to_device(batch: dict[str, torch.Tensor], device: torch.device) -> dict[str, torch.Tensor]:
    return {k: v.to(device, non_blocking=True) if isinstance(v, torch.Tensor) else v for k, v in batch.items()}


def train_day(run: RunDir, config: TrainDayConfig, dataset: Dataset, ctx: Context, inputs: dict[str, Any] | None = None,
              preprocessing: dict[str, Any] | None = None, profile: str = "custom", seed: int = 0,
              resume: bool = False, validation: HeldOutDepth | None = None) -> TrainResult:
    """Train F_d, G_d and the pose network on `dataset` (TripletDataset samples, made with `preprocessing`:
    default, uncropped at the config's size), recording `inputs` (the traverses) in run.json; with
    `validation`, log the held-out depth error of F_d, G_d every `validation.spec.every` steps and at the end
    (rank 0)."""
    config.validate()
    keep_freed_memory()
    inputs = inputs or {}
    preprocessing = preprocessing or Preprocessing((config.height, config.width)).to_dict()
    StepBatches.check(len(dataset), config.batch_size, ctx.world_size)  # before the run folder is made
    total = total_steps(config, len(dataset))
    opened: dict[str, Any] = {}
    start = on_main(ctx, lambda: _open_run(run, config, inputs, preprocessing, profile, seed, resume,
                                           str(ctx.device), opened))

    seed_everything(seed)  # the same initial weights on every rank
    model = DayDepthModel(config.architecture).to(ctx.device)
    if config.channels_last:
        model = model.to(memory_format=torch.channels_last)
    optimizer = make_optimizer(model, config)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda step: halving_factor(step, total))
    seed_everything(seed * 1000 + ctx.rank)  # each rank its own noise and augmentation
    if start:
        state = opened["state"] if ctx.is_main else run.load(run.checkpoint_path(start), ctx.device)[0]
        ckpt.restore(state, start, run.checkpoint_path(start), model, optimizer, scheduler, ctx.rank,
                     ctx.world_size)
    if start >= total:
        if ctx.is_main:
            print(f"{run.path}: already trained for {start} of {total} steps", file=sys.stderr)
        records = run.read_log()
        return TrainResult(model, start, records[-1] if records else {"step": start})

    net = model
    if ctx.distributed:
        net = torch.nn.parallel.DistributedDataParallel(
            model, device_ids=[ctx.device.index] if ctx.device.type == "cuda" else None)
    sampler = StepBatches(len(dataset), config.batch_size, seed, start, total, ctx.rank, ctx.world_size)
    # the loader's own generator seeds its workers, so the global RNG stream is the same after a resume
    loader = DataLoader(dataset, batch_sampler=sampler, num_workers=config.num_workers,
                        pin_memory=ctx.device.type == "cuda",
                        generator=torch.Generator().manual_seed(seed * 1000 + ctx.rank + start))
    networks_precision = precision.autocast(config.amp, ctx.device)
    config_dict = config_to_dict(config)

    def checkpoint(step: int) -> None:
        rngs = gather(ctx, ckpt.rng_state())
        if ctx.is_main:
            run.save(step, ckpt.checkpoint_state(model, optimizer, scheduler, rngs), config.keep_checkpoints,
                     {"config": config_dict, "world_size": len(rngs)})
            plot_curves(run.read_log(), CURVE_PANELS, run.path / LOSS_CURVE, f"day depth: {run.path.name}")

    def validate(step: int) -> None:
        if validation is not None and ctx.is_main:
            metrics = validation.score(model.day_encoder, model.depth_decoder, config.disparity,
                                       config.depth_unit_m, ctx.device)
            run.log(validation.record(step, step * config.batch_size, metrics))
            bar.write(f"step {step}: {validation.name} Abs Rel {metrics['val_abs_rel']:.4f}")

    bar = tqdm(total=total, initial=start, desc="train-day", unit="step", disable=not ctx.is_main,
               dynamic_ncols=True)
    sums: dict[str, torch.Tensor] = {}
    count, step, saved = 0, start, start
    tick = time.perf_counter()
    record: dict[str, Any] = {"step": start}
    if start == 0:
        validate(0)  # the curve starts at the initial weights
    model.train()
    with _deferred_interrupt(not ctx.distributed) as interrupt:
        try:
            for batch in loader:
                lr = optimizer.param_groups[0]["lr"]
                try:
                    loss, parts = train_step(net, optimizer, _to_device(batch, ctx.device), config, networks_precision)
                except UserError as err:
                    raise UserError(f"{run.path}: step {step + 1}: {err}") from None
                scheduler.step()
                step += 1
                parts["loss"] = loss
                for key in LOGGED:
                    sums[key] = sums.get(key, 0) + parts[key]
                count += 1
                bar.update(1)
                if step % config.log_every == 0 or step == total:
                    means = mean_over_ranks(ctx, {k: v / count for k, v in sums.items()})
                    now = time.perf_counter()
                    record = {"step": step, **means, "lr": lr,
                              "samples_per_s": count * config.batch_size / (now - tick)}
                    bar.set_postfix(loss=f"{means['loss']:.4f}", samples_s=f"{record['samples_per_s']:.1f}")
                    if ctx.is_main:
                        run.log(record)
                    sums, count, tick = {}, 0, now
                if validation is not None and (step % validation.spec.every == 0 or step == total):
                    validate(step)
                if step % config.checkpoint_every == 0 or step == total:
                    checkpoint(step)
                    saved = step
                if interrupt["set"]:
                    break
        except RuntimeError:
            if not interrupt["set"]:  # a DataLoader worker stopped by the same Ctrl-C is no error of its own
                raise
        finally:
            bar.close()
        if interrupt["set"]:
            if step > saved:
                checkpoint(step)
            raise KeyboardInterrupt
    return TrainResult(model, step, record)


def describe_run(config: TrainDayConfig, num_samples: int) -> str:
    """A one-line summary of the run's length for the command's start message."""
    total = total_steps(config, num_samples)
    epochs = total * config.batch_size / max(num_samples, 1)
    return f"{total} steps of {config.batch_size} samples ({epochs:.1f} epochs of {num_samples}, " \
           f"{math.ceil(total / config.checkpoint_every)} checkpoints)"
