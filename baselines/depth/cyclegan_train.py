"""Training the CycleGAN translator into a "cyclegan" run folder, and the night-depth cascade predictor.

The run's config names its day depth model (`day_model`): the cascade is that model's depth of G_A(I_n).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn
from torch.utils.data import Dataset

from adfa.core.config import config_from_dict
from adfa.core.errors import UserError
from adfa.core.runs import RunDir
from adfa.training.curves import plot_curves
from adfa.training.game import GameTask
from adfa.training.loop import Opening, alone, train
from adfa.training.validation import FrozenDecoderValidation
from baselines.depth.cyclegan import CycleGAN, CycleGANConfig, CycleGANStep, linear_decay_factor

KIND = "cyclegan"
CURVE_FILE = "curves.png"


class TranslatedEncoder(nn.Module):
    """F_d(G_A(I_n)): the cascade's encoder, which held-out validation reads through the frozen G_d."""

    def __init__(self, model: CycleGAN, day_encoder: nn.Module):
        super().__init__()
        self.model, self.day_encoder = model, day_encoder

    def forward(self, images: torch.Tensor) -> list[torch.Tensor]:
        return self.day_encoder(self.model.night_to_day(images))


class CycleGANTask(GameTask):
    """CycleGAN's game: G_A, G_B against D_A, D_B, with the linear decay of the rate."""

    name = "train-cyclegan"

    def __init__(self, day_images: Dataset, night_images: Dataset, config: CycleGANConfig, seed: int, device: str,
                 validation: FrozenDecoderValidation | None, day_encoder: nn.Module | None):
        super().__init__(day_images, night_images, config, seed, device, validation)
        self.day_encoder = day_encoder

    def build(self) -> None:
        self.model = CycleGAN(self.config).to(self.device)
        self.game = CycleGANStep(self.model, self.config, self.seed)
        if self.validation is not None:
            self.encoder = TranslatedEncoder(self.model, self.day_encoder)

    def schedule(self, step: int) -> dict[str, float]:
        lr = self.config.lr * linear_decay_factor(step, self.config.steps)
        self.game.set_lr(lr)
        return {"lr": lr}

    def postfix(self, record: dict[str, Any]) -> str:
        return _postfix(record)

    def curves(self, run: RunDir) -> None:
        write_curves(run)


def train_cyclegan(run: RunDir, day_images: Dataset, night_images: Dataset, config: CycleGANConfig,
                   inputs: dict[str, Any], preprocessing: dict[str, Any] | None, profile: str, seed: int = 0,
                   resume: bool = False, device: str = "cpu", progress: bool = True,
                   validation: FrozenDecoderValidation | None = None,
                   day_encoder: nn.Module | None = None) -> CycleGAN:
    """Train G_A: night -> day and G_B: day -> night on unpaired images; resumable from the newest checkpoint.
    run.json records `inputs` (the day run `day_model`, the traverses) and the day model's `preprocessing`.
    With `validation` (and the day model's `day_encoder`), the cascade's held-out Abs Rel is logged at step 0,
    every `validation.every` steps and at the end."""
    task = CycleGANTask(day_images, night_images, config, seed, device, validation, day_encoder)
    train(run, task, Opening(KIND, inputs, config, seed, resume, preprocessing, profile), task.cadence({}),
          alone(device), progress, samples_per_step=config.batch_size)
    return task.model.eval()


def _postfix(record: dict[str, float]) -> str:
    return (f"G={record['loss_g']:.3f} cyc={record['loss_cycle']:.3f} D_day={record['loss_d_day']:.3f} "
            f"D_night={record['loss_d_night']:.3f}")


def write_curves(run: RunDir) -> None:
    records = run.records("loss_g")
    if records:
        panels = {"generators": ["loss_g_gan", "loss_cycle", "loss_identity"],
                  "discriminators (LSGAN)": ["loss_d_day", "loss_d_night"]}
        held_out = run.records("val_abs_rel")
        if held_out:
            panels["held-out Abs Rel"] = ["val_abs_rel"]
        plot_curves(records + held_out, panels, run.path / CURVE_FILE, f"train-cyclegan: {run.path.name}")


def load_translator(run_dir: str | Path, device: str | torch.device = "cpu") -> CycleGAN:
    """The CycleGAN of a "cyclegan" run at its newest checkpoint, in eval mode."""
    run = RunDir(run_dir)
    info = run.info()
    if info["kind"] != KIND:
        raise UserError(f"{run.path}: holds a {info['kind']!r} run, not a {KIND!r} one")
    state, _ = run.load(run.require_checkpoint(), device)
    model = CycleGAN(config_from_dict(CycleGANConfig, info["config"]))
    model.load_state_dict(state["model"])
    return model.to(device).eval()


class CascadePredictor:
    """CycleGAN cascade (Table 1 "Cycle-GAN" row): night image -> G_A -> the day model's depth."""

    def __init__(self, translator: CycleGAN, day_predictor: Any):
        self.translator = translator
        self.day = day_predictor
        self.input_size = tuple(day_predictor.input_size)
        self.device = getattr(day_predictor, "device", "cpu")

    def translate(self, images: torch.Tensor) -> torch.Tensor:
        """Day-looking images (B, 3, H, W) in [0, 1] from night ones."""
        return self.translator.night_to_day(images)

    def predict_depth(self, images: torch.Tensor) -> torch.Tensor:
        return self.day.predict_depth(self.translate(images))


def load_cascade_predictor(run_dir: str | Path, device: str | torch.device = "cpu") -> CascadePredictor:
    from adfa.inference.predictor import load_predictor

    translator = load_translator(run_dir, device)
    return CascadePredictor(translator, load_predictor(RunDir(run_dir).day_model(), device))
