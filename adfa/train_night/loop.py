"""train-night's run: a "night-encoder" run folder in which the training loop plays ADFA's game (or the paired
reference's), with log, checkpoints and a training curve."""

from __future__ import annotations

from typing import Any

from torch import nn
from torch.utils.data import Dataset

from adfa.core.run_kinds import NIGHT_ENCODER
from adfa.core.runs import RunDir
from adfa.train_night.config import NightConfig
from adfa.train_night.monitor import CollapseMonitor
from adfa.train_night.networks import NightNetworks, build_night_networks
from adfa.train_night.paired import PairedFeatureStep, check_pairs
from adfa.train_night.step import AdversarialStep
from adfa.training.curves import plot_curves
from adfa.training.game import GameTask
from adfa.training.loop import Opening, alone, train
from adfa.training.schedule import halving_factor, set_lr
from adfa.training.validation import FrozenDecoderValidation

CURVE_FILE = "curves.png"


class NightTask(GameTask):
    """ADFA's game (or the paired reference's) on F_n, a copy of the day encoder, and the D_i."""

    name = "train-night"

    def __init__(self, day_encoder: nn.Module, source: str, day_images: Dataset, night_images: Dataset,
                 config: NightConfig, seed: int, device: str, validation: FrozenDecoderValidation | None):
        super().__init__(day_images, night_images, config, seed, device, validation, config.objective == "paired")
        self.day_encoder, self.source = day_encoder, source

    def build(self) -> None:
        c = self.config
        self.nets = build_night_networks(self.day_encoder, c.adapt_stages, c.disc_max_width, source=self.source,
                                         discriminators=not self.paired).to(self.device)
        self.game = PairedFeatureStep(self.nets, c) if self.paired else AdversarialStep(self.nets, c)
        self.encoder = self.nets.night_encoder
        self.keys = list(self.nets.discriminators)
        self.monitor = CollapseMonitor(self.keys, c.collapse_accuracy, c.collapse_patience)

    def schedule(self, step: int) -> dict[str, float]:
        factor = halving_factor(step, self.config.steps)
        for optimiser, base in self.game.base_rates:
            set_lr(optimiser, base * factor)
        return {"lr": self.config.lr * factor, "lr_night": self.game.base_rates[0][1] * factor}

    def events(self, record: dict[str, Any]) -> list[dict[str, Any]]:
        return self.monitor.check(record)

    def postfix(self, record: dict[str, Any]) -> str:
        return _postfix(record, self.keys)

    def curves(self, run: RunDir) -> None:
        write_curves(run)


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
    if config.objective == "paired":
        check_pairs(day_images, night_images)
    task = NightTask(day_encoder, str(inputs.get("day_model", "day model")), day_images, night_images, config, seed,
                     device, validation)
    train(run, task, Opening(NIGHT_ENCODER, inputs, config, seed, resume, preprocessing, profile),
          task.cadence({"adapt_stages": list(config.adapt_stages)}), alone(device), progress,
          samples_per_step=config.batch_size)
    return task.nets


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
