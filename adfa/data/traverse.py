"""One traverse in the Oxford RobotCar layout (`adfa.data.layout`): a real RobotCar folder or a night-town
traverse.

Frames whose image is missing, truncated, not 8-bit, single-channel (raw Bayer) among colour ones or the
other way round (the first image's decides), or of another size than the traverse's (`traverse.json`'s, else the
first image's; with `resize_odd_frames` such images are resized to it on loading), or which lie outside the
INS coverage or in a gap between INS rows longer than `ins_tolerance_us`, are errors naming the file and line,
or, with `skip_bad`, left out and listed in `.skipped` (counted by kind in `.problems`). Under `skip_bad` every
image is also decoded on opening, so that an undecodable one is left out too rather than failing a later load.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd

from adfa.core.errors import UserError
from adfa.core.fileio import read_json
from adfa.core.paths import camera_models_dir
from adfa.data.bad_input import Problems
from adfa.data.camera_model import DEFAULT_INTRINSICS, MODEL_NAMES, camera_model_for, pinhole
from adfa.data.extrinsics import load_extrinsics
from adfa.data.images import (
    RAW_ROBOTCAR_SIZE,
    adjust_intrinsics,
    crop_and_resize,
    crop_box,
    demosaic,
    png_header,
    png_problem,
    read_png,
)
from adfa.data.ins import read_ins, read_vo
from adfa.data.layout import DEPTH, ENU_NED, INFO_FILE, INS_FILE, SEMANTIC, VO_FILE, frame_file, timestamps_file
from adfa.data.poses import POSE_TABLES, chain_vo, ins_poses, interpolate_poses
from adfa.data.timestamps import read_timestamps
from adfa.geometry.robotcar_se3 import G_CAMERA_IMAGE

DEFAULT_INS_TOLERANCE_US = 1_000_000  # RobotCar's INS runs at 50 Hz; a longer gap means lost coverage


def _traverse_info(path: Path) -> dict | None:
    """traverse.json (None where there is none), checked: a JSON object whose "size" is two positive integers
    (H, W) and "K" a 3x3 matrix of finite numbers, where given."""
    if not path.exists():
        return None
    info = read_json(path)
    if not isinstance(info, dict):
        raise UserError(f"{path}: not a JSON object")
    size = info.get("size")
    if size is not None and not (isinstance(size, list) and len(size) == 2
                                 and all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in size)):
        raise UserError(f"{path}: size must be two positive integers (H, W), got {size!r}")
    if "K" in info:
        try:
            k = np.array(info["K"], dtype=np.float64)
        except (TypeError, ValueError):
            k = np.empty(0)
        if k.shape != (3, 3) or not np.isfinite(k).all():
            raise UserError(f"{path}: K must be a 3x3 matrix of finite numbers, got {info['K']!r}")
    return info


class Traverse:
    """A traverse folder; frames are indexed 0..N-1 in timestamp order."""

    def __init__(self, path: str | Path, camera_models: str | Path | None = None, skip_bad: bool | None = None, *,
                 camera: str = "stereo/left", ins_tolerance_us: int = DEFAULT_INS_TOLERANCE_US,
                 resize_odd_frames: bool = False):
        self.path = Path(path)
        if not self.path.is_dir():
            raise UserError(f"{self.path}: traverse folder not found")
        self.name = self.path.name
        self.camera = camera
        self.skip_bad = skip_bad
        self.resize_odd_frames = resize_odd_frames
        self.bayer_pattern = "gbrg" if camera.startswith("stereo") else "rggb"
        self.camera_model = camera_model_for(camera_models or camera_models_dir(), camera)
        self.info = _traverse_info(self.path / INFO_FILE)
        self.problems = problems = Problems(skip_bad)
        sensor = camera.split("/")[0]
        stamps, chunks = read_timestamps(self.path / timestamps_file(sensor), problems)
        whole = np.ones(len(stamps), dtype=bool)
        paths = [self.image_path(stamp) for stamp in stamps]
        declared = tuple(self.info["size"]) if self.info and "size" in self.info else None
        first = next((png_header(p) for p in paths if png_problem(p) is None), None)  # (H, W, bits, single)
        self.image_size = declared or (first[:2] if first else None)
        self._single_channel = bool(first and first[3])  # raw Bayer (or grey) frames
        for i, (stamp, image) in enumerate(zip(stamps, paths, strict=True)):
            if problem := self._image_problem(image):
                problems.report(stamp, *problem)
                whole[i] = False
        stamps, chunks = stamps[whole], chunks[whole]
        ins_path = self.path / INS_FILE
        self._ins, self._ins_lines = read_ins(ins_path, problems) if ins_path.exists() else (None, None)
        if self._ins is not None:
            covered = self._ins_covered(stamps, ins_path, ins_tolerance_us, problems)
            stamps, chunks = stamps[covered], chunks[covered]
        if not len(stamps):
            raise UserError(f"{self.path}: no usable frames")
        self.timestamps = stamps
        self.chunks = chunks
        self.skipped = problems.items

    def __len__(self) -> int:
        return len(self.timestamps)

    def __repr__(self) -> str:
        return f"Traverse({str(self.path)!r}, {len(self)} frames)"

    # ---- frames and images ---------------------------------------------------------------------------

    def image_path(self, stamp: int) -> Path:
        return frame_file(self.path, self.camera, stamp)

    def index(self, stamps) -> np.ndarray:
        """Frame indices of the given timestamps; an unknown one is an error."""
        stamps = np.asarray(stamps, dtype=np.int64)
        found = np.searchsorted(self.timestamps, stamps)
        found = np.minimum(found, len(self.timestamps) - 1)
        missing = stamps[self.timestamps[found] != stamps]
        if len(missing):
            raise UserError(f"{self.path}: timestamp {missing[0]} is not a frame of this traverse "
                            f"({len(missing)} such)")
        return found

    def _image_problem(self, path: Path) -> tuple[str, str] | None:
        """(reason, kind) of what is wrong with the image at `path`, or None; decodes it under `skip_bad`."""
        if problem := png_problem(path):
            return f"{path}: {problem}", problem.split(" (")[0]
        height, width, bits, single = png_header(path)
        if (height, width) != self.image_size and not self.resize_odd_frames:
            return (f"{path}: {height}x{width} image; the traverse's images are "
                    f"{'x'.join(map(str, self.image_size))} (H x W; --resize-odd-frames resizes such frames)",
                    "of another size")
        if bits != 8:
            return f"{path}: {bits}-bit PNG; expected 8-bit", "of another bit depth"
        if single != self._single_channel:
            kinds = {True: "single-channel (raw Bayer)", False: "colour"}
            return (f"{path}: a {kinds[single]} PNG; the traverse's images are {kinds[self._single_channel]}",
                    "of another channel count")
        if self.skip_bad:
            try:
                self._read(path)
            except UserError as err:
                return str(err), "undecodable PNG"
        return None

    def _read(self, path: Path) -> np.ndarray:
        image = read_png(path)
        if image.dtype != np.uint8:
            raise UserError(f"{path}: {image.dtype} PNG; expected 8-bit")
        return image

    def load_image(self, i: int, size: tuple[int, int] | None = None, crop: str | None = None,
                   resize: str = "area") -> np.ndarray:
        """Frame i as uint8 HxWx3 RGB: demosaiced if Bayer, undistorted if a camera model was given, then
        cropped (`crop` preset of `images.CROPS`) and resized to `size` (H, W) with the `resize` filter."""
        path = self.image_path(self.timestamps[i])
        try:
            image = self._read(path)
        except UserError as err:  # suggests --skip-bad where the command has it and it was not given
            Problems(None if self.skip_bad else self.skip_bad).report(-1, str(err))
        if image.ndim == 2:
            image = demosaic(image, self.bayer_pattern)
        if image.shape[:2] != self.image_size:  # only with resize_odd_frames: checked on opening
            image = crop_and_resize(image, (0, image.shape[0], 0, image.shape[1]), self.image_size, resize)
        if self.camera_model is not None:
            image = self.camera_model.undistort(image)
        image = np.clip(image, 0, 255).astype(np.uint8)  # the SDK's astype(uint8) truncates the same way
        return crop_and_resize(image, crop_box(crop, *image.shape[:2], str(path)), size, resize)

    def depth(self, i: int, size: tuple[int, int] | None = None, crop: str | None = None) -> np.ndarray:
        """float32 HxW depth in metres (camera z, 0 where unknown) from depth/<ts>.npy, nearest-resized."""
        import cv2

        path = frame_file(self.path, DEPTH, self.timestamps[i], ".npy")
        try:
            depth = np.load(path, allow_pickle=False)
        except FileNotFoundError:
            raise UserError(f"{path}: depth file not found") from None
        except ValueError as err:
            raise UserError(f"{path}: not a depth array ({err})") from None
        if depth.ndim != 2:
            raise UserError(f"{path}: depth must be HxW, got shape {depth.shape}")
        top, bottom, left, right = crop_box(crop, *depth.shape, str(path))
        depth = depth[top:bottom, left:right].astype(np.float32)
        if size is not None and tuple(size) != depth.shape:
            depth = cv2.resize(depth, (size[1], size[0]), interpolation=cv2.INTER_NEAREST_EXACT)
        return depth

    def semantic(self, i: int, size: tuple[int, int] | None = None, crop: str | None = None) -> np.ndarray:
        """uint8 HxW class ids (adfa.town.classes; 255: none) from semantic/<ts>.png, cut to `crop` (a preset of
        `images.CROPS`) and nearest-resized, as `depth` is."""
        import cv2

        path = frame_file(self.path, SEMANTIC, self.timestamps[i])
        if not path.exists():
            raise UserError(f"{path}: semantic label file not found (the night town writes semantic/)")
        labels = read_png(path)
        if labels.ndim != 2 or labels.dtype != np.uint8:
            raise UserError(f"{path}: semantic labels must be an 8-bit single-channel PNG, got {labels.dtype} "
                            f"{labels.shape}")
        top, bottom, left, right = crop_box(crop, *labels.shape, str(path))
        labels = labels[top:bottom, left:right]
        if size is not None and tuple(size) != labels.shape:
            labels = cv2.resize(labels, (size[1], size[0]), interpolation=cv2.INTER_NEAREST_EXACT)
        return labels

    def intrinsics(self, size: tuple[int, int] | None = None, crop: str | None = None) -> np.ndarray:
        """3x3 float64 pixel intrinsics of `load_image(i, size, crop)`.

        From traverse.json where present, else the camera model's, else the SDK's values for this camera
        (scaled if the stored images are not 1280x960).
        """
        if self.info is not None and "K" in self.info:
            k = np.array(self.info["K"], dtype=np.float64)
        elif self.camera_model is not None:
            k = self.camera_model.K
        else:
            model = MODEL_NAMES.get(self.camera)
            if model not in DEFAULT_INTRINSICS:
                raise UserError(f"{self.path}: no intrinsics known for {self.camera}; pass --camera-models")
            k = pinhole(*DEFAULT_INTRINSICS[model])
            if self.image_size != RAW_ROBOTCAR_SIZE:
                k = adjust_intrinsics(k, (0, RAW_ROBOTCAR_SIZE[0], 0, RAW_ROBOTCAR_SIZE[1]), self.image_size)
        return adjust_intrinsics(k, crop_box(crop, *self.image_size, str(self.path)), size)

    # ---- GPS and poses -------------------------------------------------------------------------------

    @property
    def ins(self) -> pd.DataFrame:
        """The rows of gps/ins.csv (the 15 RobotCar columns)."""
        if self._ins is None:
            raise UserError(f"{self.path / INS_FILE}: file not found")
        return self._ins

    def _ins_covered(self, stamps, ins_path, tolerance_us, problems: Problems) -> np.ndarray:
        ins_stamps = self._ins["timestamp"].to_numpy()
        upper = np.searchsorted(ins_stamps, stamps, side="left")
        covered = np.ones(len(stamps), dtype=bool)
        for i, stamp in enumerate(stamps):
            if stamp < ins_stamps[0] or stamp > ins_stamps[-1]:
                problems.report(stamp, f"{ins_path}: frame {stamp} lies outside the INS coverage "
                                       f"{ins_stamps[0]}..{ins_stamps[-1]}", "outside the INS coverage")
                covered[i] = False
            elif ins_stamps[upper[i]] != stamp and ins_stamps[upper[i]] - ins_stamps[upper[i] - 1] > tolerance_us:
                gap = (ins_stamps[upper[i]] - ins_stamps[upper[i] - 1]) / 1e6
                problems.report(stamp, f"{ins_path}: line {self._ins_lines[upper[i]]}: frame {stamp} falls in a "
                                       f"{gap:.3f} s gap between INS rows (tolerance {tolerance_us / 1e6:g} s)",
                                "in an INS gap")
                covered[i] = False
        return covered

    def gps_positions(self) -> np.ndarray:
        """(N, 2) northing, easting in metres of every frame, interpolated linearly between INS rows."""
        ins_stamps = self.ins["timestamp"].to_numpy()
        return np.stack([np.interp(self.timestamps, ins_stamps, self.ins[c].to_numpy()) for c in
                         ("northing", "easting")], axis=1)

    def pose_table(self, source: str) -> tuple[np.ndarray, np.ndarray, Path]:
        """(timestamps, (M, 4, 4) poses, file) of a pose source as the SDK uses it: "ins" = INS poses in
        north-east-down (pose source frame: the INS), "vo" = vo.csv chained from its first row (pose source
        frame: the vehicle, i.e. the stereo camera)."""
        if source == "ins":
            return self.ins["timestamp"].to_numpy(), ins_poses(self.ins), self.path / INS_FILE
        if source == "vo":
            return (*self._vo_table, self.path / VO_FILE)
        raise UserError(f"unknown pose source {source!r}; choose one of {', '.join(POSE_TABLES)}")

    @cached_property
    def _vo_table(self) -> tuple[np.ndarray, np.ndarray]:
        frame, _ = read_vo(self.path / VO_FILE, Problems(self.skip_bad))
        return chain_vo(frame)

    def vehicle_poses(self, source: str = "ins", stamps=None) -> np.ndarray:
        """(N, 4, 4) poses of the pose source (see `pose_table`) at `stamps` (default: the frames)."""
        stamps = self.timestamps if stamps is None else np.asarray(stamps, dtype=np.int64)
        table_stamps, table, path = self.pose_table(source)
        outside = (stamps < table_stamps[0]) | (stamps > table_stamps[-1])
        if outside.any():
            raise UserError(f"{path}: {outside.sum()} requested times (first {stamps[outside][0]}) lie outside "
                            f"its coverage {table_stamps[0]}..{table_stamps[-1]}")
        return interpolate_poses(table_stamps, table, stamps)

    def poses(self, source: str = "ins", extrinsics: dict | None = None) -> np.ndarray:
        """(N, 4, 4) camera poses T_world_camera of the frames, camera axes x right, y down, z forward.

        "ins": world x east, y north, z up in UTM metres (the INS pose times inv(SE3(ins extrinsics)));
        "vo": world = the vehicle frame of the first VO row, from the chained vo.csv.
        """
        extrinsics = extrinsics or load_extrinsics()
        poses = self.vehicle_poses(source)
        if source == "ins":
            return ENU_NED @ poses @ np.linalg.inv(extrinsics["ins"]) @ G_CAMERA_IMAGE
        return poses @ G_CAMERA_IMAGE
