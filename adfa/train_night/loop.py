"""The resumable adaptation loop: a "night-encoder" run folder with log, checkpoints and a training curve."""

from __future__ import annotations

import sys
from typing import Any

from torch import nn
from torch.utils.data import Dataset
from tqdm import tqdm

from adfa.runs import RunDir, seed_everything
from adfa.train_night.config import NightConfig
from adfa.train_night.monitor import CollapseMonitor, RunningMeans
from adfa.train_night.networks import NightNetworks, build_night_networks
from adfa.train_night.paired import PairedFeatureStep, check_pairs
from adfa.train_night.step import AdversarialStep
from adfa.training.batches import endless_batches
from adfa.training.checkpoints import json_config, resume_point, save_latest, step_records
from adfa.training.curves import plot_curves
from adfa.training.schedule import halving_factor, set_lr
from adfa.training.validation import FrozenDecoderValidation

KIND = "night-encoder"
CURVE_FILE = "curves.png"


def train_night(run: RunDir, day_encoder: nn.Module, day_images: Dataset, night_images: Dataset,
                config: NightConfig, sources: dict[str, Any], profile: str, resume: bool = False,
                device: str = "cpu", progress: bool = True,
                validation: FrozenDecoderValidation | None = None) -> NightNetworks:
    """Adapt F_n (a copy of `day_encoder`) to `night_images` against D_i fed F_d(`day_images`).

    run.json's config is `sources` (the day run `day_model`, the traverses, the input size) plus this
    config under "train"; with `resume` the newest checkpoint is continued. With `validation`, the held-out
    error of G_d(F_n) is logged at step 0 (the unadapted day model), every `validation.every` steps and at the
    end. Returns the networks after the last step.
    """
    paired = config.objective == "paired"
    if paired:
        check_pairs(day_images, night_images)
    run.create(KIND, json_config(sources, config), profile, config.seed, resume)
    seed_everything(config.seed)
    nets = build_night_networks(day_encoder, config.adapt_stages, config.disc_max_width,
                                source=str(sources.get("day_model", "day model")), discriminators=not paired).to(device)
    update = PairedFeatureStep(nets, config) if paired else AdversarialStep(nets, config)
    state, start = resume_point(run, KIND, resume, device)
    if state is not None:
        update.load_state(state)
    if start >= config.steps:
        tqdm.write(f"{run.path}: already trained for {start} steps")
        return nets

    keys = list(nets.discriminators)
    day_batches = endless_batches(day_images, config.batch_size, config.seed, "day images", start,
                                  config.num_workers, device)
    night_seed = config.seed if paired else config.seed + 1_000_003  # paired: batch k holds the same frames
    night_batches = endless_batches(night_images, config.batch_size, night_seed, "night images", start,
                                    config.num_workers, device)
    means = RunningMeans()
    monitor = CollapseMonitor(keys, config.collapse_accuracy, config.collapse_patience)
    def validate(done: int) -> None:
        if validation is not None:
            record = validation.record(nets.night_encoder, done, done * config.batch_size)
            run.log(record)
            tqdm.write(f"step {done}: {validation.held_out.name} Abs Rel {record['val_abs_rel']:.4f}")

    update.train_mode()
    if start == 0:
        validate(0)
    bar = tqdm(range(start, config.steps), initial=start, total=config.steps, desc="train-night",
               unit="step", dynamic_ncols=True, disable=not progress)
    for step in bar:
        factor = halving_factor(step, config.steps)
        for optimiser, base in update.base_rates:
            set_lr(optimiser, base * factor)
        lr = config.lr * factor
        means.add(update(next(day_batches), next(night_batches)))
        done = step + 1
        if done % config.log_every == 0 or done == config.steps:
            record = {"step": done, "lr": lr, "lr_night": update.base_rates[0][1] * factor, **means.pop()}
            run.log(record)
            for event in monitor.check(record):
                run.log({"step": done, **event})
                tqdm.write(f"warning: step {done}: {event['message']}", file=sys.stderr)
            bar.set_postfix_str(_postfix(record, keys))
        if validation is not None and (done % validation.every == 0 or done == config.steps):
            validate(done)
        if done % config.checkpoint_every == 0 or done == config.steps:
            save_latest(run, KIND, done, update.state(), {"total_steps": config.steps,
                                                           "adapt_stages": list(config.adapt_stages)})
            write_curves(run)
    return nets


def _postfix(record: dict[str, float], keys: list[str]) -> str:
    if "loss_paired" in record:
        return f"L_pair={record['loss_paired']:.4f}"
    accs = " ".join(f"{k}={record[f'acc_{k}']:.2f}" for k in keys)
    return f"L_D={record['loss_d']:.3f} L_Fn={record['loss_fn']:.3f} acc {accs}"


def write_curves(run: RunDir) -> None:
    """curves.png: both losses and each D_i's accuracy (chance = 0.5) against the step; for the paired
    reference, its loss per stage."""
    paired = step_records(run, "loss_paired")
    if paired:
        stage_keys = sorted(k for k in paired[-1] if k.startswith("loss_cnv"))
        plot_curves(paired, {"paired feature loss": ["loss_paired", *stage_keys]}, run.path / CURVE_FILE,
                    f"train-night --objective paired: {run.path.name}")
        return
    records = step_records(run, "loss_d")
    if not records:
        return
    acc_keys = sorted(k for k in records[-1] if k.startswith("acc_"))
    panels = {"losses (eq. 3)": ["loss_d", "loss_fn"], "discriminator accuracy": acc_keys}
    held_out = step_records(run, "val_abs_rel")
    if held_out:
        panels["held-out Abs Rel"] = ["val_abs_rel"]
    plot_curves(records + held_out, panels, run.path / CURVE_FILE, f"train-night: {run.path.name}",
                hlines={"discriminator accuracy": 0.5})

