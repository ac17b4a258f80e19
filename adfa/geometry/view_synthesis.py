"""View synthesis geometry (the paper's view-reconstruction module, Fig. 2a; Monodepth2's conventions).

Pixels p_t of the target frame are lifted with its depth, moved by the relative pose and projected into a
source frame: p_s ~ K T_{t->s} D_t(p_t) K^-1 p_t. Poses come from the pose network as axis-angle and
translation; `transformation_from_parameters` turns them into 4x4 matrices.
"""

from __future__ import annotations

import torch


def skew(v: torch.Tensor) -> torch.Tensor:
    """(B, 3) -> (B, 3, 3) cross-product matrices [v]x."""
    zero = torch.zeros_like(v[:, 0])
    x, y, z = v.unbind(1)
    return torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=1).view(-1, 3, 3)


def rotation_from_axisangle(axisangle: torch.Tensor) -> torch.Tensor:
    """Rodrigues' formula: (B, 3) axis * angle -> (B, 3, 3) rotation matrices.

    R = I + sin(a)/a [v]x + (1 - cos(a))/a^2 [v]x^2 with a = |v| (a floor of 1e-6 keeps the gradient
    finite at zero rotation, where both terms vanish anyway).
    """
    angle = torch.sqrt((axisangle * axisangle).sum(1) + 1e-12).clamp_min(1e-6)
    k = skew(axisangle)
    a = (torch.sin(angle) / angle).view(-1, 1, 1)
    b = ((1 - torch.cos(angle)) / angle**2).view(-1, 1, 1)
    eye = torch.eye(3, dtype=axisangle.dtype, device=axisangle.device)
    return eye + a * k + b * (k @ k)


def transformation_from_parameters(axisangle: torch.Tensor, translation: torch.Tensor,
                                   invert: bool = False) -> torch.Tensor:
    """(B, 3) + (B, 3) -> (B, 4, 4) [R | t]; with `invert` the inverse motion [R^T | -R^T t].

    Monodepth2 inverts for pairs fed as (source, target), so the matrix always maps target-camera points
    into the source camera.
    """
    rot = rotation_from_axisangle(axisangle)
    out = torch.zeros(axisangle.shape[0], 4, 4, dtype=axisangle.dtype, device=axisangle.device)
    out[:, 3, 3] = 1
    if invert:
        rot = rot.transpose(1, 2)
        translation = -(rot @ translation.unsqueeze(-1)).squeeze(-1)
    out[:, :3, :3] = rot
    out[:, :3, 3] = translation
    return out


def pixel_grid(height: int, width: int, device=None, dtype=torch.float32) -> torch.Tensor:
    """(3, H*W) homogeneous pixel coordinates (x, y, 1), x along the width, pixel centres at integers."""
    ys, xs = torch.meshgrid(torch.arange(height, device=device, dtype=dtype),
                            torch.arange(width, device=device, dtype=dtype), indexing="ij")
    return torch.stack([xs.reshape(-1), ys.reshape(-1), torch.ones_like(xs).reshape(-1)])


def backproject(depth: torch.Tensor, inv_K: torch.Tensor) -> torch.Tensor:
    """depth (B, 1, H, W) and inv_K (B, 4, 4) -> camera points (B, 4, H*W), homogeneous."""
    b, _, h, w = depth.shape
    rays = inv_K[:, :3, :3] @ pixel_grid(h, w, depth.device, depth.dtype)
    points = rays * depth.view(b, 1, -1)
    return torch.cat([points, torch.ones_like(points[:, :1])], dim=1)


def project(points: torch.Tensor, K: torch.Tensor, T: torch.Tensor, height: int, width: int,
            eps: float = 1e-7) -> torch.Tensor:
    """Camera points (B, 4, N) moved by T (B, 4, 4) and projected with K -> a `grid_sample` grid
    (B, H, W, 2) in [-1, 1] for `align_corners=True`."""
    cam = ((K @ T)[:, :3, :]) @ points
    pix = cam[:, :2] / (cam[:, 2:3] + eps)
    scale = torch.tensor([2.0 / (width - 1), 2.0 / (height - 1)], dtype=pix.dtype, device=pix.device)
    grid = pix * scale.view(1, 2, 1) - 1
    return grid.view(-1, 2, height, width).permute(0, 2, 3, 1)
