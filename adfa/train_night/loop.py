"""train-night's run: a "night-encoder" run folder trained by the adversarial loop (or the paired reference),
with log, checkpoints and a training curve."""

from __future__ import annotations

from typing import Any

from torch import nn
from torch.utils.data import Dataset

from adfa.core.run_kinds import NIGHT_ENCODER
from adfa.core.runs import RunDir, seed_everything
from adfa.train_night.config import NightConfig
from adfa.train_night.monitor import CollapseMonitor
from adfa.train_night.networks import NightNetworks, build_night_networks
from adfa.train_night.paired import PairedFeatureStep, check_pairs
from adfa.train_night.step import AdversarialStep
from adfa.training.adversarial_loop import run_adversarial
from adfa.training.curves import plot_curves
from adfa.training.schedule import halving_factor, set_lr
from adfa.training.validation import FrozenDecoderValidation

CURVE_FILE = "curves.png"


def train_night(run: RunDir, day_encoder: nn.Module, day_images: Dataset, night_images: Dataset,
                config: NightConfig, inputs: dict[str, Any], preprocessing: dict[str, Any] | None, profile: str,
                seed: int = 0, resume: bool = False, device: str = "cpu", progress: bool = True,
                validation: FrozenDecoderValidation | None = None) -> NightNetworks:
    """Adapt F_n (a copy of `day_encoder`) to `night_images` against D_i fed F_d(`day_images`).

    run.json records `inputs` (the day run `day_model`, the traverses) and the day model's `preprocessing`;
    with `resume` the newest checkpoint is continued. With `validation`, the held-out error of G_d(F_n) is
    logged at step 0 (the unadapted day model), every `validation.every` steps and at the end. Returns the
    networks after the last step.
    """
    paired = config.objective == "paired"
    if paired:
        check_pairs(day_images, night_images)
    run.start(NIGHT_ENCODER, inputs, config, seed, resume, preprocessing=preprocessing, profile=profile)
    seed_everything(seed)
    nets = build_night_networks(day_encoder, config.adapt_stages, config.disc_max_width,
                                source=str(inputs.get("day_model", "day model")), discriminators=not paired).to(device)
    update = PairedFeatureStep(nets, config) if paired else AdversarialStep(nets, config)
    keys = list(nets.discriminators)

    def schedule(step: int) -> dict[str, float]:
        factor = halving_factor(step, config.steps)
        for optimiser, base in update.base_rates:
            set_lr(optimiser, base * factor)
        return {"lr": config.lr * factor, "lr_night": update.base_rates[0][1] * factor}

    run_adversarial(run, update, day_images, night_images, config, seed, name="train-night", schedule=schedule,
                    postfix=lambda record: _postfix(record, keys), curves=write_curves,
                    meta={"adapt_stages": list(config.adapt_stages)}, paired=paired,
                    monitor=CollapseMonitor(keys, config.collapse_accuracy, config.collapse_patience),
                    validation=validation, encoder=nets.night_encoder, device=device, progress=progress)
    return nets


def _postfix(record: dict[str, float], keys: list[str]) -> str:
    if "loss_paired" in record:
        return f"L_pair={record['loss_paired']:.4f}"
    accs = " ".join(f"{k}={record[f'acc_{k}']:.2f}" for k in keys)
    return f"L_D={record['loss_d']:.3f} L_Fn={record['loss_fn']:.3f} acc {accs}"


def write_curves(run: RunDir) -> None:
    """curves.png: both losses and each D_i's accuracy (chance = 0.5) against the step; for the paired
    reference, its loss per stage."""
    paired = run.records("loss_paired")
    if paired:
        stage_keys = sorted(k for k in paired[-1] if k.startswith("loss_cnv"))
        plot_curves(paired, {"paired feature loss": ["loss_paired", *stage_keys]}, run.path / CURVE_FILE,
                    f"train-night --objective paired: {run.path.name}")
        return
    records = run.records("loss_d")
    if not records:
        return
    acc_keys = sorted(k for k in records[-1] if k.startswith("acc_"))
    panels = {"losses (eq. 3)": ["loss_d", "loss_fn"], "discriminator accuracy": acc_keys}
    held_out = run.records("val_abs_rel")
    if held_out:
        panels["held-out Abs Rel"] = ["val_abs_rel"]
    plot_curves(records + held_out, panels, run.path / CURVE_FILE, f"train-night: {run.path.name}",
                hlines={"discriminator accuracy": 0.5})
