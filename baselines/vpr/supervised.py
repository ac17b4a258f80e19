"""The resumable loop of the baselines trained for their own task here (Obj-C5, Sem-C5): a "<kind>" run
folder with run.json, log.jsonl, the newest checkpoints kept, held-out validation and the final encoder weights.

Adam on the paper's schedule (adfa.training.schedule: halved at 3/5 and 4/5), bf16 autocast of the network
where the hardware has it (adfa.core.precision), the loss in float32. Batch k of a run depends only on (seed, k), so a
killed run resumed from its checkpoint sees the batches an unbroken one would. The finished run writes
`encoder.pth`, a plain state_dict in torchvision's key names that `vpr-night --weights obj-c5=...` (or sem-c5)
loads like a downloaded file.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from torch import nn
from tqdm import tqdm

from adfa.core.config import require_at_least, require_positive
from adfa.core.fileio import atomic_path
from adfa.core.precision import autocast
from adfa.core.runs import RunDir, seed_everything
from adfa.training.curves import plot_curves
from adfa.training.schedule import halving_factor, set_lr
from adfa.training.stopping import StoppingSettings

WEIGHTS_FILE = "encoder.pth"
CURVE_FILE = "curves.png"


@dataclasses.dataclass(frozen=True)
class SupervisedConfig(StoppingSettings):
    steps: int = 1000
    batch_size: int = 16
    lr: float = 1e-3
    val_every: int = 250
    log_every: int = 10
    checkpoint_every: int = 250
    keep_checkpoints: int = 1  # the newest checkpoints kept (adfa.core.runs)
    amp: bool = True

    def validate(self) -> SupervisedConfig:
        """Self, after checking the settings; UserError naming the first that does not fit."""
        require_at_least(self, 1, "steps", "batch_size", "val_every", "log_every", "checkpoint_every",
                         "keep_checkpoints")
        require_positive(self, "lr")
        return self


@dataclasses.dataclass(frozen=True)
class SupervisedProfile:
    """One profile of a baseline trained for its own task: its data settings and its training settings."""

    data: Any  # a frozen dataclass with validate(): ObjectCropsConfig, SegmentationConfig
    train: SupervisedConfig

    def validate(self) -> SupervisedProfile:
        self.data.validate()
        self.train.validate()
        return self


@dataclasses.dataclass
class Task:
    """What one baseline trains: `model` (encoder + head), `batch(k)` -> (inputs, targets) of step k, `loss`,
    `validate(model)` -> {metric: value} on held-out data, and `encoder_state(model)` for WEIGHTS_FILE."""

    kind: str
    model: nn.Module
    batch: Callable[[int], tuple[torch.Tensor, torch.Tensor]]
    loss: Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
    validate: Callable[[nn.Module], dict[str, float]]
    encoder_state: Callable[[nn.Module], dict[str, torch.Tensor]]
    curve_key: str  # the validation metric plotted in curves.png


def train_supervised(run: RunDir, task: Task, config: SupervisedConfig, inputs: dict[str, Any],
                     data: dict[str, Any], preprocessing: dict[str, Any], profile: str, seed: int = 0,
                     resume: bool = False, device: str = "cpu", progress: bool = True) -> Path:
    """Train `task` in `run` (with `resume`: continue it, or reuse it when finished); returns the encoder weights
    file. run.json records `inputs` (the traverses) and the config with the task's `data` settings."""
    final = run.path / WEIGHTS_FILE
    run.start(task.kind, inputs, {**dataclasses.asdict(config), **data}, seed, resume, preprocessing=preprocessing,
              profile=profile)
    if final.exists():
        return final
    seed_everything(seed)
    model = task.model.to(device)
    optimiser = torch.optim.Adam(model.parameters(), lr=config.lr, fused=True)
    state, start = run.resume(device)
    if state is not None:
        model.load_state_dict(state["model"])
        optimiser.load_state_dict(state["optimiser"])

    def validate(step: int) -> None:
        model.eval()
        with torch.inference_mode():
            metrics = task.validate(model)
        model.train()
        run.log({"step": step, "samples": step * config.batch_size, **metrics})
        tqdm.write(f"{task.kind} step {step}: " + ", ".join(f"{k} {v:.4f}" for k, v in metrics.items()))

    if start == 0:
        validate(0)
    model.train()
    bar = tqdm(range(start, config.steps), initial=start, total=config.steps, desc=task.kind, unit="step",
               dynamic_ncols=True, disable=not progress)
    losses = []
    for step in bar:
        set_lr(optimiser, config.lr * halving_factor(step, config.steps))
        inputs, targets = task.batch(step)
        with autocast(config.amp, device):
            outputs = model(inputs.to(device))
        loss = task.loss(outputs.float(), targets.to(device))
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()
        losses.append(loss.item())
        done = step + 1
        if done % config.log_every == 0 or done == config.steps:
            run.log({"step": done, "loss": sum(losses) / len(losses), "lr": optimiser.param_groups[0]["lr"]})
            bar.set_postfix(loss=f"{sum(losses) / len(losses):.4f}")
            losses = []
        if done % config.val_every == 0 or done == config.steps:
            validate(done)
        if done % config.checkpoint_every == 0 or done == config.steps:
            run.save(done, {"model": model.state_dict(), "optimiser": optimiser.state_dict()},
                     config.keep_checkpoints, {"total_steps": config.steps})
            plot_curves(run.records("loss") + run.records(task.curve_key),
                        {"training loss": ["loss"], "held-out": [task.curve_key]}, run.path / CURVE_FILE,
                        f"{task.kind}: {run.path.name}")
    with atomic_path(final) as tmp:
        torch.save({k: v.detach().cpu().contiguous() for k, v in task.encoder_state(model).items()}, tmp)
    return final
