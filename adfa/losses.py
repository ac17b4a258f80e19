"""Self-supervised photometric losses of the day model (Monodepth2's, which the paper trains F_d, G_d with).

pe(I_a, I_b) = alpha/2 (1 - SSIM(I_a, I_b)) + (1 - alpha) |I_a - I_b|_1, alpha = 0.85, SSIM over 3x3
windows with reflection padding; per-pixel minimum over the source frames; auto-masking by letting the
unwarped sources (plus a 1e-5 Gaussian tie-breaker) compete in the same minimum; edge-aware smoothness
|d_x d*| e^-|d_x I| + |d_y d*| e^-|d_y I| on the mean-normalised disparity d* = d / mean(d).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

SSIM_C1 = 0.01**2
SSIM_C2 = 0.03**2


def _local_means(x: torch.Tensor) -> torch.Tensor:
    """3x3 box means with reflection padding, over the last two axes of (N, C, H, W).

    A depthwise convolution with weights 1/9: on CPU about 5x faster than `avg_pool2d`, forward and backward.
    """
    c = x.shape[1]
    weight = torch.full((c, 1, 3, 3), 1 / 9, dtype=x.dtype, device=x.device)
    return F.conv2d(F.pad(x, (1, 1, 1, 1), mode="reflect"), weight, groups=c)


def ssim_dissimilarity(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """(1 - SSIM) / 2 clamped to [0, 1], per pixel and channel.

    x: (K, B, C, H, W), K candidate images per target; y: (B, C, H, W). The target's local statistics are
    computed once for all K candidates, and all box filters run in one pooling call.
    """
    k, b, c, h, w = x.shape
    mu_y, yy = _local_means(torch.cat([y, y * y], dim=1)).split(c, dim=1)
    yk = y.unsqueeze(0).expand_as(x)
    x_stats = _local_means(torch.cat([x, x * x, x * yk], dim=2).view(k * b, 3 * c, h, w))
    mu_x, xx, xy = x_stats.view(k, b, 3 * c, h, w).split(c, dim=2)  # split: one cat backward, not 3 zero-fills
    sigma_x = xx - mu_x * mu_x
    sigma_y = yy - mu_y * mu_y
    sigma_xy = xy - mu_x * mu_y
    num = (2 * mu_x * mu_y + SSIM_C1) * (2 * sigma_xy + SSIM_C2)
    den = (mu_x * mu_x + mu_y * mu_y + SSIM_C1) * (sigma_x + sigma_y + SSIM_C2)
    return ((1 - num / den) / 2).clamp(0, 1)


def photometric_error(pred: torch.Tensor, target: torch.Tensor, alpha: float = 0.85) -> torch.Tensor:
    """pe per pixel: pred (K, B, 3, H, W), target (B, 3, H, W) -> (K, B, H, W)."""
    l1 = (pred - target.unsqueeze(0)).abs().mean(dim=2)
    if alpha == 0:
        return l1
    return alpha * ssim_dissimilarity(pred, target).mean(dim=2) + (1 - alpha) * l1


def min_reprojection(reprojection: torch.Tensor, identity: torch.Tensor | None,
                     noise: float = 1e-5) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-pixel minimum over sources (Monodepth2 eq. 4) with auto-masking (its eq. 5 as a joint minimum).

    reprojection, identity: (S, B, H, W) errors of the warped and the unwarped source frames. Returns the
    (B, H, W) minimum and the (B, H, W) boolean mask of pixels where a warped frame won (auto-mask).
    """
    if identity is None:
        return reprojection.min(dim=0).values, torch.ones_like(reprojection[0], dtype=torch.bool)
    identity = identity + noise * torch.randn_like(identity)
    best, idx = torch.cat([identity, reprojection]).min(dim=0)
    return best, idx >= identity.shape[0]


def smoothness_loss(disp: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
    """Edge-aware smoothness of the mean-normalised disparity: disp (B, 1, H, W), image (B, 3, H, W)."""
    disp = disp / (disp.mean(dim=(2, 3), keepdim=True) + 1e-7)
    grad_disp_x = (disp[..., :, :-1] - disp[..., :, 1:]).abs()
    grad_disp_y = (disp[..., :-1, :] - disp[..., 1:, :]).abs()
    grad_img_x = (image[..., :, :-1] - image[..., :, 1:]).abs().mean(1, keepdim=True)
    grad_img_y = (image[..., :-1, :] - image[..., 1:, :]).abs().mean(1, keepdim=True)
    return (grad_disp_x * torch.exp(-grad_img_x)).mean() + (grad_disp_y * torch.exp(-grad_img_y)).mean()
