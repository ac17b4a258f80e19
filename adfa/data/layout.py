"""The Oxford RobotCar folder layout of one traverse, read by `Traverse` and the laser reader, written by
`TraverseWriter` (the night town, the tests):

    <sensor>.timestamps     one "<unix_us> <chunk>" line per frame (stereo, lms_front)
    stereo/left/<ts>.png    images: RGB, or the stereo camera's raw GBRG Bayer mosaic
    gps/ins.csv             INS_COLUMNS: the INS pose in UTM north-east-down, metres and radians, at 50 Hz
    vo/vo.csv               VO_COLUMNS: relative vehicle poses of consecutive frames
    lms_front/<ts>.bin      laser scans: float64 (x, y, reflectance) triples
    traverse.json           optional: K, size and the night town's description of the traverse
    depth/<ts>.npy          optional: float32 depth in metres (camera z, 0 where unknown)
    semantic/<ts>.png       optional: uint8 class ids
"""

from __future__ import annotations

from itertools import repeat
from pathlib import Path

import cv2
import numpy as np

from adfa.core.fileio import atomic_path, write_bytes, write_json, write_text
from adfa.data.timestamps import write_timestamps
from adfa.geometry.robotcar_se3 import se3_to_xyzrpy
from adfa.geometry.utm import utm_to_latlon

# The traverses of a night-town folder (`adfa.town.profiles.TRAVERSES` describes each), and their day twins: a
# night traverse rendered again by day, named with DAY_TWIN_SUFFIX. The names are what a traverse name resolves
# against (`adfa.data.resolve`), so they live with the layout rather than with the renderer.
TOWN_TRAVERSES = ("day-train", "night-train", "day-test", "night-test", "day-ref", "night-query", "day-train-2",
                  "day-val", "night-val", "day-val-ref", "night-val-query")
DAY_TWIN_SUFFIX = "-by-day"
DAY_TWIN_NAMES = tuple(f"{name}{DAY_TWIN_SUFFIX}" for name in TOWN_TRAVERSES if name.startswith("night-"))

INS_COLUMNS = ("timestamp", "ins_status", "latitude", "longitude", "altitude", "northing", "easting", "down",
               "utm_zone", "velocity_north", "velocity_east", "velocity_down", "roll", "pitch", "yaw")
VO_COLUMNS = ("source_timestamp", "destination_timestamp", "x", "y", "z", "roll", "pitch", "yaw")
# The digits written per column: 0.1 mm, 1e-7 rad (INS) and 1e-9 rad (VO), about what the SDK's files carry.
INS_FORMATS = ("d", "s", ".9f", ".9f", ".4f", ".4f", ".4f", ".4f", "s", ".5f", ".5f", ".5f", ".7f", ".7f", ".7f")
VO_FORMATS = ("d", "d", ".7f", ".7f", ".7f", ".9f", ".9f", ".9f")
INS_STATUS = "INS_SOLUTION_GOOD"
INS_RATE_HZ = 50.0

CAMERA = "stereo/left"
INS_FILE = "gps/ins.csv"
VO_FILE = "vo/vo.csv"
INFO_FILE = "traverse.json"
DEPTH = "depth"
SEMANTIC = "semantic"
LASER = "lms_front"

# x <-> y, z -> -z: an east-north-up world to the INS's north-east-down one, and back (its own inverse).
ENU_NED = np.array([[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, -1, 0], [0, 0, 0, 1]], dtype=np.float64)

# Lossless and fast: Huffman coding only (LZ77 matching finds little in sensor noise), cheap adaptive filters.
PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY,
              cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FAST_FILTERS]


def timestamps_file(sensor: str) -> str:
    """The name of a sensor's timestamps file: "stereo" -> stereo.timestamps."""
    return f"{sensor}.timestamps"


def frame_file(root: Path, folder: str, stamp: int, suffix: str = ".png") -> Path:
    """The file of one frame or scan: <root>/<folder>/<stamp><suffix>."""
    return Path(root) / folder / f"{int(stamp)}{suffix}"


class TraverseWriter:
    """Writes the files of a traverse folder `root` (made if missing), each one atomically (`adfa.core.fileio`), so
    that a killed writer leaves only whole files; frames may be written in any order and from another thread."""

    def __init__(self, root: str | Path, camera: str = CAMERA):
        self.root = Path(root)
        self.camera = camera
        self.root.mkdir(parents=True, exist_ok=True)

    def image_path(self, stamp: int) -> Path:
        return frame_file(self.root, self.camera, stamp)

    def depth_path(self, stamp: int) -> Path:
        return frame_file(self.root, DEPTH, stamp, ".npy")

    def semantic_path(self, stamp: int) -> Path:
        return frame_file(self.root, SEMANTIC, stamp)

    def scan_path(self, stamp: int, sensor: str = LASER) -> Path:
        return frame_file(self.root, sensor, stamp, ".bin")

    def write_image(self, stamp: int, image: np.ndarray) -> None:
        """A uint8 HxWx3 RGB image, or an HxW raw Bayer mosaic, as PNG."""
        write_bytes(self.image_path(stamp), _png(cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if image.ndim == 3 else image))

    def write_depth(self, stamp: int, depth: np.ndarray) -> None:
        with atomic_path(self.depth_path(stamp)) as path:
            np.save(path, depth.astype(np.float32))

    def write_semantic(self, stamp: int, labels: np.ndarray) -> None:
        write_bytes(self.semantic_path(stamp), _png(labels))

    def write_scan(self, stamp: int, points: np.ndarray, sensor: str = LASER) -> None:
        """(N, 3) x, y, reflectance of one laser scan."""
        write_bytes(self.scan_path(stamp, sensor), np.ascontiguousarray(points, dtype=np.float64).tobytes())

    def write_timestamps(self, stamps, chunks=1, sensor: str = "stereo") -> None:
        """The sensor's timestamps file; `chunks`: one per stamp, or one for all."""
        write_timestamps(self.root / timestamps_file(sensor), stamps, np.broadcast_to(chunks, len(stamps)))

    def write_ins(self, stamps, ned, rpy, velocity=None, utm_zone: str = "30U") -> None:
        """gps/ins.csv: at each of `stamps` (us) the INS position `ned` (N, 3: UTM northing, easting, down in
        metres), attitude `rpy` (N, 3: roll, pitch, yaw in radians) and `velocity` (N, 3: m/s north, east,
        down; default 0); latitude, longitude and altitude follow from the position."""
        ned = np.asarray(ned, dtype=np.float64)
        velocity = np.zeros_like(ned) if velocity is None else np.asarray(velocity, dtype=np.float64)
        lat, lon = utm_to_latlon(ned[:, 0], ned[:, 1], int(utm_zone[:-1]), northern=utm_zone[-1].upper() >= "N")
        rows = zip(stamps, repeat(INS_STATUS), lat, lon, -ned[:, 2], ned[:, 0], ned[:, 1], ned[:, 2], repeat(utm_zone),
                   *velocity.T, *np.asarray(rpy, dtype=np.float64).T)
        write_text(self.root / INS_FILE, _csv(INS_COLUMNS, INS_FORMATS, rows))

    def write_vo(self, stamps, poses) -> None:
        """vo/vo.csv from the vehicle's poses (N, 4, 4) at the frames `stamps`: row k is the motion from frame k
        to k+1 (source = the later frame), as the SDK's interpolate_vo_poses chains them (abs_{k+1} = abs_k @
        SE3(row))."""
        rows = ((int(stamps[k + 1]), int(stamps[k]), *se3_to_xyzrpy(np.linalg.solve(poses[k], poses[k + 1])))
                for k in range(len(poses) - 1))
        write_text(self.root / VO_FILE, _csv(VO_COLUMNS, VO_FORMATS, rows))

    def write_info(self, info: dict) -> None:
        """traverse.json (`K` and `size` are read by `Traverse`)."""
        write_json(self.root / INFO_FILE, info)


def _csv(columns, formats, rows) -> str:
    lines = [",".join(columns), *(",".join(map(format, row, formats)) for row in rows)]
    return "\n".join(lines) + "\n"


def _png(image: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", image, PNG_PARAMS)
    if not ok:
        raise RuntimeError(f"PNG encoding failed for an image of shape {image.shape}")
    return buf.tobytes()
