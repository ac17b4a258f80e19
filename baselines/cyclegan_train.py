"""Training the CycleGAN translator into a "cyclegan" run folder, and the night-depth cascade predictor.

The run's config names its day depth model (`day_model`): the cascade is that model's depth of G_A(I_n).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn
from torch.utils.data import Dataset
from tqdm import tqdm

from adfa.cli_tools import UserError
from adfa.config import config_from_dict
from adfa.fileio import load_checkpoint
from adfa.runs import RunDir, seed_everything
from adfa.train_night.monitor import RunningMeans
from adfa.training.batches import endless_batches
from adfa.training.checkpoints import json_config, resume_point, save_latest, step_records
from adfa.training.curves import plot_curves
from adfa.training.validation import FrozenDecoderValidation
from baselines.cyclegan import CycleGAN, CycleGANConfig, CycleGANStep, linear_decay_factor

KIND = "cyclegan"
CURVE_FILE = "curves.png"


class TranslatedEncoder(nn.Module):
    """F_d(G_A(I_n)): the cascade's encoder, which held-out validation reads through the frozen G_d."""

    def __init__(self, model: CycleGAN, day_encoder: nn.Module):
        super().__init__()
        self.model, self.day_encoder = model, day_encoder

    def forward(self, images: torch.Tensor) -> list[torch.Tensor]:
        return self.day_encoder(self.model.night_to_day(images))


def train_cyclegan(run: RunDir, day_images: Dataset, night_images: Dataset, config: CycleGANConfig,
                   sources: dict[str, Any], profile: str, resume: bool = False, device: str = "cpu",
                   progress: bool = True, validation: FrozenDecoderValidation | None = None,
                   day_encoder: nn.Module | None = None) -> CycleGAN:
    """Train G_A: night -> day and G_B: day -> night on unpaired images; resumable from the newest checkpoint.
    With `validation` (and the day model's `day_encoder`), the cascade's held-out Abs Rel is logged at step 0,
    every `validation.every` steps and at the end."""
    run.create(KIND, json_config(sources, config), profile, config.seed, resume)
    seed_everything(config.seed)
    model = CycleGAN(config).to(device)
    update = CycleGANStep(model, config)
    state, start = resume_point(run, KIND, resume, device)
    if state is not None:
        update.load_state(state)
    if start >= config.steps:
        tqdm.write(f"{run.path}: already trained for {start} steps")
        return model.eval()
    day_batches = endless_batches(day_images, config.batch_size, config.seed, "day images", start,
                                  config.num_workers, device)
    night_batches = endless_batches(night_images, config.batch_size, config.seed + 1_000_003, "night images", start,
                                    config.num_workers, device)
    means = RunningMeans()
    cascade = None if validation is None else TranslatedEncoder(model, day_encoder)

    def validate(done: int) -> None:
        if cascade is not None:
            record = validation.record(cascade, done, done * config.batch_size)
            run.log(record)
            tqdm.write(f"step {done}: {validation.held_out.name} Abs Rel {record['val_abs_rel']:.4f}")

    model.train()
    if start == 0:
        validate(0)
    bar = tqdm(range(start, config.steps), initial=start, total=config.steps, desc="train-cyclegan", unit="step",
               dynamic_ncols=True, disable=not progress)
    for step in bar:
        lr = config.lr * linear_decay_factor(step, config.steps)
        update.set_lr(lr)
        means.add(update(next(night_batches), next(day_batches)))
        done = step + 1
        if done % config.log_every == 0 or done == config.steps:
            record = {"step": done, "lr": lr, **means.pop()}
            run.log(record)
            bar.set_postfix_str(f"G={record['loss_g']:.3f} cyc={record['loss_cycle']:.3f} "
                                f"D_day={record['loss_d_day']:.3f} D_night={record['loss_d_night']:.3f}")
        if validation is not None and (done % validation.every == 0 or done == config.steps):
            validate(done)
        if done % config.checkpoint_every == 0 or done == config.steps:
            save_latest(run, KIND, done, update.state(), {"total_steps": config.steps})
            write_curves(run)
    return model.eval()


def write_curves(run: RunDir) -> None:
    records = step_records(run, "loss_g")
    if records:
        panels = {"generators": ["loss_g_gan", "loss_cycle", "loss_identity"],
                  "discriminators (LSGAN)": ["loss_d_day", "loss_d_night"]}
        held_out = step_records(run, "val_abs_rel")
        if held_out:
            panels["held-out Abs Rel"] = ["val_abs_rel"]
        plot_curves(records + held_out, panels, run.path / CURVE_FILE, f"train-cyclegan: {run.path.name}")


def load_translator(run_dir: str | Path, device: str | torch.device = "cpu") -> CycleGAN:
    """The CycleGAN of a "cyclegan" run at its newest checkpoint, in eval mode."""
    run = RunDir(run_dir)
    info = run.info()
    if info["kind"] != KIND:
        raise UserError(f"{run.path}: holds a {info['kind']!r} run, not a {KIND!r} one")
    latest = run.latest_checkpoint()
    if latest is None:
        raise UserError(f"{run.path}: the cyclegan run has no checkpoint yet")
    state, _ = load_checkpoint(latest, KIND, map_location=str(device))
    model = CycleGAN(config_from_dict(CycleGANConfig, info["config"]["train"]))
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
    from adfa.model import load_predictor

    translator = load_translator(run_dir, device)
    return CascadePredictor(translator, load_predictor(RunDir(run_dir).day_model(), device))
