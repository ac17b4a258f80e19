"""Pose tables of a traverse: INS and VO poses as SE3 matrices, and their interpolation.

Conventions are the RobotCar SDK's (`interpolate_poses.py`): an INS pose is
SE3(northing, easting, down, roll, pitch, yaw) with R = Rz(yaw) Ry(pitch) Rx(roll); VO rows are relative
poses chained from the first row's destination frame; between two poses the position is interpolated
linearly and the rotation by SLERP. Unlike the SDK, the interpolation fraction is a true fraction (the
SDK's GitHub issue #33) and the caller's timestamp list is never modified (its pull request #13).
"""

from __future__ import annotations

import numpy as np

POSE_TABLES = ("ins", "vo")   # a traverse's pose sources: gps/ins.csv, vo/vo.csv


def se3_matrices(xyzrpy: np.ndarray) -> np.ndarray:
    """(N, 4, 4) matrices of (N, 6) poses [x, y, z, roll, pitch, yaw]; vectorised `robotcar_se3.build_se3_transform`."""
    xyzrpy = np.asarray(xyzrpy, dtype=np.float64)
    roll, pitch, yaw = xyzrpy[:, 3], xyzrpy[:, 4], xyzrpy[:, 5]
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    out = np.zeros((len(xyzrpy), 4, 4))
    out[:, 0, 0] = cy * cp
    out[:, 0, 1] = cy * sp * sr - sy * cr
    out[:, 0, 2] = cy * sp * cr + sy * sr
    out[:, 1, 0] = sy * cp
    out[:, 1, 1] = sy * sp * sr + cy * cr
    out[:, 1, 2] = sy * sp * cr - cy * sr
    out[:, 2, 0] = -sp
    out[:, 2, 1] = cp * sr
    out[:, 2, 2] = cp * cr
    out[:, :3, 3] = xyzrpy[:, :3]
    out[:, 3, 3] = 1.0
    return out


def ins_poses(ins) -> np.ndarray:
    """(M, 4, 4) absolute INS poses in the north-east-down frame of the ins.csv rows (a DataFrame)."""
    return se3_matrices(ins[["northing", "easting", "down", "roll", "pitch", "yaw"]].to_numpy(np.float64))


def chain_vo(vo) -> tuple[np.ndarray, np.ndarray]:
    """(timestamps, (M+1, 4, 4) poses) from vo.csv rows: identity at the first destination, then
    pose(source_k) = pose(source_{k-1}) @ SE3(row_k), as the SDK's `interpolate_vo_poses` chains them."""
    relative = se3_matrices(vo[["x", "y", "z", "roll", "pitch", "yaw"]].to_numpy(np.float64))
    poses = np.empty((len(relative) + 1, 4, 4))
    poses[0] = np.eye(4)
    for k, rel in enumerate(relative):
        poses[k + 1] = poses[k] @ rel
    stamps = np.concatenate([vo["destination_timestamp"].to_numpy(np.int64)[:1],
                             vo["source_timestamp"].to_numpy(np.int64)])
    return stamps, poses


def matrix_to_quaternion(rotations: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (w, x, y, z), w >= 0, of (N, 3, 3) rotations: the top eigenvector of
    Bar-Itzhack's symmetric 4x4 matrix, which stays exact near 180-degree turns."""
    r = np.asarray(rotations, dtype=np.float64)
    k = np.empty((len(r), 4, 4))
    k[:, 0, 0] = r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2]
    k[:, 1, 1] = r[:, 0, 0] - r[:, 1, 1] - r[:, 2, 2]
    k[:, 2, 2] = r[:, 1, 1] - r[:, 0, 0] - r[:, 2, 2]
    k[:, 3, 3] = r[:, 2, 2] - r[:, 0, 0] - r[:, 1, 1]
    k[:, 0, 1] = k[:, 1, 0] = r[:, 2, 1] - r[:, 1, 2]
    k[:, 0, 2] = k[:, 2, 0] = r[:, 0, 2] - r[:, 2, 0]
    k[:, 0, 3] = k[:, 3, 0] = r[:, 1, 0] - r[:, 0, 1]
    k[:, 1, 2] = k[:, 2, 1] = r[:, 1, 0] + r[:, 0, 1]
    k[:, 1, 3] = k[:, 3, 1] = r[:, 2, 0] + r[:, 0, 2]
    k[:, 2, 3] = k[:, 3, 2] = r[:, 2, 1] + r[:, 1, 2]
    q = np.linalg.eigh(k)[1][:, :, -1]
    return q * np.where(q[:, :1] < 0, -1.0, 1.0)


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = (q[:, i] for i in range(4))
    out = np.empty((len(q), 3, 3))
    out[:, 0] = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=1)
    out[:, 1] = np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=1)
    out[:, 2] = np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1)
    return out


def slerp(q0: np.ndarray, q1: np.ndarray, fraction: np.ndarray) -> np.ndarray:
    """Row-wise spherical linear interpolation of unit quaternions (shortest arc)."""
    dot = np.sum(q0 * q1, axis=1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    dot = np.clip(np.abs(dot), -1.0, 1.0)
    theta = np.arccos(dot)
    small = theta < 1e-8
    sin_theta = np.where(small, 1.0, np.sin(theta))
    w0 = np.where(small, 1.0 - fraction, np.sin((1.0 - fraction) * theta) / sin_theta)
    w1 = np.where(small, fraction, np.sin(fraction * theta) / sin_theta)
    q = w0[:, None] * q0 + w1[:, None] * q1
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def interpolate_poses(pose_stamps: np.ndarray, poses: np.ndarray, stamps: np.ndarray) -> np.ndarray:
    """(N, 4, 4) poses at `stamps`, interpolated between the (M, 4, 4) `poses` at sorted `pose_stamps`.

    Every stamp must lie within [pose_stamps[0], pose_stamps[-1]]; callers check coverage first.
    """
    pose_stamps = np.asarray(pose_stamps, dtype=np.int64)
    stamps = np.asarray(stamps, dtype=np.int64)
    if len(stamps) and (stamps.min() < pose_stamps[0] or stamps.max() > pose_stamps[-1]):
        raise ValueError("requested timestamps outside the pose table")
    if len(pose_stamps) == 1:
        return np.repeat(poses[:1], len(stamps), axis=0)
    upper = np.clip(np.searchsorted(pose_stamps, stamps, side="left"), 1, len(pose_stamps) - 1)
    lower = upper - 1
    span = (pose_stamps[upper] - pose_stamps[lower]).astype(np.float64)
    fraction = (stamps - pose_stamps[lower]).astype(np.float64) / span
    quats = matrix_to_quaternion(poses[:, :3, :3])
    out = np.zeros((len(stamps), 4, 4))
    out[:, :3, :3] = quaternion_to_matrix(slerp(quats[lower], quats[upper], fraction))
    out[:, :3, 3] = (1 - fraction[:, None]) * poses[lower, :3, 3] + fraction[:, None] * poses[upper, :3, 3]
    out[:, 3, 3] = 1.0
    return out
