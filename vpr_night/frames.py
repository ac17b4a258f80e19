"""The frames a place-recognition command works on: a traverse or an image folder with a GPS table,
GPS-sampled, with positions and images (VPR-dataset folders: `vpr_night.vpr_folder`; traverse names and the
day / night aliases: `adfa.data.resolve`).
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from adfa.core.errors import UserError
from adfa.data.bad_input import Problems


@dataclasses.dataclass
class Frames:
    """N frames: timestamps (us), positions (N, 2: UTM northing, easting, metres; None for unlabelled frames,
    `--no-labels`), and an image loader `load(i, (H, W) or None for the stored size, crop preset or None) -> uint8
    HxWx3` for frame i of this set. `source` says where they come from; `zone` is the UTM zone of the positions
    ("30U") and `images` the frames' image files, where known; `problems` what the traverse left out under
    --skip-bad."""

    name: str
    source: str
    timestamps: np.ndarray
    positions: np.ndarray | None
    load: Callable[..., np.ndarray]
    digest: Callable[[], str]
    zone: str | None = None
    images: list[str] | None = None
    problems: Problems | None = None

    def __post_init__(self):
        if len(self.timestamps) == 0:
            raise UserError(f"{self.source}: no frames to describe (empty traverse or nothing left after sampling)")
        if self.positions is None:
            return
        if self.positions.shape != (len(self.timestamps), 2):
            raise UserError(f"{self.source}: {len(self.timestamps)} frames but positions of shape "
                            f"{self.positions.shape}")
        bad = ~np.isfinite(self.positions).all(axis=1)
        if bad.any():
            raise UserError(f"{self.source}: {bad.sum()} frame(s) without a GPS position, first at timestamp "
                            f"{self.timestamps[bad.argmax()]}")

    def __len__(self) -> int:
        return len(self.timestamps)

    @property
    def labelled(self) -> bool:
        """Whether the frames have GPS positions (recall can be measured)."""
        return self.positions is not None

    def batches(self, size: tuple[int, int], batch_size: int, start: int = 0,
                crop: str | None = None) -> Iterator[np.ndarray]:
        """float32 (B, 3, H, W) in [0, 1] from frame `start` on, each cut to `crop` (adfa.data.images.CROPS)."""
        for first in range(start, len(self), batch_size):
            stack = np.stack([self.load(i, size, crop) for i in range(first, min(first + batch_size, len(self)))])
            yield stack.transpose(0, 3, 1, 2).astype(np.float32) / 255.0


def files_digest(paths, *extra: str) -> str:
    """Content hash of image files (and of any `extra` strings the images depend on)."""
    h = hashlib.blake2b(digest_size=16)
    for text in extra:
        h.update(text.encode())
    for path in paths:
        h.update(Path(path).read_bytes())
    return h.hexdigest()


def traverse_frames(folder: str | Path, spacing_m: float = 2.0, first_n: int | None = None,
                    skip_bad: bool = False, camera_models: str | Path | None = None,
                    resize_odd_frames: bool = False) -> Frames:
    """Frames of a RobotCar-layout traverse, sampled about every `spacing_m` metres (of the first N)."""
    from adfa.core.paths import camera_models_dir
    from adfa.data import Traverse, sample_by_distance

    camera_models = camera_models or camera_models_dir()
    traverse = Traverse(folder, camera_models=camera_models, skip_bad=skip_bad, resize_odd_frames=resize_odd_frames)
    positions = traverse.gps_positions()
    keep = sample_by_distance(positions, spacing_m=spacing_m, first_n=first_n)
    stamps = traverse.timestamps[keep]

    paths = [traverse.image_path(stamp) for stamp in stamps]

    def load(i: int, size: tuple[int, int] | None, crop: str | None = None) -> np.ndarray:
        return traverse.load_image(int(keep[i]), size=size, crop=crop)

    return Frames(traverse.name, str(traverse.path), stamps, positions[keep], load,
                  lambda: files_digest(paths, str(camera_models)), zone=traverse_zone(traverse),
                  images=[str(p.relative_to(traverse.path)) for p in paths], problems=traverse.problems)


def traverse_zone(traverse) -> str:
    """The one UTM zone ("30U") of a traverse's INS rows, strictly parsed (`adfa.geometry.utm.parse_zone`); rows in
    several zones are refused, naming the file and two of them."""
    from adfa.data.layout import INS_FILE
    from adfa.geometry.utm import zone_label

    path = traverse.path / INS_FILE
    labels = list(dict.fromkeys(zone_label(text, str(path)) for text in traverse.ins["utm_zone"].unique()))
    if len(labels) > 1:
        raise UserError(f"{path}: rows in several UTM zones ({labels[0]}, {labels[1]}); positions of one "
                        "traverse must share a zone")
    return labels[0]


def image_folder_frames(images: str | Path, gps: str | Path, spacing_m: float = 2.0,
                        first_n: int | None = None, skip_bad: bool = False) -> Frames:
    """Frames of a plain image folder with a GPS table (`adfa.data.gps_table`), sampled like a traverse; a
    truncated, corrupt or absurdly large image is an error naming it, or left out when `skip_bad`."""
    from adfa.data import sample_by_distance
    from adfa.data.gps_table import read_gps_table
    from adfa.data.image_files import read_image, usable_images

    table = read_gps_table(images, gps)
    problems = Problems(skip_bad)
    usable = np.array(usable_images(table.paths, problems, first_n), dtype=np.int64)
    if not len(usable):
        raise UserError(f"{table.folder}: no usable images ({len(table)} skipped)")
    positions = table.positions()
    keep = usable[sample_by_distance(positions[usable], spacing_m=spacing_m)]
    paths = [table.paths[k] for k in keep]
    number, band = table.zone

    def load(i: int, size: tuple[int, int] | None, crop: str | None = None) -> np.ndarray:
        return read_image(paths[i], size, crop=crop)[0]

    return Frames(table.folder.name, str(table.folder), table.timestamps[keep], positions[keep], load,
                  lambda: files_digest(paths), zone=f"{number}{band}",
                  images=[str(p.relative_to(table.folder)) for p in paths], problems=problems)


def reference_images(source: str | Path, refs) -> Callable[[int, tuple[int, int] | None], np.ndarray]:
    """`load(i, (H, W) or None) -> uint8 HxWx3` for reference i of an index: frames.csv's `refs` of the
    descriptors made from `source` (index.json's `traverse`): a RobotCar-layout traverse's frame of that timestamp
    (demosaiced), else the image file frames.csv names below `source` (a VPR or image folder)."""
    from adfa.data import Traverse
    from adfa.data.image_files import read_image
    from adfa.data.layout import timestamps_file

    source = Path(source)
    if (source / timestamps_file("stereo")).is_file():
        traverse = Traverse(source)
        return lambda i, size: traverse.load_image(int(traverse.index([refs["timestamp"].iloc[i]])[0]), size=size)
    if "image" not in refs:
        raise UserError(f"{source}: the index's frames.csv names no image files; rerun `vpr-night index`")
    return lambda i, size: read_image(source / refs["image"].iloc[i], size)[0]
