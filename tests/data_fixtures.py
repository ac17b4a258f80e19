"""Format-faithful RobotCar traverses written by the tests themselves (no tests in this module).

`write_traverse` drives a vehicle along an analytic path (a slow left curve, optional stop) and writes
stereo.timestamps, stereo/left PNGs (RGB or GBRG Bayer), gps/ins.csv with the 15 columns at 50 Hz,
vo/vo.csv, traverse.json and, with a `BoxScene`, exact depth/<ts>.npy rendered by ray casting.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from adfa.data.layout import ENU_NED, INS_RATE_HZ, TraverseWriter
from adfa.geometry.robotcar_se3 import G_CAMERA_IMAGE, INS_EXTRINSICS, build_se3_transform, euler_to_so3, se3_to_xyzrpy

T0 = 1418757354000000
UTM = (5734500.0, 619400.0)
HEIGHT = 1.45


class Path2D:
    """Vehicle motion: speed (m/s) with an optional stop, heading turning at `turn` rad/s from north."""

    def __init__(self, speed=8.0, turn=0.04, stop=None):
        self.speed, self.turn, self.stop = speed, turn, stop

    def _distance(self, t):
        t = np.asarray(t, dtype=np.float64)
        if self.stop is None:
            return self.speed * t
        start, end = self.stop
        return self.speed * (np.minimum(t, start) + np.maximum(t - end, 0))

    def vehicle_pose(self, stamp_us):
        """T_world_vehicle in ENU (vehicle x forward, y right, z down)."""
        s = float(self._distance((stamp_us - T0) / 1e6))
        # Heading is a function of distance so a stop keeps the heading: yaw = turn / speed * s.
        k = self.turn / self.speed
        yaw = -k * s  # negative yaw = turning towards the west (left)
        if abs(k) < 1e-12:
            north, east = s, 0.0
        else:
            north, east = np.sin(k * s) / k, (np.cos(k * s) - 1) / k
        pose = np.eye(4)
        pose[:3, :3] = ENU_NED[:3, :3].T @ euler_to_so3(0.0, 0.0, yaw)
        pose[:3, 3] = (east, north, HEIGHT)
        return pose

    def camera_pose(self, stamp_us):
        return self.vehicle_pose(stamp_us) @ G_CAMERA_IMAGE


class BoxScene:
    """Axis-aligned boxes in the ENU world: the road, two facades and a pillar; exact ray casting.

    `mover`: an optional box (x0, y0, z0, x1, y1, z1) moving north at `mover_speed` m/s from time T0, present
    only in casts given a `timestamp_us` (the town's Scene.raycast convention for moving solids).
    """

    def __init__(self, path: Path2D, stamps, boxes=None, mover=None, mover_speed=0.0):
        self.mover, self.mover_speed = mover, mover_speed
        self.path = path
        self.timestamps = np.asarray(stamps, dtype=np.int64)
        self.boxes = np.array(boxes if boxes is not None else [
            [-60, -20, -1, 60, 120, 0],      # road
            [-60, -20, 0, -7, 120, 12],      # west facade
            [7, -20, 0, 60, 120, 9],         # east facade
            [2.5, 30, 0, 3.1, 30.6, 5],      # pillar
        ], dtype=np.float64)

    def camera_pose(self, stamp_us):
        return self.path.camera_pose(stamp_us)

    def moving_solids(self, stamp_us):
        if self.mover is None:
            return []
        shift = np.array([0, self.mover_speed * (stamp_us - T0) / 1e6, 0] * 2)
        return [np.asarray(self.mover, dtype=np.float64) + shift]

    def raycast(self, origins, dirs, timestamp_us=None, max_distance=np.inf):
        origins, dirs = np.asarray(origins, float), np.asarray(dirs, float)
        boxes = self.boxes if timestamp_us is None else np.vstack([self.boxes, *self.moving_solids(timestamp_us)])
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / dirs
            t1 = (boxes[None, :, :3] - origins[:, None]) * inv[:, None]
            t2 = (boxes[None, :, 3:] - origins[:, None]) * inv[:, None]
        # fmax/fmin skip the NaN of a ray lying in a slab's plane
        near = np.fmax.reduce(np.fmin(t1, t2), axis=2)
        far = np.fmin.reduce(np.fmax(t1, t2), axis=2)
        hit = (far >= near) & (far > 1e-9)
        t = np.where(hit, np.where(near > 1e-9, near, far), np.inf)
        dist = t.min(axis=1) * np.linalg.norm(dirs, axis=1)
        return np.where(dist <= max_distance, dist, np.inf)

    def depth(self, stamp_us, k, size):
        h, w = size
        v, u = np.mgrid[0:h, 0:w].astype(np.float64)
        rays = np.linalg.solve(k, np.stack([u.ravel(), v.ravel(), np.ones(h * w)]))  # camera axes, z = 1
        pose = self.camera_pose(stamp_us)
        dirs = (pose[:3, :3] @ rays).T
        dist = self.raycast(np.repeat(pose[None, :3, 3], h * w, axis=0), dirs / np.linalg.norm(dirs, axis=1)[:, None],
                            timestamp_us=stamp_us)
        z = dist / np.linalg.norm(rays, axis=0)
        return np.where(np.isfinite(z), z, 0).reshape(h, w).astype(np.float32)


def k_matrix(size):
    h, w = size
    return np.array([[0.8 * w, 0, (w - 1) / 2], [0, 0.8 * w, (h - 1) / 2], [0, 0, 1.0]])


def frame_colour(i):
    """A known, distinct RGB colour per frame."""
    return np.array([(40 * i + 30) % 256, (70 * i + 90) % 256, (110 * i + 150) % 256], dtype=np.uint8)


def bayer_gbrg(rgb):
    """The GBRG mosaic of an RGB image: row 0 G B G B..., row 1 R G R G..."""
    raw = np.empty(rgb.shape[:2], dtype=np.uint8)
    raw[0::2, 0::2] = rgb[0::2, 0::2, 1]
    raw[0::2, 1::2] = rgb[0::2, 1::2, 2]
    raw[1::2, 0::2] = rgb[1::2, 0::2, 0]
    raw[1::2, 1::2] = rgb[1::2, 1::2, 1]
    return raw


def ins_track(path: Path2D, start_us, end_us):
    """(stamps, ned, rpy) of the INS along `path` at 50 Hz: UTM north-east-down metres, radians."""
    stamps = np.arange(start_us, end_us + 1, int(1e6 / INS_RATE_HZ), dtype=np.int64)
    xyzrpy = np.array([se3_to_xyzrpy(ENU_NED @ path.vehicle_pose(s) @ build_se3_transform(INS_EXTRINSICS))
                       for s in stamps])
    return stamps, xyzrpy[:, :3] + [UTM[0], UTM[1], 0.0], xyzrpy[:, 3:]


def write_traverse(root: Path, n=12, size=(24, 32), fps=10, path: Path2D | None = None, bayer=False,
                   scene_boxes=False, traverse_json=True, vo=True):
    """Write a traverse folder; returns (folder, timestamps, path, scene or None)."""
    path = path or Path2D()
    stamps = T0 + np.arange(n, dtype=np.int64) * int(1e6 / fps)
    writer = TraverseWriter(root)
    writer.write_timestamps(stamps, 1 + np.arange(n) // 5)
    for i, stamp in enumerate(stamps):
        rgb = np.broadcast_to(frame_colour(i), (*size, 3)).copy()
        rgb[: size[0] // 2, : size[1] // 2] = 255 - frame_colour(i)  # a second colour in one quadrant
        writer.write_image(stamp, bayer_gbrg(rgb) if bayer else rgb)
    writer.write_ins(*ins_track(path, int(stamps[0]) - 100_000, int(stamps[-1]) + 100_000))
    if vo:
        writer.write_vo(stamps, [path.vehicle_pose(s) for s in stamps])
    k = k_matrix(size)
    if traverse_json:
        writer.write_info({"K": k.tolist(), "size": list(size)})
    scene = None
    if scene_boxes:
        scene = BoxScene(path, stamps)
        for stamp in stamps:
            writer.write_depth(stamp, scene.depth(stamp, k, size))
    return root, stamps, path, scene
