"""Push-broom laser ground truth, the RobotCar SDK's method (`build_pointcloud.py`, `project_laser_into_camera.py`).

A 2D scan `lms_front/<ts>.bin` holds float64 (x, y, reflectance) triples in the laser frame (z = 0). With a
pose source P (INS or VO) the SDK forms, for an image at time t0 and every scan time ti in [t0 - w, t0 + w],

    p_camera = G_camera_P  inv(P(t0)) P(ti)  G_P_laser  [x, y, 0, 1]

with G_P_laser = SE3(lms_front) for VO and inv(SE3(ins)) SE3(lms_front) for INS, G_camera_P = SE3(stereo)
for VO and SE3(stereo) SE3(ins) for INS, then projects through G_camera_image and the pinhole K, keeping
points in front of the camera. Each pixel keeps the nearest depth (camera z), or with rule "centre" the
front-surface point closest to the pixel centre (`project_depth`).

Accumulating +-10 s of scans from vantage points metres apart lets surfaces that the camera cannot see show
through thin or unscanned occluders (poles, lamps, tree crowns, the never-scanned rear faces of parked cars).
Two optional cleanups, off by default (the SDK's GT, which published RobotCar results use, has neither):
`Visibility` drops points that nearer points around them in the image hide, and `max_vantage_m` keeps only
the scans taken within that distance of the camera.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np

from adfa.core.errors import UserError
from adfa.data.bad_input import Problems
from adfa.data.layout import LASER, frame_file, timestamps_file
from adfa.data.poses import interpolate_poses
from adfa.data.timestamps import read_timestamps
from adfa.data.traverse import Traverse
from adfa.geometry.robotcar_se3 import G_CAMERA_IMAGE


def read_scan(path: Path) -> np.ndarray:
    """(N, 3) float64 x, y, reflectance of one scan file."""
    try:
        data = np.fromfile(path, dtype=np.float64)
    except FileNotFoundError:
        raise UserError(f"{path}: laser scan listed but missing") from None
    if data.size % 3:
        raise UserError(f"{path}: {path.stat().st_size} bytes is not a whole number of float64 triples")
    return data.reshape(-1, 3)


def pose_source_transforms(source: str, extrinsics: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(G_camera_P, G_P_laser) of a pose source, as the SDK builds them."""
    g_camera_p = extrinsics["stereo"]
    g_p_laser = extrinsics["lms_front"]
    if source == "ins":
        g_camera_p = g_camera_p @ extrinsics["ins"]
        g_p_laser = np.linalg.solve(extrinsics["ins"], g_p_laser)
    return g_camera_p, g_p_laser


class LaserCloud:
    """The scans of a traverse in the pose-source world frame, loaded once per scan for a sliding window.

    Scans outside the coverage of the pose table are left out (the SDK refuses them).
    """

    def __init__(self, traverse: Traverse, source: str, extrinsics: dict[str, np.ndarray], sensor: str = LASER):
        self.root, self.sensor = traverse.path, sensor
        stamps_path = traverse.path / timestamps_file(sensor)
        stamps, _ = read_timestamps(stamps_path, Problems(traverse.skip_bad))
        table_stamps, table, _ = traverse.pose_table(source)
        stamps = stamps[(stamps >= table_stamps[0]) & (stamps <= table_stamps[-1])]
        if not len(stamps):
            raise UserError(f"{stamps_path}: no scan lies within the {source} poses")
        self.stamps = stamps
        _, g_p_laser = pose_source_transforms(source, extrinsics)
        self._scan_to_world = interpolate_poses(table_stamps, table, stamps) @ g_p_laser
        self._cache: dict[int, np.ndarray] = {}

    def _world_points(self, k: int) -> np.ndarray:
        """(4, N) homogeneous points of scan k in the pose-source world frame."""
        if k not in self._cache:
            scan = read_scan(frame_file(self.root, self.sensor, self.stamps[k], ".bin"))
            local = np.stack([scan[:, 0], scan[:, 1], np.zeros(len(scan)), np.ones(len(scan))])
            self._cache[k] = self._scan_to_world[k] @ local
        return self._cache[k]

    def window(self, start_us: int, end_us: int, near: np.ndarray | None = None, radius_m: float | None = None):
        """(4, N) world points of the scans with start_us <= ts <= end_us (and, with `radius_m`, whose laser
        lay within radius_m of the world point `near`); older cached scans are dropped."""
        first = np.searchsorted(self.stamps, start_us, side="left")
        last = np.searchsorted(self.stamps, end_us, side="right")
        for k in [k for k in self._cache if k < first]:
            del self._cache[k]
        scans = np.arange(first, last)
        if radius_m is not None:
            gap = np.linalg.norm(self._scan_to_world[scans, :3, 3] - np.asarray(near)[:3], axis=1)
            scans = scans[gap <= radius_m]
        parts = [self._world_points(k) for k in scans]
        return np.concatenate(parts, axis=1) if parts else np.zeros((4, 0))


# Pixel rules: "nearest" keeps the smallest z of the points in a pixel (the SDK/Monodepth2 rule: occluders win,
# but with many points per pixel it reports the pixel's near edge); "centre" keeps, among the points within
# FRONT_BAND of that smallest z (the front surface), the one that projects closest to the pixel centre.
PIXEL_RULES = ("nearest", "centre")
FRONT_BAND = 0.05


@dataclasses.dataclass(frozen=True)
class Visibility:
    """Occlusion filter for accumulated laser points, the z-buffer neighbourhood test used to clean accumulated
    lidar GT: a point is dropped when an occluder point projects within the `kernel` x `kernel` pixels around
    it, or has a "stixel" covering it, and is nearer by more than `margin` of its depth.

    Stixels (objects stand on the ground, Badino et al. 2009): an occluder point also hides the pixels below it
    in its column (`kernel` wide) down to the ground or `stixel_m` metres below it, whichever is nearer; the
    push-broom laser never scans the rear faces of parked cars, but it scans their tops, and this puts the
    missing face back. Ground points never count as occluders: on a road seen at a grazing angle the pixels
    below are nearer by more than any useful margin (at 128x256, ~6% per pixel row at 17 m), so with them the
    test would drop the far road, which nothing hides. Ground = points less than `ground_band_m` above the
    ground height, the median height of the points within 6 m ahead of the camera and 1.5 m of its axis (the
    road the car is on); with fewer than 10 such points every point is an occluder and there are no stixels.
    The defaults were chosen on the night town (docs/results/gt_agreement.md).
    """

    kernel: int = 11
    margin: float = 0.1
    ground_band_m: float = 0.3
    stixel_m: float = 3.0

    def __post_init__(self):
        if self.kernel < 1 or self.kernel % 2 == 0:
            raise UserError(f"occlusion kernel {self.kernel}: must be a positive odd number of pixels")
        if self.margin < 0 or self.stixel_m < 0:
            raise UserError(f"occlusion margin {self.margin} and stixel height {self.stixel_m} must be >= 0")

    def keep(self, x, y, z, row, col, size, fy: float, cy: float) -> np.ndarray:
        """Mask of the points to keep: camera axes x right, y down, z forward; pixel row, col inside `size`;
        fy, cy of the intrinsics."""
        ahead = (z < 6.0) & (np.abs(x) < 1.5) & (y > 0)
        ground_y = float(np.median(y[ahead])) if ahead.sum() >= 10 else None
        occluder = np.ones(len(z), dtype=bool) if ground_y is None else y < ground_y - self.ground_band_m
        far = np.float32(np.finfo(np.float32).max)
        nearest = np.full(size, far, dtype=np.float32)
        np.minimum.at(nearest, (row[occluder], col[occluder]), z[occluder].astype(np.float32))
        square = np.ones((self.kernel, self.kernel), np.uint8)
        cover = cv2.erode(nearest, square, borderType=cv2.BORDER_CONSTANT, borderValue=float(far))  # local min
        if ground_y is not None and self.stixel_m > 0:
            r, c = np.nonzero(nearest < far)
            depth = nearest[r, c].astype(np.float64)
            drop = np.minimum(np.clip(ground_y - (r - cy) * depth / fy, 0, None), self.stixel_m)
            rows = np.minimum(np.ceil(fy * drop / depth).astype(np.int64), size[0] - 1 - r)
            starts = np.repeat(np.cumsum(rows + 1) - (rows + 1), rows + 1)
            below = np.repeat(r, rows + 1) + np.arange(starts.size) - starts
            stixels = np.full(size, far, dtype=np.float32)
            np.minimum.at(stixels, (below, np.repeat(c, rows + 1)), np.repeat(nearest[r, c], rows + 1))
            wide = np.ones((1, self.kernel), np.uint8)
            cover = np.minimum(cover, cv2.erode(stixels, wide, borderType=cv2.BORDER_CONSTANT,
                                                borderValue=float(far)))
        return z <= cover[row, col].astype(np.float64) * (1 + self.margin)


def project_depth(points_camera: np.ndarray, k: np.ndarray, size: tuple[int, int],
                  g_camera_image: np.ndarray = G_CAMERA_IMAGE, rule: str = "nearest",
                  visibility: Visibility | None = None) -> np.ndarray:
    """float32 (H, W) depth image (camera z, 0 where no point falls) of (4, N) points in the camera (vehicle)
    frame. Pixel (r, c) takes the points with round(v) = r, round(u) = c (pixel-centre convention: pixel c is
    centred on u = c, as K and the night town's renderer define it), drops the points `visibility` finds
    hidden, and reduces the rest by `rule` (see PIXEL_RULES)."""
    if rule not in PIXEL_RULES:
        raise UserError(f"unknown pixel rule {rule!r}; choose one of {', '.join(PIXEL_RULES)}")
    image = np.linalg.inv(g_camera_image) @ points_camera
    front = image[2] > 0
    x, y, z = image[0, front], image[1, front], image[2, front]
    u = k[0, 0] * x / z + k[0, 1] * y / z + k[0, 2]
    v = k[1, 1] * y / z + k[1, 2]
    height, width = size
    col, row = np.rint(u), np.rint(v)
    inside = (col >= 0) & (col < width) & (row >= 0) & (row < height)
    col, row, u, v, z = col[inside].astype(np.int64), row[inside].astype(np.int64), u[inside], v[inside], z[inside]
    if visibility is not None:
        keep = visibility.keep(x[inside], y[inside], z, row, col, size, k[1, 1], k[1, 2])
        col, row, u, v, z = col[keep], row[keep], u[keep], v[keep], z[keep]
    flat = row * width + col
    nearest = np.full(height * width, np.inf)
    np.minimum.at(nearest, flat, z)
    if rule == "centre":
        offset = np.hypot(u - col, v - row)
        band = z <= nearest[flat] * (1 + FRONT_BAND)
        closest = np.full(height * width, np.inf)
        np.minimum.at(closest, flat[band], offset[band])
        pick = band & (offset == closest[flat])
        nearest = np.full(height * width, np.inf)
        np.minimum.at(nearest, flat[pick], z[pick])  # ties at equal offset: the nearer point
    nearest[np.isinf(nearest)] = 0.0
    return nearest.reshape(height, width).astype(np.float32)


def lidar_depth(cloud: LaserCloud, traverse: Traverse, i: int, source: str, extrinsics: dict[str, np.ndarray],
                k: np.ndarray, size: tuple[int, int], window_us: float = 1e7,
                g_camera_image: np.ndarray = G_CAMERA_IMAGE, rule: str = "nearest",
                visibility: Visibility | None = None, max_vantage_m: float | None = None) -> np.ndarray:
    """Ground-truth depth of frame i from the scans within +-window_us of its timestamp (and, with
    `max_vantage_m`, taken within that distance of the camera)."""
    t0 = int(traverse.timestamps[i])
    g_camera_p, _ = pose_source_transforms(source, extrinsics)
    origin = traverse.vehicle_poses(source, [t0])[0]
    camera = origin @ np.linalg.inv(g_camera_p)[:, 3]  # the camera centre in the pose-source world
    world = cloud.window(t0 - int(window_us), t0 + int(window_us), camera, max_vantage_m)
    return project_depth(g_camera_p @ np.linalg.inv(origin) @ world, k, size, g_camera_image, rule, visibility)
