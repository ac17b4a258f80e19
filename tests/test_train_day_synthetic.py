"""A synthetic TripletDataset (a textured wall seen by a camera moving towards it) and a training script.

Run as a script (also under torchrun) it trains the tiny profile on this data:
    python tests/test_train_day_synthetic.py --out RUN [--steps N] [--delay S] [--checksum FILE]
(a checkpoint after every step).
The tests here check that the data is geometrically consistent with the training loss.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import torch
import torch.nn.functional as F
from torch.utils.data import Dataset

WALL_Z = 6.0  # metres in front of the first camera
SPEED = (0.05, 0.0, 0.4)  # camera motion per frame, metres (x right, y down, z forward)


class WallTriplets(Dataset):
    """Samples with the data contract of adfa.data.TripletDataset: color, color_aug (3 frames t, t-1, t+1),
    K, inv_K (4x4 pixel intrinsics), timestamp. Frame i sees the wall from camera centre i * SPEED."""

    def __init__(self, size=(64, 64), length=8, seed=0, delay=0.0, with_poses=False):
        self.h, self.w = size
        self.length, self.delay, self.with_poses = length, delay, with_poses
        gen = torch.Generator().manual_seed(seed)
        coarse = torch.rand(1, 3, 12, 12, generator=gen)
        fine = torch.rand(1, 3, 48, 48, generator=gen)
        self.texture = (0.6 * F.interpolate(coarse, 96, mode="bicubic", align_corners=True)
                        + 0.4 * F.interpolate(fine, 96, mode="bilinear", align_corners=True)).clamp(0, 1)
        self.K = torch.tensor([[0.6 * self.w, 0, 0.5 * self.w, 0], [0, 0.6 * self.w, 0.5 * self.h, 0],
                               [0, 0, 1, 0], [0, 0, 0, 1]])

    def __len__(self):
        return self.length

    def depth(self, frame: int) -> float:
        return WALL_Z - frame * SPEED[2]

    def render(self, frame: int) -> torch.Tensor:
        ys, xs = torch.meshgrid(torch.arange(self.h, dtype=torch.float32), torch.arange(self.w, dtype=torch.float32),
                                indexing="ij")
        z = self.depth(frame)
        wx = (xs - self.K[0, 2]) / self.K[0, 0] * z + frame * SPEED[0]
        wy = (ys - self.K[1, 2]) / self.K[1, 1] * z + frame * SPEED[1]
        grid = torch.stack([wx / 4.0, wy / 4.0], dim=-1).unsqueeze(0)  # the wall spans [-4, 4] m
        return F.grid_sample(self.texture, grid, padding_mode="reflection", align_corners=True)[0]

    def __getitem__(self, i):
        if self.delay:
            time.sleep(self.delay)
        frame = i + 1
        color = torch.stack([self.render(frame + d) for d in (0, -1, 1)])
        gain = 0.8 + 0.4 * torch.rand(())  # a colour jitter drawn from the global RNG, as augmentation does
        sample = {"color": color, "color_aug": (color * gain).clamp(0, 1), "K": self.K.clone(),
                  "inv_K": torch.linalg.inv(self.K), "timestamp": torch.tensor(1_000_000 * frame)}
        if self.with_poses:  # as TripletDataset(pose_source=...): (2, 4, 4) in metres
            sample["poses"] = true_poses(1)[:, 0]
        return sample


def true_poses(batch_size: int) -> torch.Tensor:
    """T (2, B, 4, 4) from frame t into frames t-1 and t+1: points move against the camera."""
    out = torch.eye(4).repeat(2, batch_size, 1, 1)
    out[0, :, :3, 3] = torch.tensor(SPEED)
    out[1, :, :3, 3] = -torch.tensor(SPEED)
    return out


def _wall_loss(data, batch, config, poses, depths):
    """day_loss with a flat disparity per image: sigmoid output s with 1 / (0.01 + 9.99 s) = depth."""
    from adfa.train_day.step import day_loss

    s = torch.stack([(1 / torch.tensor(d) - 0.01) / 9.99 for d in depths]).view(-1, 1, 1, 1)
    disps = [s.expand(2, 1, 64 // 2**i, 64 // 2**i) for i in range(4)]
    return day_loss(disps, poses, batch, config)[0].item()


def _exact_config(**changes):
    from adfa.train_day.config import PROFILES

    return dataclasses.replace(PROFILES["tiny"], automask=False, smoothness_weight=0.0, disparity="monodepth2",
                               **changes)


def test_true_depth_and_pose_explain_the_frames():
    data = WallTriplets()
    batch = torch.utils.data.default_collate([data[0], data[3]])
    config = _exact_config()
    right = _wall_loss(data, batch, config, true_poses(2), [data.depth(1), data.depth(4)])
    wrong = _wall_loss(data, batch, config, true_poses(2), [2 * data.depth(1), 0.5 * data.depth(4)])
    assert right < 0.02 < wrong
    assert right < 0.2 * wrong


def test_known_poses_in_depth_units_explain_the_frames():
    from adfa.train_day.step import known_poses

    data = WallTriplets(with_poses=True)
    batch = torch.utils.data.default_collate([data[0], data[3]])
    config = _exact_config(poses="vo", pose_unit_m=4.0)
    poses = known_poses(batch, config)
    assert poses.shape == (2, 2, 4, 4)
    torch.testing.assert_close(poses[..., :3, 3], true_poses(2)[..., :3, 3] / 4.0)
    assert torch.equal(batch["poses"], torch.stack([true_poses(1)[:, 0]] * 2))  # the batch keeps its metres
    units = [data.depth(1) / 4.0, data.depth(4) / 4.0]  # the wall in units of 4 m
    right = _wall_loss(data, batch, config, poses, units)
    assert right < 0.02 < _wall_loss(data, batch, config, poses, [data.depth(1), data.depth(4)])


def main(argv=None):
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", required=True)
    parser.add_argument("--steps", type=int, default=3)
    parser.add_argument("--delay", type=float, default=0.0, help="seconds per sample (to be killed mid-run)")
    parser.add_argument("--checksum", help="write this rank's final parameter sum here (+ .<rank>)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)

    from adfa.core.runs import RunDir
    from adfa.train_day.config import PROFILES
    from adfa.train_day.loop import train_day
    from adfa.training.distributed import setup, teardown

    config = dataclasses.replace(PROFILES["tiny"], steps=args.steps, checkpoint_every=1)
    ctx = setup("cpu")
    try:
        result = train_day(RunDir(args.out), config, WallTriplets(delay=args.delay), ctx, profile="tiny")
        if args.checksum:
            sums = {name: float(p.double().sum()) for name, p in result.model.named_parameters()}
            Path(f"{args.checksum}.{ctx.rank}").write_text(json.dumps(sums))
    finally:
        teardown(ctx)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, os.fspath(Path(__file__).resolve().parents[1]))
    raise SystemExit(main())
