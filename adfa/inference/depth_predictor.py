"""DepthPredictor: depth from images through an encoder and a depth decoder G_d, whatever trained them."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from adfa.core.errors import UserError


class DepthPredictor:
    """Depth = `depth_unit_m` / disparity of `decoder(encoder(images))` at the model's `input_size` (H, W).

    Images of another size are resized (bilinear) to `input_size` and the depth back to theirs. Monocular
    depth has the scale of the training sequences only (unit 1); a model trained with known poses predicts
    metres. Evaluation median-scales either per image.
    """

    def __init__(self, encoder: nn.Module, decoder: nn.Module, input_size: tuple[int, int], disparity: str,
                 device: str | torch.device = "cpu", depth_unit_m: float = 1.0, resize: str = "area"):
        self.encoder = encoder.to(device).eval()
        self.decoder = decoder.to(device).eval()
        self.input_size = tuple(input_size)
        self.disparity = disparity
        self.depth_unit_m = depth_unit_m
        self.resize = resize  # the filter that brings images to input_size (adfa.data.images.RESIZE_FILTERS)
        self.device = torch.device(device)

    @torch.no_grad()
    def predict_disparity(self, images: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) in [0, 1] -> the decoder's sigmoid disparity (B, 1, h, w) at `input_size`."""
        if images.ndim != 4 or images.shape[1] != 3:
            raise UserError(f"predict_depth takes (B, 3, H, W) images, got shape {tuple(images.shape)}")
        x = images.to(self.device, torch.float32)
        if tuple(x.shape[-2:]) != self.input_size:
            x = F.interpolate(x, self.input_size, mode="bilinear", align_corners=False)
        return self.decoder(self.encoder(x))[0]

    @torch.no_grad()
    def predict_depth(self, images: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) in [0, 1] -> depth (B, 1, H, W)."""
        from adfa.nets.depth_decoder import disp_to_depth

        disp = self.predict_disparity(images)
        if tuple(disp.shape[-2:]) != tuple(images.shape[-2:]):
            disp = F.interpolate(disp, images.shape[-2:], mode="bilinear", align_corners=False)
        return disp_to_depth(disp, self.disparity)[1] * self.depth_unit_m
