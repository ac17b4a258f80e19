"""Day-depth training throughput: `adfa train-day`'s step in fp32 and bf16 against a Monodepth2-pattern step.

All train the same networks (ResNet18 depth encoder, separate ResNet18 pose encoder on frame pairs,
Monodepth2 depth and pose decoders) on frames 0, -1, 1 with four scales at 64x128, batch 8, on random
images; the `known` variants train depth alone with the batch's poses (`--poses vo`/`ins`, the reference
profile's setting). `-bf16` variants run the networks under bf16 autocast (adfa.core.precision: only where the
CPU multiplies bf16 natively, else they are fp32); the loss and the disparity heads stay fp32. The peer
follows Monodepth2's `Trainer.process_batch`: pose pairs one at a time, warping and scoring scale by scale
and source by source, identity errors recomputed per scale, SSIM with five separately padded box filters,
torch's default (per-parameter) Adam, NCHW tensors. The reference number of Monodepth2 itself on this machine
(../shared/facts/machine.md) is 5.3 samples/s at 1.52 s/step.

    python -m benchmarks.bench_train [--steps 5] [--threads 2] [--variants ours,ours-bf16,known,known-bf16,peer]

Steps are timed in turns (ours, ours-bf16, ..., peer, then again) so that load from other processes hits
all alike; the table gives the fastest and the median step, and the CPU time of the fastest (all threads;
under load the ratio of CPU times is the steadier comparison). FLOPs are counted by torch's FlopCounterMode
(convolutions and matrix products, forward and backward); each row's share of peak is against the measured
matrix-product peak of its own precision.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import os
import statistics
import sys
import time
from functools import partial

import torch
import torch.nn.functional as F

from adfa.core.cli import add_size_flag
from adfa.core.host import cpu_name
from adfa.core.precision import autocast
from adfa.core.threads import torch_threads
from adfa.geometry.view_synthesis import backproject, project, transformation_from_parameters
from adfa.losses.photometric import SSIM_C1, SSIM_C2, smoothness_loss
from adfa.nets.day_depth import DayDepthModel
from adfa.nets.depth_decoder import disp_to_depth
from adfa.train_day.config import TrainDayConfig
from adfa.train_day.step import make_optimizer, train_step
from adfa.training.memory import keep_freed_memory
from benchmarks.peak import describe, gflop_of, peaks, share_text

MONODEPTH2_SAMPLES_S = 5.3


def _batch(b: int, h: int, w: int) -> dict[str, torch.Tensor]:
    gen = torch.Generator().manual_seed(0)
    K = torch.tensor([[0.58 * w, 0, 0.5 * w, 0], [0, 1.92 * h, 0.5 * h, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    K = K.expand(b, 4, 4).contiguous()
    color = torch.rand(b, 3, 3, h, w, generator=gen)
    poses = torch.eye(4).repeat(b, 2, 1, 1)
    poses[:, :, 0, 3] = torch.tensor([0.5, -0.5])  # metres sideways to frames t-1, t+1 (for `known`)
    return {"color": color, "color_aug": color.clone(), "K": K, "inv_K": torch.linalg.inv(K), "poses": poses}


def _ours(config, bf16: bool = False):
    model = DayDepthModel(config.architecture)
    if config.channels_last:
        model = model.to(memory_format=torch.channels_last)
    optimizer = make_optimizer(model, config)
    return model, lambda batch: train_step(model, optimizer, batch, config, autocast(bf16, "cpu"))


def _peer_ssim(x, y):
    pad = torch.nn.ReflectionPad2d(1)
    x, y = pad(x), pad(y)
    mu_x, mu_y = F.avg_pool2d(x, 3, 1), F.avg_pool2d(y, 3, 1)
    sigma_x = F.avg_pool2d(x * x, 3, 1) - mu_x**2
    sigma_y = F.avg_pool2d(y * y, 3, 1) - mu_y**2
    sigma_xy = F.avg_pool2d(x * y, 3, 1) - mu_x * mu_y
    n = (2 * mu_x * mu_y + SSIM_C1) * (2 * sigma_xy + SSIM_C2)
    d = (mu_x**2 + mu_y**2 + SSIM_C1) * (sigma_x + sigma_y + SSIM_C2)
    return torch.clamp((1 - n / d) / 2, 0, 1)


def _peer_reprojection(pred, target):
    return 0.85 * _peer_ssim(pred, target).mean(1, True) + 0.15 * (target - pred).abs().mean(1, True)


def peer_loss(disps: list[torch.Tensor], poses: dict[int, torch.Tensor], batch: dict[str, torch.Tensor],
              noise: float = 1e-5) -> torch.Tensor:
    """Monodepth2's `compute_losses` pattern: scale by scale and source by source (poses[1] into frame t-1,
    poses[2] into t+1), identity errors recomputed per scale, SSIM with five padded box filters."""
    color, K, inv_K = batch["color"], batch["K"], batch["inv_K"]
    target, h, w = color[:, 0], color.shape[-2], color.shape[-1]
    total = 0
    for s, disp in enumerate(disps):
        full = F.interpolate(disp, (h, w), mode="bilinear", align_corners=False)
        points = backproject(disp_to_depth(full)[1], inv_K)
        reproj = [_peer_reprojection(F.grid_sample(color[:, i], project(points, K, poses[i], h, w),
                                                   padding_mode="border", align_corners=True), target)
                  for i in (1, 2)]
        ident = [_peer_reprojection(color[:, i], target) for i in (1, 2)]
        ident = torch.cat(ident, 1) + torch.randn(target.shape[0], 2, h, w) * noise
        loss = torch.cat([ident, *reproj], 1).min(dim=1).values.mean()
        small = target if s == 0 else F.interpolate(target, disp.shape[-2:], mode="area")
        total = total + loss + 1e-3 * smoothness_loss(disp, small) / 2**s
    return total / len(disps)


def _peer(config):
    model = DayDepthModel(config.architecture)
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-4)

    def step(batch):
        aug = batch["color_aug"]
        disps = model.depth_decoder(model.day_encoder(aug[:, 0]))
        poses = {}
        for i, f in ((1, -1), (2, 1)):
            pair = torch.cat([aug[:, i], aug[:, 0]] if f < 0 else [aug[:, 0], aug[:, i]], 1)
            axisangle, translation = model.pose_decoder(model.pose_encoder(pair))
            poses[i] = transformation_from_parameters(axisangle, translation, invert=f < 0)
        total = peer_loss(disps, poses, batch)
        optimizer.zero_grad()
        total.backward()
        optimizer.step()
        return total

    return model, step


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_train")
    parser.add_argument("--steps", type=int, default=5, help="timed steps per variant (after one warm-up)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--batch-size", type=int, default=8)
    add_size_flag(parser, "image size", default=(64, 128))
    parser.add_argument("--variants", default="ours,ours-bf16,known,known-bf16,peer")
    args = parser.parse_args([] if argv is None else argv)  # the benchmarks runner calls main() with defaults
    with torch_threads(args.threads):   # restored after: main() also runs in-process (tests, the runner)
        _report(args, argv)


def _report(args, argv: list[str] | None) -> None:
    torch.manual_seed(0)
    keep_freed_memory()  # as the trainers do (adfa.training.memory)
    h, w = args.size
    base = TrainDayConfig(height=h, width=w, batch_size=args.batch_size)
    known = dataclasses.replace(base, poses="vo")
    makers = {"ours": lambda: _ours(base), "ours-bf16": lambda: _ours(base, True),
              "known": lambda: _ours(known), "known-bf16": lambda: _ours(known, True),
              "ours-nchw": lambda: _ours(dataclasses.replace(base, channels_last=False)),
              "known-nchw": lambda: _ours(dataclasses.replace(known, channels_last=False)), "peer": lambda: _peer(base)}
    names = args.variants.split(",")
    batch = _batch(args.batch_size, h, w)
    steps, flops = {}, {}
    for name in names:
        steps[name] = makers[name]()[1]
        steps[name](batch)  # warm-up
    for name in names:  # the same work in either precision: counted once per fp32 variant
        flops[name] = flops.get(name.removesuffix("-bf16")) or gflop_of(partial(steps[name], batch))
    wall: dict[str, list[float]] = {n: [] for n in names}
    cpu: dict[str, list[float]] = {n: [] for n in names}
    load_before = os.getloadavg()[0]
    for i in range(args.steps):
        for name in names if i % 2 == 0 else names[::-1]:
            t0, c0 = time.perf_counter(), time.process_time()
            steps[name](batch)
            wall[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
    load_after = os.getloadavg()[0]
    peak = peaks()

    cmd = "python -m benchmarks.bench_train " + " ".join(argv or [])
    print(f"## Day-depth training throughput, fp32 and bf16 ({h}x{w}, batch {args.batch_size}, ResNet18 depth "
          "+ pose or known poses, frames 0,-1,1, 4 scales)\n")
    print(f"`{cmd.strip()}` on {datetime.date.today()}, {cpu_name()}, "
          f"{os.cpu_count()} cores, {args.threads} threads, torch {torch.__version__}; {args.steps} timed steps per "
          f"variant after one warm-up, in turns; load average {load_before:.1f} -> {load_after:.1f} (other processes "
          f"share the cores when it is above ~0). GFLOP per step: "
          f"{', '.join(f'{n} {flops[n]:.1f}' for n in names if not n.endswith('-bf16'))}; {describe(peak)}.\n")
    print("| variant | fastest s/step | median s/step | CPU s/step (fastest) | samples/s (median) | GFLOP/s (median) | "
          "share of peak | bf16 vs fp32 (median) | vs peer (median) | vs Monodepth2 5.3 samples/s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    median = {n: statistics.median(wall[n]) for n in names}
    for name in names:
        rate, precision = args.batch_size / median[name], "bf16" if name.endswith("-bf16") else "fp32"
        share = share_text(flops[name] / median[name], peak[precision])
        twin = name.removesuffix("-bf16")
        vs_fp32 = f"{median[twin] / median[name]:.2f}x" if precision == "bf16" and twin in median else "-"
        vs_peer = f"{median['peer'] / median[name]:.2f}x" if "peer" in median and twin != "known" else "-"
        print(f"| {name} | {min(wall[name]):.3f} | {median[name]:.3f} | {min(cpu[name]):.3f} | {rate:.2f} | "
              f"{flops[name] / median[name]:.1f} | {share} | {vs_fp32} | {vs_peer} | "
              f"{rate / MONODEPTH2_SAMPLES_S:.2f}x |")
    print()


if __name__ == "__main__":
    main(sys.argv[1:])
