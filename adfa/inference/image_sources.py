"""What `adfa predict` reads: a folder of images (with or without a GPS table) or a traverse, as output names
and a loader giving each image at the predictor's input size with its output size."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

from adfa.data.bad_input import FrameOptions, Problems


@dataclasses.dataclass
class ImageSource:
    """`stems` (output names), `load(i)` -> (image at the input size, output size (H, W)), `name` (the manifest's
    source) and, for a traverse, its `problems`."""

    stems: list[str]
    load: Callable[[int], tuple[Any, tuple[int, int]]]
    name: str
    problems: Problems | None = None


def image_folder(images: str, gps: str | None) -> tuple[list[Path], list[str]]:
    """(image files, output names) of an image folder: every image by name, or with a GPS table its images in
    frame order, named by timestamp where the table has them."""
    from adfa.data.gps_table import read_gps_table
    from adfa.data.image_files import list_images

    if gps is None:
        paths = list_images(images)
        return paths, [path.stem for path in paths]
    table = read_gps_table(images, gps)
    stems = [str(t) for t in table.timestamps] if table.has_timestamps else [path.stem for path in table.paths]
    return table.paths, stems


def folder_loader(predictor: Any, images: str, gps: str | None) -> ImageSource:
    """The images of a folder, read at the predictor's size, resize filter and crop."""
    from adfa.data.image_files import read_image
    from adfa.inference.predict import input_crop, input_resize

    paths, stems = image_folder(images, gps)
    size, resize, crop = tuple(predictor.input_size), input_resize(predictor), input_crop(predictor)
    return ImageSource(stems, lambda i: read_image(paths[i], size, resize, crop), str(Path(images).resolve()))


def traverse_loader(predictor: Any, traverse: str, profile: str, frames: FrameOptions) -> ImageSource:
    """The frames of a traverse (named by timestamp), cut to the predictor's crop at its size and resize filter."""
    from adfa.data.images import crop_box
    from adfa.inference.predict import input_crop, input_resize, open_traverse

    size, resize, crop = tuple(predictor.input_size), input_resize(predictor), input_crop(predictor)
    opened = open_traverse(traverse, profile, **frames.keywords())
    top, bottom, left, right = crop_box(crop, *opened.image_size, str(opened.path))

    def load(i: int):
        return opened.load_image(i, size=size, crop=crop, resize=resize), (bottom - top, right - left)

    return ImageSource([str(int(t)) for t in opened.timestamps], load, str(getattr(opened, "path", traverse)),
                       opened.problems)
