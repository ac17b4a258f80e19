"""The loss of one batch: view synthesis from frames t-1, t+1 into t and Monodepth2's photometric objective.

For each scale s, the disparity is upsampled to the input resolution, turned into depth, and the source
frames are warped into frame t with the predicted poses (Sec. 3.1; Monodepth2's full-resolution
multi-scale). L = 1/S sum_s [ mean_p min(pe(I_t, I_{s'->t}), pe(I_t, I_{s'}) + noise)
+ 1e-3 * smooth(d_s, I_t at scale s) / 2^s ].

All scales and both sources are warped in one `grid_sample` call and scored in one photometric call; the
identity (unwarped) errors do not depend on the networks, so they are computed once per batch without
gradients, not once per scale. The smoothness term sees frame t area-averaged to each scale (Monodepth2
resizes with PIL's antialiasing filter).
"""

from __future__ import annotations

import contextlib

import torch
import torch.nn.functional as F

from adfa.core.errors import UserError
from adfa.geometry.view_synthesis import backproject, project
from adfa.losses.photometric import min_reprojection, photometric_error, smoothness_loss
from adfa.nets.depth_decoder import disp_to_depth
from adfa.train_day.config import TrainDayConfig


def warp_sources(disps: list[torch.Tensor], poses: torch.Tensor, sources: torch.Tensor, K: torch.Tensor,
                 inv_K: torch.Tensor, disparity: str) -> torch.Tensor:
    """Sources (N, B, 3, H, W) warped into the target with each scale's depth -> (N, S, B, 3, H, W)."""
    n, b, c, h, w = sources.shape
    s = len(disps)
    full = [d if d.shape[-2:] == (h, w) else F.interpolate(d, (h, w), mode="bilinear", align_corners=False)
            for d in disps]
    _, depth = disp_to_depth(torch.cat(full).float(), disparity)  # (S*B, 1, H, W)
    points = backproject(depth, inv_K.repeat(s, 1, 1))
    grids = torch.cat([project(points, K.repeat(s, 1, 1), poses[i].repeat(s, 1, 1), h, w) for i in range(n)])
    images = sources.unsqueeze(1).expand(n, s, b, c, h, w).reshape(n * s * b, c, h, w)
    warped = F.grid_sample(images, grids, padding_mode="border", align_corners=True)
    return warped.view(n, s, b, c, h, w)


def day_loss(disps: list[torch.Tensor], poses: torch.Tensor, batch: dict[str, torch.Tensor],
             config: TrainDayConfig) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """The training loss and its parts (detached scalars, for the log) for the network outputs on `batch`.

    disps: sigmoid disparities of frame t per scale; poses (2, B, 4, 4) from frame t into frames t-1, t+1;
    batch["color"] (B, 3, 3, H, W) without augmentation, frames (t, t-1, t+1).
    """
    color = batch["color"]
    target = color[:, 0]
    sources = color[:, 1:].transpose(0, 1)  # (2, B, 3, H, W)
    n, b, _, h, w = sources.shape
    s = len(disps)
    warped = warp_sources(disps, poses, sources, batch["K"], batch["inv_K"], config.disparity)
    reprojection = photometric_error(warped.view(n * s, b, 3, h, w), target, config.ssim_weight).view(n, s, b, h, w)
    identity = None
    if config.automask:
        with torch.no_grad():
            identity = photometric_error(sources, target, config.ssim_weight).unsqueeze(1).expand(n, s, b, h, w)
    best, moving = min_reprojection(reprojection, identity)  # (S, B, H, W)
    photometric = best.mean(dim=(1, 2, 3))
    smooth = torch.stack([
        smoothness_loss(disp.float(), target if i == 0 else F.avg_pool2d(target, 2**i)) / 2**i
        for i, disp in enumerate(disps)])
    loss = (photometric + config.smoothness_weight * smooth).mean()
    parts = {"photometric": photometric.mean().detach(), "smoothness": smooth.mean().detach(),
             "automask_kept": moving[0].float().mean()}
    return loss, parts


def known_poses(batch: dict[str, torch.Tensor], config: TrainDayConfig) -> torch.Tensor:
    """The batch's poses (B, 2, 4, 4) in metres as (2, B, 4, 4) with translations in network depth units."""
    if "poses" not in batch:
        raise UserError(f"poses {config.poses!r} needs samples that bring their 'poses' (TripletDataset with "
                        "pose_source); this dataset has none")
    poses = batch["poses"].transpose(0, 1).clone()
    poses[..., :3, 3] /= config.pose_unit_m
    return poses


def make_optimizer(model: torch.nn.Module, config: TrainDayConfig) -> torch.optim.Optimizer:
    """Adam at the configured rate; fused: one kernel over all 27M parameters instead of a dozen passes
    (3x faster on CPU than the per-parameter loop)."""
    return torch.optim.Adam(model.parameters(), lr=config.learning_rate, fused=True)


def train_step(net: torch.nn.Module, optimizer: torch.optim.Optimizer, batch: dict[str, torch.Tensor],
               config: TrainDayConfig, autocast=None) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """One update of all four networks on `batch`; returns the (detached) loss and its parts."""
    with autocast or contextlib.nullcontext():
        disps, poses = net(batch["color_aug"])
    if poses is None:
        poses = known_poses(batch, config)
    loss, parts = day_loss(disps, poses, batch, config)
    if not torch.isfinite(loss):
        raise UserError(f"the loss is {loss.item()}; lower the learning rate or check the data (K, inv_K and "
                        "images in [0, 1])")
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()
    return loss.detach(), parts
