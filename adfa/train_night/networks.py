"""The networks of the adaptation: frozen F_d, trainable F_n = copy(F_d), and one D_i per adapted stage."""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass

from torch import Tensor, nn

from adfa.core.errors import UserError
from adfa.nets.patchgan import build_discriminators
from adfa.train_night.config import NUM_STAGES


def parse_stages(text: str) -> tuple[int, ...]:
    """Parse "3,4,5" -> (3, 4, 5): the encoder stages cnv-i to adapt, each 1..5, sorted, no repeats."""
    try:
        stages = tuple(sorted({int(part) for part in text.split(",") if part.strip()}))
    except ValueError:
        raise UserError(f"--adapt-stages {text!r}: give stage numbers 1..{NUM_STAGES} separated by commas") from None
    if not stages or not all(1 <= s <= NUM_STAGES for s in stages):
        raise UserError(f"--adapt-stages {text!r}: stages are numbered 1..{NUM_STAGES} (cnv-1..cnv-5)")
    return stages


def stage_key(stage: int) -> str:
    return f"cnv{stage}"


def check_encoder_stages(encoder: nn.Module, stages: Sequence[int], source: str) -> list[int]:
    """The encoder's channel list, after checking it has a channel count for every adapted stage."""
    channels = list(getattr(encoder, "num_ch_enc", []))
    missing = [s for s in stages if s > len(channels)]
    if missing:
        raise UserError(f"{source}: the day encoder has {len(channels)} stages, but --adapt-stages asks for "
                        f"cnv-{','.join(map(str, missing))}")
    return channels


def freeze(module: nn.Module) -> nn.Module:
    """Eval mode and no gradients: F_d (and G_d) never change during the adaptation."""
    module.eval()
    for p in module.parameters():
        p.requires_grad_(False)
    return module


@dataclass
class NightNetworks:
    day_encoder: nn.Module  # F_d, frozen
    night_encoder: nn.Module  # F_n, trained
    discriminators: nn.ModuleDict  # D_i keyed "cnv<i>"
    stages: tuple[int, ...]

    def select(self, features: Sequence[Tensor]) -> dict[str, Tensor]:
        """The adapted stages' maps out of an encoder's five, keyed like the discriminators."""
        if len(features) < max(self.stages):
            raise ValueError(f"the encoder returned {len(features)} stage maps, need {max(self.stages)}")
        return {stage_key(s): features[s - 1] for s in self.stages}

    def to(self, device) -> NightNetworks:
        for m in (self.day_encoder, self.night_encoder, self.discriminators):
            m.to(device)
        return self


def build_night_networks(day_encoder: nn.Module, stages: Sequence[int], disc_max_width: int,
                         source: str = "day model", discriminators: bool = True) -> NightNetworks:
    """F_n initialised as a copy of F_d (Sec. 3.2); F_d frozen; D_i sized to each adapted stage's channels
    (none without `discriminators`: the paired reference needs none)."""
    channels = check_encoder_stages(day_encoder, stages, source)
    night_encoder = copy.deepcopy(day_encoder)
    for p in night_encoder.parameters():
        p.requires_grad_(True)
    return NightNetworks(day_encoder=freeze(day_encoder), night_encoder=night_encoder,
                         discriminators=build_discriminators(channels, stages, disc_max_width) if discriminators
                         else nn.ModuleDict(),
                         stages=tuple(stages))
