"""Torch datasets over traverses: (t-1, t, t+1) training samples and unpaired single images.

A triplet sample follows docs/architecture.md: `color` and `color_aug` float32 (F, 3, H, W) in [0, 1] in the
order of `frame_ids` (default (0, -1, 1)), `K` and `inv_K` float32 (4, 4) pixel intrinsics at (H, W), and
the int64 `timestamp` of frame t. Augmentation is Monodepth2's (`augment.py`): colour jitter with
probability 0.5, identical over the frames, and a horizontal flip with probability 0.5 that also mirrors the
principal point (cx -> W - 1 - cx in the pixel-centre convention of `images.py`).

With `pose_source` ("vo" or "ins") a sample also holds `poses` float32 (F - 1, 4, 4): for each source frame
(the frame ids after 0) the rigid transform taking frame-t camera points into that frame's camera, in
metres, from the traverse's own poses; a flipped sample gets the mirrored motion (x negated on both sides).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from adfa.data.augment import ColorJitter
from adfa.data.traverse import Traverse

# Frame t is dropped as static when the INS says the car moved less than this between t and any of its
# neighbours (the paper leaves out frames where the car waits at signals; 0.1 m per frame is 1 m/s at 10 Hz).
STATIC_THRESHOLD_M = 0.1
# A neighbour more than this many frame intervals away (a skipped frame, a recording gap) breaks the triplet.
MAX_GAP_INTERVALS = 1.5


def _open(traverses) -> list[Traverse]:
    if isinstance(traverses, (str, Path, Traverse)):
        traverses = [traverses]
    return [t if isinstance(t, Traverse) else Traverse(t) for t in traverses]


def _allowed(traverse: Traverse, timestamps) -> np.ndarray:
    """Mask of the frames whose timestamps are in `timestamps` (all frames for None)."""
    if timestamps is None:
        return np.ones(len(traverse), dtype=bool)
    return np.isin(traverse.timestamps, np.asarray(timestamps, dtype=np.int64))


def _to_tensor(image: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(image).permute(2, 0, 1).float().div_(255)


class TripletDataset(Dataset):
    """Samples (frame_ids around t) from traverses, with static frames dropped by INS motion.

    `static_threshold_m`: frame t is kept only if the interpolated INS position moved at least this far
    between t and each neighbour. `timestamps`: optional allowed centre frames (a split).
    `dropped_static` counts the frames left out as static.
    """

    def __init__(self, traverses, size: tuple[int, int], frame_ids=(0, -1, 1), augment: bool = True,
                 static_threshold_m: float = STATIC_THRESHOLD_M, crop: str | None = None, timestamps=None,
                 pose_source: str | None = None):
        if frame_ids[0] != 0:
            raise ValueError("frame_ids must start with 0, the target frame")
        self.traverses = _open(traverses)
        self.size = tuple(size)
        self.frame_ids = tuple(frame_ids)
        self.augment = augment
        self.crop = crop
        self.samples: list[tuple[int, int]] = []
        self.dropped_static = 0
        offsets = np.array([f for f in self.frame_ids if f != 0], dtype=np.int64)
        for t_index, traverse in enumerate(self.traverses):
            positions = traverse.gps_positions()
            stamps = traverse.timestamps
            interval = np.median(np.diff(stamps)) if len(stamps) > 1 else 0
            allowed = _allowed(traverse, timestamps)
            for i in np.flatnonzero(allowed):
                neighbours = i + offsets
                if neighbours.min() < 0 or neighbours.max() >= len(traverse):
                    continue
                if np.any(np.abs(stamps[neighbours] - stamps[i]) > MAX_GAP_INTERVALS * np.abs(offsets) * interval):
                    continue
                if np.linalg.norm(positions[neighbours] - positions[i], axis=1).min() < static_threshold_m:
                    self.dropped_static += 1
                    continue
                self.samples.append((t_index, int(i)))
        self._k = [t.intrinsics(self.size, crop) for t in self.traverses]
        self._camera_poses = [t.poses(pose_source) for t in self.traverses] if pose_source else None

    def __len__(self) -> int:
        return len(self.samples)

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        t_index, i = self.samples[index]
        traverse = self.traverses[t_index]
        color = torch.stack([_to_tensor(traverse.load_image(i + f, self.size, self.crop)) for f in self.frame_ids])
        k = np.eye(4)
        k[:3, :3] = self._k[t_index]
        color_aug = color
        flipped = False
        if self.augment:
            if torch.rand(()) < 0.5:
                color_aug = ColorJitter()(color)
            if torch.rand(()) < 0.5:
                color, color_aug, flipped = color.flip(-1), color_aug.flip(-1), True
                k[0, 2] = self.size[1] - 1 - k[0, 2]
        sample = {"color": color, "color_aug": color_aug.contiguous(), "K": torch.from_numpy(k).float(),
                  "inv_K": torch.from_numpy(np.linalg.inv(k)).float(),
                  "timestamp": torch.tensor(traverse.timestamps[i], dtype=torch.int64)}
        if self._camera_poses is not None:
            sample["poses"] = torch.from_numpy(self._relative_poses(t_index, i, flipped)).float()
        return sample

    def _relative_poses(self, t_index: int, i: int, flipped: bool) -> np.ndarray:
        """(F - 1, 4, 4) T_source_target = inv(T_world_source) @ T_world_target, mirrored when flipped."""
        poses = self._camera_poses[t_index]
        relative = np.stack([np.linalg.inv(poses[i + f]) @ poses[i] for f in self.frame_ids[1:]])
        if flipped:
            mirror = np.diag([-1.0, 1.0, 1.0, 1.0])
            relative = mirror @ relative @ mirror
        return relative


class ImageDataset(Dataset):
    """Unpaired single images of traverses (ADFA's day and night sets, CycleGAN): `color`, `timestamp`."""

    def __init__(self, traverses, size: tuple[int, int], crop: str | None = None, timestamps=None):
        self.traverses = _open(traverses)
        self.size = tuple(size)
        self.crop = crop
        self.samples = [(t_index, int(i)) for t_index, traverse in enumerate(self.traverses)
                        for i in np.flatnonzero(_allowed(traverse, timestamps))]

    def __len__(self) -> int:
        return len(self.samples)

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        t_index, i = self.samples[index]
        traverse = self.traverses[t_index]
        return {"color": _to_tensor(traverse.load_image(i, self.size, self.crop)),
                "timestamp": torch.tensor(traverse.timestamps[i], dtype=torch.int64)}
