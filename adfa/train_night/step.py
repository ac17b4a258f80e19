"""One adversarial update (paper Sec. 3.2-3.3): the D_i learn to tell F_d(I_d) from F_n(I_n) by L_D, then F_n
learns to fool the updated D_i by L_Fn (equation (3)). F_d only runs forward, without gradients.

Speed (docs/benchmarks.md, issue 25): each D_i judges the day and the (detached) night features of its L_D in
one call on the stacked batch (a D_i has no batch statistics, so every logit is the same as from two calls),
and both optimisers are torch's fused Adam (one kernel over all parameters instead of a dozen passes: Adam
was an eighth of the step).
"""

from __future__ import annotations

import torch
from torch import Tensor

from adfa.core.precision import autocast
from adfa.losses.adversarial import discriminator_accuracy, discriminator_loss, night_encoder_loss
from adfa.train_night.config import NightConfig, night_rate
from adfa.train_night.networks import NightNetworks


class AdversarialStep:
    """Holds the two Adam optimisers (F_n and all D_i) and performs one update per call."""

    def __init__(self, nets: NightNetworks, config: NightConfig):
        self.nets = nets
        self.config = config
        self.opt_night = _adam(nets.night_encoder, night_rate(config), config.betas)
        self.opt_disc = _adam(nets.discriminators, config.lr, config.betas)

    @property
    def base_rates(self) -> list[tuple[torch.optim.Optimizer, float]]:
        """Each optimiser with its initial learning rate (the loop applies the halving schedule)."""
        return [(self.opt_night, night_rate(self.config)), (self.opt_disc, self.config.lr)]

    def train_mode(self) -> None:
        self.nets.day_encoder.eval()
        self.nets.discriminators.train()
        self.nets.night_encoder.train(self.config.adapt_bn)

    def _judge(self, features: dict[str, Tensor]) -> dict[str, Tensor]:
        return {k: self.nets.discriminators[k](f) for k, f in features.items()}

    def _judge_both(self, day: dict[str, Tensor], night: dict[str, Tensor]) -> tuple[dict[str, Tensor], ...]:
        """Each D_i on day[k] and night[k] stacked into one batch -> (day logits, night logits)."""
        logits = self._judge({k: torch.cat([day[k], night[k]]) for k in day})
        b = next(iter(day.values())).shape[0]
        return {k: lg[:b] for k, lg in logits.items()}, {k: lg[b:] for k, lg in logits.items()}

    def __call__(self, day_images: Tensor, night_images: Tensor) -> dict[str, float]:
        """Update the D_i, then F_n; returns both losses, each D_i's accuracy and the spread of its logits."""
        nets, red = self.nets, self.config.patch_reduction
        with autocast(self.config.amp, night_images.device):
            with torch.no_grad():
                day_feats = nets.select(nets.day_encoder(day_images))
            night_feats = nets.select(nets.night_encoder(night_images))
            day_logits, night_logits = self._judge_both(day_feats, {k: f.detach() for k, f in night_feats.items()})
            loss_d = discriminator_loss(day_logits, night_logits, red)
        self.opt_disc.zero_grad(set_to_none=True)
        loss_d.backward()
        self.opt_disc.step()

        nets.discriminators.requires_grad_(False)
        try:
            with autocast(self.config.amp, night_images.device):
                loss_fn = night_encoder_loss(self._judge(night_feats), red)
            self.opt_night.zero_grad(set_to_none=True)
            loss_fn.backward()
            self.opt_night.step()
        finally:
            nets.discriminators.requires_grad_(True)

        metrics = {"loss_d": loss_d.item(), "loss_fn": loss_fn.item()}
        for k, acc in discriminator_accuracy(day_logits, night_logits).items():
            metrics[f"acc_{k}"] = acc
            both = torch.cat([day_logits[k].flatten(), night_logits[k].flatten()]).float()
            metrics[f"logit_std_{k}"] = both.std().item()
        return metrics

    def state(self) -> dict:
        return {"night_encoder": self.nets.night_encoder.state_dict(),
                "discriminators": self.nets.discriminators.state_dict(),
                "opt_night": self.opt_night.state_dict(), "opt_disc": self.opt_disc.state_dict()}

    def load_state(self, state: dict) -> None:
        self.nets.night_encoder.load_state_dict(state["night_encoder"])
        self.nets.discriminators.load_state_dict(state["discriminators"])
        for opt, key in ((self.opt_night, "opt_night"), (self.opt_disc, "opt_disc")):
            opt.load_state_dict(state[key])
            for group in opt.param_groups:  # a checkpoint of the unfused optimiser would switch fusion off
                group["fused"] = True


def _adam(module: torch.nn.Module, lr: float, betas: tuple[float, float]) -> torch.optim.Adam:
    return torch.optim.Adam(module.parameters(), lr=lr, betas=betas, fused=True)
