"""A simulated SICK LMS-151 front laser for night-town traverses, written as RobotCar's lms_front.

The LMS-151 sweeps 270 degrees in 0.5 degree steps (541 beams) at 50 Hz, in the x-y plane of its own frame;
beam angle a points along (cos a, sin a, 0) and a return at range r is stored as (r cos a, r sin a,
reflectance), float64, in `lms_front/<ts>.bin`, with `lms_front.timestamps` ("<us> <chunk>") beside it. The
sensor sits at the RobotCar lms_front extrinsics (`adfa.geometry.robotcar_se3`) on the vehicle. Each scan is
instantaneous at its timestamp (the SDK treats scans so), taken from the scene's true pose at that instant
(`Scene.camera_pose` at the scan time, not poses interpolated between frames: the interpolation error of the INS
or VO poses is part of what the ground-truth check measures), and sees the static town plus the oncoming cars of that
instant (`moving=False` leaves the cars out: a static scene for the check of `adfa.town.gt_check`).

The scene has no material reflectivity, so reflectance is the cosine of the incidence angle within the scan
plane, from the neighbouring returns (1 = head-on); the ground-truth export ignores it, as the SDK does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from adfa.data.layout import LASER, TraverseWriter, timestamps_file
from adfa.geometry.robotcar_se3 import G_CAMERA_IMAGE, LMS_FRONT_EXTRINSICS, build_se3_transform

SCAN_PERIOD_US = 20_000                                # 50 Hz
BEAM_ANGLES = np.deg2rad(np.arange(-270, 271) * 0.5)   # -135 .. +135 degrees, 541 beams
MIN_RANGE_M, MAX_RANGE_M = 0.5, 50.0                   # LMS-151 working range (10% reflectivity)
SCANS_PER_BATCH = 8  # the scene culls solids by the rays' bounding box: small batches cast faster


def scan_stamps(frame_stamps: np.ndarray) -> np.ndarray:
    """Scan times every 20 ms from the first to the last frame."""
    return np.arange(int(frame_stamps[0]), int(frame_stamps[-1]) + 1, SCAN_PERIOD_US, dtype=np.int64)


def laser_poses(scene, stamps: np.ndarray) -> np.ndarray:
    """(N, 4, 4) T_world_laser at `stamps`: the true vehicle pose at each time, times SE3(lms_front)."""
    vehicle = np.stack([scene.camera_pose(int(t)) for t in stamps]).reshape(-1, 4, 4) @ np.linalg.inv(G_CAMERA_IMAGE)
    return vehicle @ build_se3_transform(LMS_FRONT_EXTRINSICS)


def cast_scans(scene, poses: np.ndarray, stamps: np.ndarray, moving: bool = True) -> np.ndarray:
    """(S, 541) ranges of the scans at the laser poses and times; NaN where nothing is hit within range.

    The static town is cast for all scans at once; with `moving`, a scan during which the scene has moving
    solids (oncoming cars) is cast again with its own time, so cars are where they were at that instant.
    """
    beams = np.stack([np.cos(BEAM_ANGLES), np.sin(BEAM_ANGLES), np.zeros_like(BEAM_ANGLES)], axis=1)
    dirs = np.einsum("sij,bj->sbi", poses[:, :3, :3], beams)
    origins = np.repeat(poses[:, None, :3, 3], len(BEAM_ANGLES), axis=1)
    ranges = np.asarray(scene.raycast(origins.reshape(-1, 3), dirs.reshape(-1, 3), max_distance=MAX_RANGE_M),
                        dtype=np.float64).reshape(len(poses), len(BEAM_ANGLES))
    for k, stamp in enumerate(stamps if moving else []):
        if scene.moving_solids(int(stamp)):
            ranges[k] = scene.raycast(origins[k], dirs[k], timestamp_us=int(stamp), max_distance=MAX_RANGE_M)
    ranges[~((ranges >= MIN_RANGE_M) & (ranges <= MAX_RANGE_M))] = np.nan
    return ranges


def scan_points(ranges: np.ndarray) -> np.ndarray:
    """(N, 3) x, y, reflectance of one scan's valid returns."""
    x, y = ranges * np.cos(BEAM_ANGLES), ranges * np.sin(BEAM_ANGLES)
    points = np.stack([x, y], axis=1)
    tangent = np.gradient(points, axis=0)  # along the scan; NaN next to a gap, where it falls back to 1
    norm = np.linalg.norm(tangent, axis=1)
    beam = np.stack([np.cos(BEAM_ANGLES), np.sin(BEAM_ANGLES)], axis=1)
    sine = np.abs(np.sum(tangent * beam, axis=1)) / np.where(norm > 0, norm, 1.0)
    reflectance = np.sqrt(np.clip(1 - sine**2, 0, 1))
    reflectance[~np.isfinite(reflectance) | (norm == 0)] = 1.0
    valid = np.isfinite(ranges)
    return np.stack([x[valid], y[valid], reflectance[valid]], axis=1)


def simulate_traverse(scene, folder: str | Path, frame_stamps: np.ndarray, frame_chunks: np.ndarray | None = None,
                      progress: bool = True, moving: bool = True) -> int:
    """Write lms_front scans for one traverse folder (without the oncoming cars unless `moving`); return the
    number of scans.

    Resumable: scans already on disk are kept, and lms_front.timestamps, written last, marks completion.
    """
    from tqdm import tqdm

    writer = TraverseWriter(folder)
    frame_stamps = np.asarray(frame_stamps, dtype=np.int64)
    stamps = scan_stamps(frame_stamps)
    todo = np.array([not writer.scan_path(t).exists() for t in stamps], dtype=bool)
    poses = laser_poses(scene, stamps[todo]) if todo.any() else np.zeros((0, 4, 4))
    with tqdm(total=int(todo.sum()), desc=f"lidar {folder.name}", unit="scan", disable=not progress) as bar:
        for start in range(0, len(poses), SCANS_PER_BATCH):
            batch = stamps[todo][start:start + SCANS_PER_BATCH]
            ranges_batch = cast_scans(scene, poses[start:start + SCANS_PER_BATCH], batch, moving)
            for stamp, ranges in zip(batch, ranges_batch, strict=True):
                writer.write_scan(stamp, scan_points(ranges))
            bar.update(len(batch))
    chunks = np.ones(len(frame_stamps), dtype=np.int64) if frame_chunks is None else np.asarray(frame_chunks)
    previous_frame = np.searchsorted(frame_stamps, stamps, side="right") - 1
    writer.write_timestamps(stamps, chunks[previous_frame], sensor=LASER)
    return len(stamps)


def add_lidar(town_dir: str | Path, progress: bool = True) -> dict[str, int]:
    """Add lms_front scans to every traverse of an existing town; return scans per traverse.

    Traverses that already have a complete lms_front.timestamps are left as they are.
    """
    from adfa.core.errors import UserError
    from adfa.data.bad_input import Problems
    from adfa.data.timestamps import read_timestamps
    from adfa.town.scene import load_scene

    town_dir = Path(town_dir)
    found = town_dir.iterdir() if town_dir.is_dir() else []
    folders = sorted(p for p in found if (p / timestamps_file("stereo")).exists())
    if not folders:
        raise UserError(f"{town_dir}: no night-town traverses here (run adfa make-town first)")
    counts = {}
    for folder in folders:
        stamps, chunks = read_timestamps(folder / timestamps_file("stereo"), Problems(skip_bad=None))
        laser_stamps = folder / timestamps_file(LASER)
        if laser_stamps.exists():
            counts[folder.name] = len(read_timestamps(laser_stamps, Problems(skip_bad=None))[0])
            continue
        counts[folder.name] = simulate_traverse(load_scene(town_dir, folder.name), folder, stamps, chunks, progress)
    return counts
