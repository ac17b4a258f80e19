"""Ground-truth depth export: `gt_depths.npz` with `depth` (N, H, W float32 metres, 0 = none), `timestamps` and
`crop` (the crop preset the frames were cut to, "" for none: what `adfa.evaluation.gt_crop` matches to a model).

Sources: "depth" reads depth/<ts>.npy (the night town's exact depth); "lidar" accumulates lms_front scans
with INS or VO poses, the SDK's method (`laser.py`). Frames are written one by one to `<out>.partial/`, so an
interrupted export resumes where it stopped; the finished file is written atomically and the folder removed.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np

from adfa.core.config import override, require_choice, require_positive, require_size
from adfa.core.errors import UserError
from adfa.core.fileio import atomic_path, read_json, sweep_temporaries, write_json
from adfa.core.locks import locked
from adfa.data.extrinsics import load_extrinsics
from adfa.data.images import CROPS, crop_box
from adfa.data.poses import POSE_TABLES
from adfa.data.traverse import Traverse
from adfa.geometry.robotcar_se3 import G_CAMERA_IMAGE

GT_SOURCES = ("depth", "lidar")


@dataclasses.dataclass(frozen=True)
class GTSettings:
    """How `export_gt` makes ground truth. The lidar source takes `poses`, `window_us`, `extrinsics_dir`,
    `pixel_rule`, `visibility` (an `adfa.data.laser.Visibility` or None) and `max_vantage_m` (see
    `laser.lidar_depth`)."""

    source: str = "depth"              # GT_SOURCES
    poses: str = "vo"                  # the pose table that places the laser scans (POSE_TABLES)
    window_us: float = 1e7             # scans within +- this of a frame's timestamp
    size: tuple[int, int] | None = None  # (H, W) of the GT; None: the (cropped) frame's own size
    crop: str | None = None            # a crop preset of adfa.data.images.CROPS
    extrinsics_dir: str | Path | None = None  # None: RobotCar's extrinsics
    pixel_rule: str = "nearest"        # adfa.data.laser.PIXEL_RULES
    visibility: object = None
    max_vantage_m: float | None = None

    def validate(self) -> GTSettings:
        """Self, after checking the settings; UserError naming the first that does not fit."""
        from adfa.data.laser import PIXEL_RULES

        for what, value, allowed in (("ground-truth source", self.source, GT_SOURCES),
                                     ("pixel rule", self.pixel_rule, PIXEL_RULES)):
            if value not in allowed:
                raise UserError(f"unknown {what} {value!r}; choose one of {', '.join(allowed)}")
        require_choice("poses", self.poses, POSE_TABLES)
        if self.crop is not None:
            require_choice("crop", self.crop, CROPS)
        if self.size is not None:
            require_size("size", self.size, multiple=1, minimum=1)
        require_positive(self, "window_us", "max_vantage_m")
        return self


def export_gt(traverse: Traverse, out: str | Path, settings: GTSettings | None = None, *, stamps=None,
              compare_depth: bool = False, progress: bool = True, wait: bool = False, **fields) -> dict:
    """Write the ground truth of the frames `stamps` (default all) of `traverse` to `out` by `settings` (with
    any GTSettings `fields` given as keywords replaced); return a summary (frames, size, mean and minimum share
    of pixels with ground truth, frames without any). With `compare_depth`, also the shares of covered pixels
    within 2% and 5% of depth/ (the night town's exact depth; moving cars included: `adfa.town.gt_check`
    restricts it to static scenes). `out` is locked while it is written (`adfa.core.locks`; `wait` for another
    writer rather than stop)."""
    settings = override(settings or GTSettings(), **fields)
    out = Path(out)
    with locked(out, folder=False, wait=wait):
        return _export_gt(traverse, out, stamps, settings, compare_depth, progress)


def _export_gt(traverse: Traverse, out: Path, stamps, gt: GTSettings, compare_depth: bool, progress: bool) -> dict:
    from tqdm import tqdm

    indices = np.arange(len(traverse)) if stamps is None else traverse.index(stamps)
    crop = gt.crop
    top, bottom, left, right = crop_box(crop, *traverse.image_size, str(traverse.path))
    size = tuple(gt.size) if gt.size is not None else (bottom - top, right - left)
    settings = {"traverse": str(traverse.path.resolve()), "source": gt.source, "poses": gt.poses,
                "window_us": gt.window_us, "size": list(size), "crop": crop, "extrinsics": str(gt.extrinsics_dir),
                "pixel_rule": gt.pixel_rule,
                "visibility": None if gt.visibility is None else dataclasses.asdict(gt.visibility),
                "max_vantage_m": gt.max_vantage_m, "timestamps": [int(traverse.timestamps[i]) for i in indices]}
    parts = _parts_folder(out, settings)
    frame_depth = _depth_source(traverse, gt, size)
    order = sorted(range(len(indices)), key=lambda j: traverse.timestamps[indices[j]])  # the laser window slides
    for j in tqdm(order, desc=f"export-gt {traverse.name}", unit="frame", disable=not progress):
        part = parts / f"{traverse.timestamps[indices[j]]}.npy"
        if not part.exists():
            with atomic_path(part) as tmp:
                np.save(tmp, frame_depth(int(indices[j])))
    depth = np.stack([np.load(parts / f"{traverse.timestamps[i]}.npy") for i in indices])
    with atomic_path(out) as tmp:
        np.savez_compressed(tmp, depth=depth, timestamps=traverse.timestamps[indices].astype(np.int64),
                            crop=np.array(crop or ""))
    shutil.rmtree(parts)
    coverage = (depth > 0).mean(axis=(1, 2))
    summary = {"frames": len(indices), "size": list(size), "coverage_mean": float(coverage.mean()),
               "coverage_min": float(coverage.min()), "frames_without_gt": int((coverage == 0).sum())}
    if compare_depth:
        exact = np.stack([traverse.depth(int(i), size, crop) for i in indices])
        covered = (depth > 0) & (exact > 0)
        rel = np.abs(depth[covered] - exact[covered]) / exact[covered]
        summary.update(within_2pct=float((rel < 0.02).mean()), within_5pct=float((rel < 0.05).mean()))
    return summary


def _parts_folder(out: Path, settings: dict) -> Path:
    """The resume folder of `out`; emptied when it belongs to other settings."""
    parts = out.with_name(out.name + ".partial")
    settings_path = parts / "settings.json"
    sweep_temporaries(parts)
    if parts.exists() and (not settings_path.exists() or read_json(settings_path) != settings):
        print(f"{parts}: left by an export with other settings; starting over")
        shutil.rmtree(parts)
    if not parts.exists():
        write_json(settings_path, settings)
    return parts


def _depth_source(traverse: Traverse, gt: GTSettings, size: tuple[int, int]):
    """A function frame index -> float32 (H, W) ground truth at `size`."""
    if gt.source == "depth":
        if not (traverse.path / "depth").is_dir():
            raise UserError(f"{traverse.path / 'depth'}: no depth folder; use --source lidar")
        return lambda i: traverse.depth(i, size, gt.crop)
    from adfa.data.laser import LaserCloud, lidar_depth

    extrinsics = load_extrinsics(gt.extrinsics_dir)
    cloud = LaserCloud(traverse, gt.poses, extrinsics)
    k = traverse.intrinsics(size, gt.crop)
    g_camera_image = traverse.camera_model.G_camera_image if traverse.camera_model is not None else G_CAMERA_IMAGE
    return lambda i: lidar_depth(cloud, traverse, i, gt.poses, extrinsics, k, size, gt.window_us, g_camera_image,
                                 gt.pixel_rule, gt.visibility, gt.max_vantage_m)
