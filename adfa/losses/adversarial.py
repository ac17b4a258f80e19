"""ADFA's adversarial losses, paper equations (2)-(3), on PatchGAN logits.

With L adapted stages and D_i's patch grid [D_i(f)]_{m,n} (probability of "day"):
    L_Fn = 1/L sum_i  -E_{f_n}[ sum_{m,n} log D_i(f_n^i)_{m,n} ]                                     (3, top)
    L_D  = 1/L sum_i  -E_{f_d}[ sum_{m,n} log D_i(f_d^i)_{m,n} ] - E_{f_n}[ sum_{m,n} log(1 - D_i(f_n^i)_{m,n}) ]
F_n's loss is the non-saturating form of the min-max game (2). log D = -softplus(-logit) is evaluated from the
logits for numerical stability.

`patch_reduction`: "sum" is the paper's sum over the m x n patches; "mean" (the default) averages them. With
"sum" the loss grows with the grid, so the stages enter F_n's gradient in proportion to their patch count (cnv-5,
at 1/32 of the image, has a quarter of the others' patches) and the numbers change with the image size; "mean"
weighs every adapted stage equally, as the 1/L average intends, and reads the same at any resolution (log 2 =
0.693 per term at the equilibrium D = 1/2). Adam makes each D_i's update indifferent to the loss's scale, so
only that weighting of stages differs.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
import torch.nn.functional as F
from torch import Tensor

PATCH_REDUCTIONS = ("mean", "sum")


def _per_image(logits: Tensor, target_day: bool, patch_reduction: str) -> Tensor:
    """-log D (target day) or -log(1 - D) (target night) per patch, reduced over patches, mean over the batch."""
    target = torch.full_like(logits, 1.0 if target_day else 0.0)
    per_patch = F.binary_cross_entropy_with_logits(logits, target, reduction="none").flatten(1)
    if patch_reduction == "sum":
        return per_patch.sum(1).mean()
    if patch_reduction == "mean":
        return per_patch.mean()
    raise ValueError(f"patch_reduction must be one of {PATCH_REDUCTIONS}, not {patch_reduction!r}")


def _stage_mean(values: list[Tensor]) -> Tensor:
    if not values:
        raise ValueError("no adapted stages")
    return torch.stack(values).mean()


def night_encoder_loss(night_logits: Mapping[str, Tensor], patch_reduction: str = "mean") -> Tensor:
    """L_Fn of equation (3): F_n is rewarded when every D_i calls its night features "day"."""
    return _stage_mean([_per_image(lg, True, patch_reduction) for lg in night_logits.values()])


def discriminator_loss(day_logits: Mapping[str, Tensor], night_logits: Mapping[str, Tensor],
                       patch_reduction: str = "mean") -> Tensor:
    """L_D of equation (3): D_i labels day features 1 and night features 0, averaged over the stages."""
    if day_logits.keys() != night_logits.keys():
        raise ValueError(f"day and night logits cover other stages: {sorted(day_logits)} vs {sorted(night_logits)}")
    return _stage_mean([_per_image(day_logits[k], True, patch_reduction)
                        + _per_image(night_logits[k], False, patch_reduction) for k in day_logits])


@torch.no_grad()
def discriminator_accuracy(day_logits: Mapping[str, Tensor], night_logits: Mapping[str, Tensor]) -> dict[str, float]:
    """Per stage, the share of patches D_i labels correctly (day > 1/2, night < 1/2), day and night weighted equally.

    0.5 is chance (the adaptation's goal); near 1.0 the discriminator separates the domains outright.
    """
    return {k: 0.5 * ((day_logits[k] > 0).float().mean() + (night_logits[k] < 0).float().mean()).item()
            for k in day_logits}
