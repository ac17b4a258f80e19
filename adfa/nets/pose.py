"""The pose decoder G_p (Monodepth2's "separate" pose network head): axis-angle and translation.

The pose encoder F_p is a `ResNetEncoder(num_input_images=2)` on the frame pair stacked on channels
(earlier frame first); this head turns its last map into one 6-DoF motion per pair.
"""

from __future__ import annotations

import torch
from torch import nn


class PoseDecoder(nn.Module):
    """cnv-5 of a frame pair -> (axisangle (B, 3), translation (B, 3)), scaled by 0.01 as in Monodepth2.

    `translation_scale` replaces the 0.01 for the translation only: Adam moves the translation by about
    scale * lr per step, and the depth it must match is at least 0.1 (disp_to_depth), so a small scale with
    a short, from-scratch run leaves the disparities pinned at their upper bound (the demo profile).
    `zero_init` zeroes the last layer, so training starts from no motion (the identity warp) instead of the
    random head's motions, which are far from the true ones at a large translation scale.
    """

    def __init__(self, num_ch_enc: list[int], translation_scale: float = 0.01, zero_init: bool = False):
        super().__init__()
        self.translation_scale = translation_scale
        self.squeeze = nn.Conv2d(num_ch_enc[-1], 256, 1)
        self.pose0 = nn.Conv2d(256, 256, 3, padding=1)
        self.pose1 = nn.Conv2d(256, 256, 3, padding=1)
        self.pose2 = nn.Conv2d(256, 6, 1)
        self.relu = nn.ReLU()
        if zero_init:
            nn.init.zeros_(self.pose2.weight)
            nn.init.zeros_(self.pose2.bias)

    def forward(self, features: list[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        x = self.relu(self.squeeze(features[-1]))
        x = self.relu(self.pose0(x))
        x = self.relu(self.pose1(x))
        out = self.pose2(x).mean(dim=(2, 3))
        return 0.01 * out[:, :3], self.translation_scale * out[:, 3:]
