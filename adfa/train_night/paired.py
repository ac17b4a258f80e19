"""The paired-feature reference of train-night (`--objective paired`): not ADFA, an upper bound for it.

A night traverse and its day twin (`adfa make-town --day-twins`: the same frames lit by day) tell F_n directly
what the adversarial game (equation (3)) only hints at: F_n(I_n) should equal F_d(I_d) of the same frame. Per
matched stage i the loss is the normalised squared error
    L_i = mean (F_n^i(I_n) - F_d^i(I_d))^2 / mean F_d^i(I_d)^2,
averaged over the stages, so each stage weighs the same whatever its scale. Only the night town has such pairs
(RobotCar's day and night runs are different drives): the night depth this F_n reaches through the frozen G_d
bounds what an adaptation of the night encoder alone can recover with this day model and budget.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torch import Tensor

from adfa.core.errors import UserError
from adfa.train_night.config import NightConfig
from adfa.train_night.networks import NightNetworks


def paired_feature_loss(night_feats: Mapping[str, Tensor], day_feats: Mapping[str, Tensor]) -> dict[str, Tensor]:
    """Per stage L_i (above) and their mean under "loss_paired"."""
    if night_feats.keys() != day_feats.keys():
        raise ValueError(f"night and day features cover other stages: {sorted(night_feats)} vs {sorted(day_feats)}")
    per_stage = {k: ((night_feats[k] - day_feats[k]) ** 2).mean() / (day_feats[k] ** 2).mean().clamp_min(1e-12)
                 for k in night_feats}
    return {"loss_paired": torch.stack(list(per_stage.values())).mean(),
            **{f"loss_{k}": v for k, v in per_stage.items()}}


def check_pairs(day_images, night_images) -> None:
    """The day set must be the night set's day twin: the same frames (timestamps) in the same order."""
    day, night = (_timestamps(d) for d in (day_images, night_images))
    if day != night:
        common = len(set(day) & set(night))
        names = [", ".join(str(t.path) for t in d.traverses) for d in (day_images, night_images)]
        raise UserError(f"--objective paired needs --day to be the day twin of --night (adfa make-town --day-twins, "
                        f"e.g. --day night-train-by-day): {names[0]} has {len(day)} frames, {names[1]} {len(night)}, "
                        f"{common} in common")


def _timestamps(images) -> list[int]:
    return [int(images.traverses[t].timestamps[i]) for t, i in images.samples]


class PairedFeatureStep:
    """One Adam update of F_n on a batch of night frames and the same frames by day."""

    def __init__(self, nets: NightNetworks, config: NightConfig):
        self.nets = nets
        self.config = config
        self.opt_night = torch.optim.Adam(nets.night_encoder.parameters(), lr=config.lr, betas=config.betas)

    @property
    def base_rates(self) -> list[tuple[torch.optim.Optimizer, float]]:
        """F_n at `lr`: `night_lr` slows F_n down in the adversarial game, and here there is none."""
        return [(self.opt_night, self.config.lr)]

    def train_mode(self) -> None:
        self.nets.day_encoder.eval()
        self.nets.night_encoder.train(self.config.adapt_bn)

    def __call__(self, day_images: Tensor, night_images: Tensor) -> dict[str, float]:
        nets = self.nets
        with torch.no_grad():
            target = nets.select(nets.day_encoder(day_images))
        losses = paired_feature_loss(nets.select(nets.night_encoder(night_images)), target)
        self.opt_night.zero_grad(set_to_none=True)
        losses["loss_paired"].backward()
        self.opt_night.step()
        return {k: v.item() for k, v in losses.items()}

    def state(self) -> dict:
        return {"night_encoder": self.nets.night_encoder.state_dict(), "opt_night": self.opt_night.state_dict()}

    def load_state(self, state: dict) -> None:
        self.nets.night_encoder.load_state_dict(state["night_encoder"])
        self.opt_night.load_state_dict(state["opt_night"])
