"""The town's camera and frames: RobotCar stereo_wide_left intrinsics, vehicle/camera/INS poses, ENU vs NED.

Scene world: metres, x east, y north, z up (ENU), origin at `UTM_ORIGIN` in zone 30U.
Vehicle frame (RobotCar): x forward, y right, z down; the stereo camera sits at the vehicle origin, and
image axes (x right, y down, z forward) map to the vehicle frame by `G_CAMERA_IMAGE`.
INS world frame (RobotCar): north, east, down = UTM northing, easting, -altitude.
"""

from __future__ import annotations

import numpy as np

from adfa.data.layout import ENU_NED
from adfa.geometry.robotcar_se3 import G_CAMERA_IMAGE, INS_EXTRINSICS, build_se3_transform

# stereo_wide_left at 1280x960 and the paper's centre crop (cols 64:1216, rows 160:800).
FX, FY, CX, CY = 983.044006, 983.044006, 643.646973, 493.378998
CROP_X0, CROP_Y0, CROP_W, CROP_H = 64, 160, 1152, 640

CAMERA_HEIGHT = 1.45   # metres above the road (a roof-mounted RobotCar-like stereo rig)
UTM_ZONE = "30U"
UTM_ORIGIN = (5734500.0, 619400.0)  # (northing, easting) of the scene origin, central Oxford

T_VEHICLE_INS = build_se3_transform(INS_EXTRINSICS)


def intrinsics(size: tuple[int, int]) -> np.ndarray:
    """3x3 pixel intrinsics at (H, W): the centre crop of stereo_wide_left scaled by W/1152 and H/640.

    Pixel (i, j) has its centre at u=i, v=j (OpenCV convention).
    """
    h, w = size
    sx, sy = w / CROP_W, h / CROP_H
    return np.array([[FX * sx, 0, (CX - CROP_X0) * sx], [0, FY * sy, (CY - CROP_Y0) * sy], [0, 0, 1]])


def vehicle_rotation(yaw: float, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """3x3 rotation vehicle -> ENU for a heading `yaw` (radians from north towards east), pitch nose-up, roll."""
    from adfa.geometry.robotcar_se3 import euler_to_so3

    # In NED the vehicle attitude is Rz(yaw) Ry(pitch) Rx(roll); ENU differs by the axis swap.
    return ENU_NED[:3, :3].T @ euler_to_so3(roll, pitch, yaw)


def vehicle_pose(position, yaw: float, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """4x4 T_world_vehicle (ENU world)."""
    t = np.eye(4)
    t[:3, :3] = vehicle_rotation(yaw, pitch, roll)
    t[:3, 3] = position
    return t


def camera_from_vehicle(t_world_vehicle: np.ndarray) -> np.ndarray:
    """T_world_camera in image axes (x right, y down, z forward)."""
    return t_world_vehicle @ G_CAMERA_IMAGE


def vehicle_from_camera(t_world_camera: np.ndarray) -> np.ndarray:
    return t_world_camera @ np.linalg.inv(G_CAMERA_IMAGE)


def ins_pose_ned(t_world_vehicle: np.ndarray) -> np.ndarray:
    """T_nedworld_ins relative to the UTM origin: T_world_vehicle @ SE3(INS_EXTRINSICS), in NED axes."""
    return ENU_NED @ t_world_vehicle @ T_VEHICLE_INS
