"""Push-broom laser ground truth, the RobotCar SDK's method (`build_pointcloud.py`, `project_laser_into_camera.py`).

A 2D scan `lms_front/<ts>.bin` holds float64 (x, y, reflectance) triples in the laser frame (z = 0). With a
pose source P (INS or VO) the SDK forms, for an image at time t0 and every scan time ti in [t0 - w, t0 + w],

    p_camera = G_camera_P  inv(P(t0)) P(ti)  G_P_laser  [x, y, 0, 1]

with G_P_laser = SE3(lms_front) for VO and inv(SE3(ins)) SE3(lms_front) for INS, G_camera_P = SE3(stereo)
for VO and SE3(stereo) SE3(ins) for INS, then projects through G_camera_image and the pinhole K, keeping
points in front of the camera. Each pixel keeps the nearest depth (camera z), or with rule "centre" the
front-surface point closest to the pixel centre (`project_depth`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from adfa.cli_tools import UserError
from adfa.data.bad_input import Problems
from adfa.data.poses import interpolate_poses
from adfa.data.timestamps import read_timestamps
from adfa.data.traverse import Traverse
from adfa.se3 import G_CAMERA_IMAGE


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

    def __init__(self, traverse: Traverse, source: str, extrinsics: dict[str, np.ndarray], sensor: str = "lms_front"):
        self.folder = traverse.path / sensor
        stamps, _ = read_timestamps(traverse.path / f"{sensor}.timestamps", Problems(traverse.skip_bad))
        table_stamps, table, _ = traverse.pose_table(source)
        stamps = stamps[(stamps >= table_stamps[0]) & (stamps <= table_stamps[-1])]
        if not len(stamps):
            raise UserError(f"{traverse.path / f'{sensor}.timestamps'}: no scan lies within the {source} poses")
        self.stamps = stamps
        _, g_p_laser = pose_source_transforms(source, extrinsics)
        self._scan_to_world = interpolate_poses(table_stamps, table, stamps) @ g_p_laser
        self._cache: dict[int, np.ndarray] = {}

    def _world_points(self, k: int) -> np.ndarray:
        """(4, N) homogeneous points of scan k in the pose-source world frame."""
        if k not in self._cache:
            scan = read_scan(self.folder / f"{self.stamps[k]}.bin")
            local = np.stack([scan[:, 0], scan[:, 1], np.zeros(len(scan)), np.ones(len(scan))])
            self._cache[k] = self._scan_to_world[k] @ local
        return self._cache[k]

    def window(self, start_us: int, end_us: int) -> np.ndarray:
        """(4, N) world points of the scans with start_us <= ts <= end_us; older cached scans are dropped."""
        first = np.searchsorted(self.stamps, start_us, side="left")
        last = np.searchsorted(self.stamps, end_us, side="right")
        for k in [k for k in self._cache if k < first]:
            del self._cache[k]
        parts = [self._world_points(k) for k in range(first, last)]
        return np.concatenate(parts, axis=1) if parts else np.zeros((4, 0))


# Pixel rules: "nearest" keeps the smallest z of the points in a pixel (the SDK/Monodepth2 rule: occluders win,
# but with many points per pixel it reports the pixel's near edge); "centre" keeps, among the points within
# FRONT_BAND of that smallest z (the front surface), the one that projects closest to the pixel centre.
PIXEL_RULES = ("nearest", "centre")
FRONT_BAND = 0.05


def project_depth(points_camera: np.ndarray, k: np.ndarray, size: tuple[int, int],
                  g_camera_image: np.ndarray = G_CAMERA_IMAGE, rule: str = "nearest") -> np.ndarray:
    """float32 (H, W) depth image (camera z, 0 where no point falls) of (4, N) points in the camera (vehicle)
    frame. Pixel (r, c) takes the points with round(v) = r, round(u) = c (pixel-centre convention) and
    reduces them by `rule` (see PIXEL_RULES)."""
    if rule not in PIXEL_RULES:
        raise UserError(f"unknown pixel rule {rule!r}; choose one of {', '.join(PIXEL_RULES)}")
    image = np.linalg.solve(g_camera_image, points_camera)
    front = image[2] > 0
    x, y, z = image[0, front], image[1, front], image[2, front]
    u = k[0, 0] * x / z + k[0, 1] * y / z + k[0, 2]
    v = k[1, 1] * y / z + k[1, 2]
    height, width = size
    col, row = np.rint(u), np.rint(v)
    inside = (col >= 0) & (col < width) & (row >= 0) & (row < height)
    flat = row[inside].astype(np.int64) * width + col[inside].astype(np.int64)
    z = z[inside]
    nearest = np.full(height * width, np.inf)
    np.minimum.at(nearest, flat, z)
    if rule == "centre":
        offset = np.hypot(u[inside] - col[inside], v[inside] - row[inside])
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
                g_camera_image: np.ndarray = G_CAMERA_IMAGE, rule: str = "nearest") -> np.ndarray:
    """Ground-truth depth of frame i from the scans within +-window_us of its timestamp."""
    t0 = int(traverse.timestamps[i])
    g_camera_p, _ = pose_source_transforms(source, extrinsics)
    origin = traverse.vehicle_poses(source, [t0])[0]
    world = cloud.window(t0 - int(window_us), t0 + int(window_us))
    return project_depth(g_camera_p @ np.linalg.solve(origin, world), k, size, g_camera_image, rule)
