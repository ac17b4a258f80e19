"""Monodepth2's training augmentation without torchvision: colour jitter and horizontal flips.

Monodepth2 (`mono_dataset.py`) draws one `ColorJitter(brightness=0.2, contrast=0.2, saturation=0.2, hue=0.1)`
per sample with probability 0.5 and applies it to every frame of the sample; the four adjustments run in a
random order with factors uniform in [0.8, 1.2] (hue shift uniform in [-0.1, 0.1] of a turn). The
adjustments follow torchvision's tensor definitions: brightness scales, contrast blends with the mean grey
level, saturation blends with the grey image (ITU-R 601-2 luma), hue rotates in HSV; results are clipped
to [0, 1].
"""

from __future__ import annotations

import torch

LUMA = (0.2989, 0.587, 0.114)


def grey(images: torch.Tensor) -> torch.Tensor:
    """(..., 1, H, W) luma of (..., 3, H, W) RGB in [0, 1]."""
    r, g, b = images.unbind(dim=-3)
    return (LUMA[0] * r + LUMA[1] * g + LUMA[2] * b).unsqueeze(-3)


def adjust_brightness(images: torch.Tensor, factor: float) -> torch.Tensor:
    return (images * factor).clamp(0, 1)


def adjust_contrast(images: torch.Tensor, factor: float) -> torch.Tensor:
    mean = grey(images).mean(dim=(-3, -2, -1), keepdim=True)
    return (factor * images + (1 - factor) * mean).clamp(0, 1)


def adjust_saturation(images: torch.Tensor, factor: float) -> torch.Tensor:
    return (factor * images + (1 - factor) * grey(images)).clamp(0, 1)


def adjust_hue(images: torch.Tensor, shift: float) -> torch.Tensor:
    """Rotate the hue by `shift` turns (in [-0.5, 0.5]), keeping HSV saturation and value."""
    value, _ = images.max(dim=-3)
    chroma = value - images.min(dim=-3).values
    saturation = torch.where(value > 0, chroma / value.clamp_min(1e-12), torch.zeros_like(value))
    r, g, b = images.unbind(dim=-3)
    safe = chroma.clamp_min(1e-12)
    sector = torch.where(value == r, ((g - b) / safe) % 6,
                         torch.where(value == g, (b - r) / safe + 2, (r - g) / safe + 4))
    hue = torch.where(chroma > 0, sector / 6, torch.zeros_like(value))
    hue = (hue + shift) % 1.0
    # HSV -> RGB: channel n in (5, 3, 1) is v - v s clamp(min(k, 4 - k), 0, 1) with k = (n + 6 h) mod 6.
    out = []
    for n in (5, 3, 1):
        k = (n + 6 * hue) % 6
        out.append(value - value * saturation * torch.minimum(k, 4 - k).clamp(0, 1))
    return torch.stack(out, dim=-3).clamp(0, 1)


class ColorJitter:
    """One random draw of the four adjustments, applicable to any number of images identically."""

    def __init__(self, generator: torch.Generator | None = None, strength: float = 0.2, hue: float = 0.1):
        def uniform(low: float, high: float) -> float:
            return float(low + (high - low) * torch.rand((), generator=generator))

        self.order = torch.randperm(4, generator=generator).tolist()
        self.factors = (uniform(1 - strength, 1 + strength), uniform(1 - strength, 1 + strength),
                        uniform(1 - strength, 1 + strength), uniform(-hue, hue))

    def __call__(self, images: torch.Tensor) -> torch.Tensor:
        ops = (adjust_brightness, adjust_contrast, adjust_saturation, adjust_hue)
        for op_index in self.order:
            images = ops[op_index](images, self.factors[op_index])
        return images
