"""The RobotCar SDK's camera models: pinhole intrinsics plus an undistortion look-up table.

A models folder holds, per camera, `<model>.txt` (line 1 "fx fy cx cy", lines 2-5 the 4x4 G_camera_image)
and `<model>_distortion_lut.bin` (float64, shape [2, H*W]: the distorted x and y of every undistorted pixel,
row-major). Undistortion samples each channel bilinearly at those positions, as the SDK's
`map_coordinates(order=1)` does, with 0 outside the image.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from adfa.core.errors import UserError
from adfa.core.fileio import read_text

# stereo/left -> stereo_wide_left, stereo/centre -> stereo_narrow_left, stereo/right -> stereo_wide_right.
MODEL_NAMES = {"stereo/left": "stereo_wide_left", "stereo/centre": "stereo_narrow_left",
               "stereo/right": "stereo_wide_right"}

# (fx, fy, cx, cy) at 1280x960 from the SDK's models, used when no models folder is given.
DEFAULT_INTRINSICS = {
    "stereo_wide_left": (983.044006, 983.044006, 643.646973, 493.378998),
    "stereo_narrow_left": (964.828979, 964.828979, 643.788025, 484.407990),
}


def pinhole(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


class CameraModel:
    """Intrinsics, G_camera_image and (where its file exists) the undistortion table of one camera."""

    def __init__(self, models_dir: str | Path, model_name: str):
        models_dir = Path(models_dir)
        self.name = model_name
        path = models_dir / f"{model_name}.txt"
        lines = [line.split() for line in read_text(path, "camera model not found").splitlines() if line.strip()]
        try:
            fx, fy, cx, cy = (float(v) for v in lines[0])
            g = np.array([[float(v) for v in row] for row in lines[1:5]])
        except (ValueError, IndexError):
            raise UserError(f"{path}: expected 'fx fy cx cy' then a 4x4 G_camera_image") from None
        if g.shape != (4, 4):
            raise UserError(f"{path}: lines 2-5 must hold a 4x4 G_camera_image")
        self.K = pinhole(fx, fy, cx, cy)
        self.G_camera_image = g
        lut_path = models_dir / f"{model_name}_distortion_lut.bin"
        self._lut = None
        if lut_path.exists():
            lut = np.fromfile(lut_path, dtype=np.float64)
            if lut.size % 2:
                raise UserError(f"{lut_path}: odd number of float64 values; not a distortion table")
            self._lut = lut.reshape(2, -1).astype(np.float32)
            self._lut_path = lut_path

    @property
    def has_lut(self) -> bool:
        return self._lut is not None

    def undistort(self, image: np.ndarray) -> np.ndarray:
        """The undistorted image as float32 (same shape), sampled bilinearly through the look-up table."""
        if self._lut is None:
            return image.astype(np.float32)
        height, width = image.shape[:2]
        if self._lut.shape[1] != height * width:
            raise UserError(f"{self._lut_path}: table is for {self._lut.shape[1]} pixels, image has "
                            f"{height}x{width}")
        map_x = self._lut[0].reshape(height, width)
        map_y = self._lut[1].reshape(height, width)
        return cv2.remap(image.astype(np.float32), map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                         borderValue=0)


def camera_model_for(models_dir: str | Path | None, camera: str) -> CameraModel | None:
    """The model of `camera` ("stereo/left", ...) from `models_dir`, or None without a folder."""
    if models_dir is None:
        return None
    if camera not in MODEL_NAMES:
        raise UserError(f"no RobotCar camera model is known for {camera!r}")
    return CameraModel(models_dir, MODEL_NAMES[camera])
