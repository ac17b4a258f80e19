"""Rigid transforms in the Oxford RobotCar SDK's conventions, and the RobotCar extrinsics.

A pose is [x, y, z, roll, pitch, yaw] (metres, radians); its matrix is T = [R t; 0 1] with
R = Rz(yaw) Ry(pitch) Rx(roll) (the SDK's `build_se3_transform`). The vehicle frame is x forward,
y right, z down; the INS world frame is north, east, down (UTM northing, easting, -altitude).
"""

from __future__ import annotations

import numpy as np

# Extrinsics relative to the vehicle origin (the stereo camera), from the SDK's extrinsics/ folder.
STEREO_EXTRINSICS = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
LMS_FRONT_EXTRINSICS = (1.7589, 0.2268, 1.0411, -0.0437, -1.4572, 0.0356)
INS_EXTRINSICS = (-1.7132, 0.1181, 1.1948, -0.0125, 0.0400, 0.0050)

# G_camera_image of stereo_wide_left: maps image axes (x right, y down, z forward) to camera axes.
G_CAMERA_IMAGE = np.array([[0, 0, 1, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=np.float64)


def euler_to_so3(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def so3_to_euler(rotation: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) with R = Rz(yaw) Ry(pitch) Rx(roll); pitch in [-pi/2, pi/2]."""
    r = np.asarray(rotation, dtype=np.float64)
    yaw = np.arctan2(r[1, 0], r[0, 0])
    pitch = np.arctan2(-r[2, 0], np.hypot(r[0, 0], r[1, 0]))
    roll = np.arctan2(r[2, 1], r[2, 2])
    return float(roll), float(pitch), float(yaw)


def build_se3_transform(xyzrpy) -> np.ndarray:
    """4x4 matrix of a pose [x, y, z, roll, pitch, yaw]."""
    x, y, z, roll, pitch, yaw = (float(v) for v in xyzrpy)
    t = np.eye(4)
    t[:3, :3] = euler_to_so3(roll, pitch, yaw)
    t[:3, 3] = (x, y, z)
    return t


def se3_to_xyzrpy(transform: np.ndarray) -> np.ndarray:
    """Inverse of `build_se3_transform`."""
    return np.array([*transform[:3, 3], *so3_to_euler(transform[:3, :3])])
