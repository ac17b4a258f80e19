"""Sensor extrinsics: the SDK's `extrinsics/<sensor>.txt` files, or the RobotCar values in `adfa.geometry.robotcar_se3`.

Each file's first line is "x y z roll pitch yaw", the sensor's pose in the vehicle (stereo camera) frame.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from adfa.core.errors import UserError
from adfa.core.fileio import read_text
from adfa.geometry.robotcar_se3 import INS_EXTRINSICS, LMS_FRONT_EXTRINSICS, STEREO_EXTRINSICS, build_se3_transform

DEFAULTS = {"stereo": STEREO_EXTRINSICS, "lms_front": LMS_FRONT_EXTRINSICS, "ins": INS_EXTRINSICS}


def load_extrinsics(folder: str | Path | None = None) -> dict[str, np.ndarray]:
    """4x4 SE3 of each sensor in `DEFAULTS`, read from `folder/<sensor>.txt` when a folder is given."""
    if folder is None:
        return {name: build_se3_transform(values) for name, values in DEFAULTS.items()}
    out = {}
    for name in DEFAULTS:
        path = Path(folder) / f"{name}.txt"
        first = read_text(path, "extrinsics file not found").splitlines()[:1]
        try:
            values = [float(v) for v in first[0].split()] if first else []
        except ValueError:
            values = []
        if len(values) != 6:
            raise UserError(f"{path}: line 1: expected 6 numbers 'x y z roll pitch yaw'")
        out[name] = build_se3_transform(values)
    return out
