"""The depth decoder G_d (Monodepth2's: nearest upsampling with encoder skips, disparity at four scales).

Layout and state_dict keys follow Monodepth2's `DepthDecoder` (`decoder.<i>.conv.conv.weight`, ...), so its
published decoder weights load too. The paper's variants are options (Sec. 4.2): LeakyReLU instead of ELU in
every layer but the disparity heads, and the disparity range "width30" (at most 30% of the image width).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from adfa.core.errors import UserError

# The paper names LeakyReLU without a slope; 0.2 is TensorFlow's default (the paper's framework).
ACTIVATIONS = {"elu": nn.ELU, "leaky_relu": lambda inplace=True: nn.LeakyReLU(0.2, inplace=inplace)}

# Disparity = lo + (hi - lo) * sigmoid, depth = 1 / disparity.
# monodepth2: depths 0.1-100 (Monodepth2's disp_to_depth; the default);
# width30: disparity as a fraction of the image width, at most 0.3 (the paper, after Monodepth); the lower
# bound 0.3e-3 (same 1000:1 depth ratio as monodepth2) keeps depth finite, which the paper leaves open.
DISPARITY_RANGES = {"monodepth2": (1 / 100, 1 / 0.1), "width30": (0.3e-3, 0.3)}


def disp_to_depth(disp: torch.Tensor, disparity: str = "monodepth2") -> tuple[torch.Tensor, torch.Tensor]:
    """Sigmoid output -> (scaled disparity, depth) for the named disparity range."""
    lo, hi = DISPARITY_RANGES[disparity]
    scaled = lo + (hi - lo) * disp
    return scaled, 1.0 / scaled


class Conv3x3(nn.Module):
    """3x3 convolution with reflection padding (Monodepth2)."""

    def __init__(self, in_ch: int, out_ch: int):
        super().__init__()
        self.conv = nn.Conv2d(in_ch, out_ch, 3, padding=1, padding_mode="reflect")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(x)


class ConvBlock(nn.Module):
    """Conv3x3 followed by the activation."""

    def __init__(self, in_ch: int, out_ch: int, activation: str):
        super().__init__()
        self.conv = Conv3x3(in_ch, out_ch)
        self.nonlin = ACTIVATIONS[activation](inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.nonlin(self.conv(x))


class DepthDecoder(nn.Module):
    """G_d: five encoder maps -> sigmoid disparities [scale 0 (full input resolution), 1, 2, 3].

    The input image's height and width must be multiples of 32 and at least 64 (reflection padding of the
    deepest, 1/32-resolution map needs two pixels).
    """

    num_ch_dec = (16, 32, 64, 128, 256)

    def __init__(self, num_ch_enc: list[int], num_scales: int = 4, activation: str = "elu"):
        super().__init__()
        if activation not in ACTIVATIONS:
            raise UserError(f"unknown activation {activation!r}; choose one of {', '.join(ACTIVATIONS)}")
        if not 1 <= num_scales <= 4:
            raise UserError(f"num_scales must be 1-4, got {num_scales}")
        self.num_scales = num_scales
        blocks = []
        for i in range(4, -1, -1):  # Monodepth2's order: upconv(i, 0), upconv(i, 1) from the deepest stage up
            in_ch = num_ch_enc[-1] if i == 4 else self.num_ch_dec[i + 1]
            blocks.append(ConvBlock(in_ch, self.num_ch_dec[i], activation))
            skip = num_ch_enc[i - 1] if i > 0 else 0
            blocks.append(ConvBlock(self.num_ch_dec[i] + skip, self.num_ch_dec[i], activation))
        blocks += [Conv3x3(self.num_ch_dec[s], 1) for s in range(num_scales)]
        self.decoder = nn.ModuleList(blocks)

    def forward(self, features: list[torch.Tensor]) -> list[torch.Tensor]:
        disps: list[torch.Tensor] = [None] * self.num_scales  # type: ignore[list-item]
        x = features[-1]
        for step, i in enumerate(range(4, -1, -1)):
            x = F.interpolate(self.decoder[2 * step](x), scale_factor=2, mode="nearest")
            if i > 0:
                x = torch.cat([x, features[i - 1]], dim=1)
            x = self.decoder[2 * step + 1](x)
            if i < self.num_scales:
                disps[i] = self._head(i, x)
        return disps

    def _head(self, scale: int, x: torch.Tensor) -> torch.Tensor:
        """The disparity head in float32 even under autocast: bfloat16 would quantise disparity (and so
        depth) to 0.4% steps, coarser than the warping needs."""
        with torch.autocast(x.device.type, enabled=False):
            return torch.sigmoid(self.decoder[10 + scale](x.float()))
