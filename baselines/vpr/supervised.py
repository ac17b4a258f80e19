"""The baselines trained for their own task here (Obj-C5, Sem-C5), by the training loop (adfa.training.loop): a
"<kind>" run folder with run.json, log.jsonl, the newest checkpoints kept, held-out validation and the final
encoder weights.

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

from adfa.core.config import config_to_dict, require_at_least, require_positive
from adfa.core.fileio import atomic_path
from adfa.core.precision import autocast
from adfa.core.runs import RunDir
from adfa.training.curves import plot_curves
from adfa.training.loop import Cadence, Opening, TrainingTask, alone, train
from adfa.training.schedule import halving_factor, set_lr
from adfa.training.stopping import Score, StoppingSettings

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


class SupervisedTrainer(TrainingTask):
    """A `Task`'s part of the training loop: Adam on the halving schedule, bf16 autocast of the network."""

    def __init__(self, task: Task, config: SupervisedConfig, final: Path, val_traverse: str, device: str):
        self.task, self.config, self.final, self.device = task, config, final, device
        self.name = task.kind
        self.score = Score(task.curve_key, True, val_traverse)

    def finished(self) -> bool:
        return self.final.exists()

    def build(self) -> None:
        self.model = self.task.model.to(self.device)
        self.optimiser = torch.optim.Adam(self.model.parameters(), lr=self.config.lr, fused=True)

    def load_state(self, state: dict[str, Any], step: int) -> None:
        self.model.load_state_dict(state["model"])
        self.optimiser.load_state_dict(state["optimiser"])

    def begin(self, start: int, fresh: bool) -> None:
        self.model.train()

    def step(self, k: int) -> dict[str, Any]:
        config = self.config
        set_lr(self.optimiser, config.lr * halving_factor(k, config.steps))
        inputs, targets = self.task.batch(k)
        with autocast(config.amp, self.device):
            outputs = self.model(inputs.to(self.device))
        loss = self.task.loss(outputs.float(), targets.to(self.device))
        self.optimiser.zero_grad(set_to_none=True)
        loss.backward()
        self.optimiser.step()
        return {"loss": loss.item()}

    def summary(self, means: dict[str, Any]) -> dict[str, Any]:
        return {**means, "lr": self.optimiser.param_groups[0]["lr"]}

    def postfix(self, record: dict[str, Any]) -> str:
        return f"loss={record['loss']:.4f}"

    def validate(self, step: int) -> dict[str, Any]:
        self.model.eval()
        with torch.inference_mode():
            self.metrics = self.task.validate(self.model)
        self.model.train()
        return {"step": step, "samples": step * self.config.batch_size, **self.metrics}

    def describe(self, record: dict[str, Any]) -> str:
        return f"{self.task.kind} step {record['step']}: " + ", ".join(f"{k} {v:.4f}" for k, v in self.metrics.items())

    def state(self) -> dict[str, Any]:
        return {"model": self.model.state_dict(), "optimiser": self.optimiser.state_dict()}

    def curves(self, run: RunDir) -> None:
        key = self.task.curve_key
        plot_curves(run.records("loss") + run.records(key), {"training loss": ["loss"], "held-out": [key]},
                    run.path / CURVE_FILE, f"{self.task.kind}: {run.path.name}")


def train_supervised(run: RunDir, task: Task, config: SupervisedConfig, inputs: dict[str, Any],
                     data: dict[str, Any], preprocessing: dict[str, Any], profile: str, seed: int = 0,
                     resume: bool = False, device: str = "cpu", progress: bool = True) -> Path:
    """Train `task` in `run` (with `resume`: continue it, or reuse it when finished); returns the encoder weights
    file. run.json records `inputs` (the traverses) and the config with the task's `data` settings."""
    final = run.path / WEIGHTS_FILE
    trainer = SupervisedTrainer(task, config, final, Path(inputs.get("val_traverse") or "held-out").name, device)
    cadence = Cadence(config.steps, config.log_every, config.checkpoint_every, config.keep_checkpoints,
                      config.val_every, {"total_steps": config.steps}, config.stopping)
    opening = Opening(task.kind, inputs, {**config_to_dict(config), **data}, seed, resume, preprocessing, profile)
    if train(run, trainer, opening, cadence, alone(device), progress, config.batch_size).step is None:
        return final
    with atomic_path(final) as tmp:
        torch.save({k: v.detach().cpu().contiguous() for k, v in task.encoder_state(trainer.model).items()}, tmp)
    return final
