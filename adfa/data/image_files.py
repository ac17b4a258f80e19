"""Plain image files (.png, .jpg): a folder's listing, a whole-file check, and reading one as RGB at a network's
input size.

The check (`image_problem`) reads the header and the end of a file before anything decodes it: a JPEG must
reach its end-of-image marker after its scan, a PNG its IEND chunk (a cut file would otherwise decode with a
grey or black remainder and only libjpeg's unnamed "Premature end of JPEG file" on stderr), and neither may
claim more than `adfa.data.images.MAX_PIXELS` pixels.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from adfa.core.errors import UserError
from adfa.data.bad_input import Problems
from adfa.data.images import PNG_SIGNATURE, crop_and_resize, crop_box, png_header, png_problem, size_problem

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
JPEG_SOI, JPEG_EOI, JPEG_SOS = b"\xff\xd8", b"\xff\xd9", 0xDA
JPEG_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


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


def _jpeg_problem(data: bytes) -> tuple[tuple[int, int] | None, str | None]:
    """((H, W) of the frame header, None) of a JPEG's bytes that reach their end-of-image marker after the
    first scan, else (None, the problem)."""
    size, at = None, 2
    while at + 4 <= len(data):
        if data[at] != 0xFF:
            return None, f"corrupt JPEG (no marker at byte {at})"
        marker = data[at + 1]
        if marker == 0xFF:   # fill byte
            at += 1
            continue
        if marker in JPEG_SOF and at + 9 <= len(data):
            size = (int.from_bytes(data[at + 5:at + 7], "big"), int.from_bytes(data[at + 7:at + 9], "big"))
        if marker == JPEG_SOS:
            if size is None:
                return None, "corrupt JPEG (a scan before any frame header)"
            if data.rfind(JPEG_EOI) < at:
                return None, f"truncated JPEG (no end-of-image marker in its {len(data)} bytes)"
            return size, None
        at += 2 + int.from_bytes(data[at + 2:at + 4], "big")
    return None, f"truncated JPEG (ends in its header, after {len(data)} bytes)"


def _png_size(path: Path) -> tuple[tuple[int, int] | None, str | None]:

    problem = png_problem(path)
    return (None, problem) if problem else (png_header(path)[:2], None)


def image_problem(path: Path) -> str | None:
    """What is wrong with the image file at `path` (truncated, corrupt, absurdly large, not JPEG or PNG), or
    None; reads the file, decodes nothing."""

    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        return "image listed but missing"
    except OSError as err:   # a folder of the image's name, no permission
        return f"unreadable image ({err.strerror})"
    if data.startswith(PNG_SIGNATURE):
        size, problem = _png_size(path)
        if problem:
            return problem
    elif data.startswith(JPEG_SOI):
        size, problem = _jpeg_problem(data)
        if problem:
            return problem
    else:
        return "not a readable image (neither JPEG nor PNG)"
    return size_problem(*size)




def usable_images(paths: list[Path], problems: Problems, wanted: int | None = None,
                  where: list[str] | None = None) -> list[int]:
    """The indices of `paths` whose files pass `image_problem`, in order (the first `wanted` of them); each other
    file is reported to `problems` (an error naming it after `where[i]`, e.g. the list line that names it, or
    skipped and counted under --skip-bad)."""
    keep: list[int] = []
    for i, path in enumerate(paths):
        if wanted is not None and len(keep) == wanted:
            break
        if problem := image_problem(path):
            problems.report(-1, f"{where[i] if where else ''}{path}: {problem}", problem.split(" (")[0])
        else:
            keep.append(i)
    return keep


def read_image(path: Path, size: tuple[int, int] | None, resize: str = "area",
               crop: str | None = None) -> tuple[np.ndarray, tuple[int, int]]:
    """An image file as RGB uint8 cut to `crop` (a preset of `adfa.data.images.CROPS`) and resized to `size` the
    way `Traverse.load_image` does it (with the `resize` filter of `adfa.data.images.crop_and_resize`), and the
    size (H, W) of what it shows: the crop at the file's resolution."""
    import cv2


    if problem := image_problem(path):
        raise UserError(f"{path}: {problem}")
    try:
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    except cv2.error as err:
        raise UserError(f"{path}: not a readable image ({str(err).strip().splitlines()[-1]})") from None
    if bgr is None:
        raise UserError(f"{path}: not a readable image")
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    top, bottom, left, right = box = crop_box(crop, *rgb.shape[:2], str(path))
    return crop_and_resize(rgb, box, size, resize), (bottom - top, right - left)
