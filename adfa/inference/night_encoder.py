"""F_n of a "night-encoder" run: the night depth G_d(F_n(I_n)) (paper Sec. 3.2, Fig. 2c) is the day run's predictor
with its encoder replaced by F_n (`adfa.inference.predictor`)."""

from __future__ import annotations

import copy

import torch
from torch import nn

from adfa.core.errors import UserError
from adfa.core.runs import RunDir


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
