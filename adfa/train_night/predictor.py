"""Night depth G_d(F_n(I_n)) (paper Sec. 3.2, Fig. 2c): the day run's predictor with its encoder replaced by F_n."""

from __future__ import annotations

import copy
from pathlib import Path

import torch
from torch import nn

from adfa.cli_tools import UserError
from adfa.runs import RunDir
from adfa.train_night.loop import KIND


def load_night_encoder(run: RunDir, day_encoder: nn.Module, device: str | torch.device = "cpu") -> nn.Module:
    """F_n of a night-encoder run: `day_encoder`'s architecture with the newest checkpoint's weights, eval mode."""
    latest = run.require_checkpoint()
    state, _ = run.load(latest, device)
    night_encoder = copy.deepcopy(day_encoder)
    try:
        night_encoder.load_state_dict(state["night_encoder"])
    except RuntimeError as err:
        raise UserError(f"{latest}: F_n does not fit the day model's encoder: {err}") from None
    return night_encoder.to(device).eval()


def load_night_predictor(run_dir: str | Path, device: str | torch.device = "cpu"):
    """The predictor of the run's day model (`config.day_model`) with F_n as its encoder; G_d stays the day one."""
    from adfa.model import load_predictor

    run = RunDir(run_dir)
    info = run.info()
    if info["kind"] != KIND:
        raise UserError(f"{run.path}: holds a {info['kind']!r} run, not a {KIND!r} one")
    predictor = load_predictor(run.day_model(), device)
    predictor.encoder = load_night_encoder(run, predictor.encoder, device)
    return predictor
