"""Plain image files (.png, .jpg): a folder's listing and reading one as RGB at a network's input size."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from adfa.cli_tools import UserError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


def list_images(images_dir: str | os.PathLike) -> list[Path]:
    """The image files of a folder, sorted by name; hidden files (a killed writer's temporaries) left out."""
    images_dir = Path(images_dir)
    if not images_dir.is_dir():
        raise UserError(f"{images_dir}: not a folder")
    found = sorted(p for p in images_dir.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and not p.name.startswith(".")
                   and p.is_file())
    if not found:
        raise UserError(f"{images_dir}: no images ({', '.join(IMAGE_SUFFIXES)})")
    return found


def read_image(path: Path, size: tuple[int, int] | None, resize: str = "area",
               crop: str | None = None) -> tuple[np.ndarray, tuple[int, int]]:
    """An image file as RGB uint8 cut to `crop` (a preset of `adfa.data.images.CROPS`) and resized to `size` the
    way `Traverse.load_image` does it (with the `resize` filter of `adfa.data.images.crop_and_resize`), and the
    size (H, W) of what it shows: the crop at the file's resolution."""
    import cv2

    from adfa.data.images import crop_and_resize, crop_box

    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise UserError(f"{path}: not a readable image")
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    top, bottom, left, right = box = crop_box(crop, *rgb.shape[:2], str(path))
    return crop_and_resize(rgb, box, size, resize), (bottom - top, right - left)
