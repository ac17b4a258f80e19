"""Reading RobotCar images: PNG checks, Bayer demosaicing, crop presets and resizing.

Demosaicing follows the SDK (`image.py`: `demosaicing_CFA_Bayer_bilinear`, then `astype(uint8)`): stereo
cameras are GBRG, mono cameras RGGB. Pixel coordinates put the centre of pixel (0, 0) at (0, 0), the OpenCV
convention, so a crop shifts the principal point by the crop offset and a resize by factor s maps a
coordinate c to (c + 0.5) * s - 0.5.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from adfa.core.errors import UserError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"

# The one definition of the crops: (top, bottom, left, right) pixel rows/columns of RobotCar's full stereo frame
# (RAW_ROBOTCAR_SIZE), taken in proportion from a full frame of another resolution:
# "centre" is the RNW / ADFA-GT 1152x640 centre crop (rows 160:800, columns 64:1216);
# "hood" drops the car bonnet at the bottom and keeps the 2:1 aspect of the paper's 256x512 input
# (rows 160:800, all columns; the crop ADDS uses for the same split).
RESIZE_FILTERS = ("area", "lanczos")
RAW_ROBOTCAR_SIZE = (960, 1280)
CROPS = {
    "centre": (160, 800, 64, 1216),
    "hood": (160, 800, 0, 1280),
}
ASPECT_TOLERANCE = 0.01  # a frame whose W/H is within 1% of RobotCar's 4:3 is a full frame a crop can cut

MAX_PIXELS = 100_000_000   # 100 megapixels: far above any VPR or driving dataset's frames


def size_problem(height: int, width: int) -> str | None:
    """What is wrong with an image header's size (none, or over `MAX_PIXELS`), or None."""
    if height * width == 0 or height * width > MAX_PIXELS:
        return f"{height}x{width} pixels claimed (at most {MAX_PIXELS // 1_000_000} megapixels are read)"
    return None


def png_problem(path: Path) -> str | None:
    """A cheap whole-file check: None if `path` starts with the PNG signature and ends with IEND."""
    try:
        with open(path, "rb") as f:
            head = f.read(8)
            f.seek(0, 2)
            if f.tell() < len(PNG_SIGNATURE) + len(PNG_END):
                return "truncated PNG"
            f.seek(-len(PNG_END), 2)
            tail = f.read()
    except FileNotFoundError:
        return "image listed but missing"
    except OSError as err:  # a symlink loop, a folder of the image's name, no permission
        return f"unreadable image ({err.strerror})"
    if head != PNG_SIGNATURE:
        return "not a PNG file"
    if tail != PNG_END:
        return "truncated PNG (no IEND chunk)"
    return None


def png_header(path: Path) -> tuple[int, int, int, bool]:
    """(H, W, bits per channel, whether it has a single channel: grey or raw Bayer) from the IHDR chunk of a PNG
    that passed `png_problem`; palette and alpha images decode to colour."""
    with open(path, "rb") as f:
        header = f.read(26)
    return int.from_bytes(header[20:24], "big"), int.from_bytes(header[16:20], "big"), header[24], header[25] == 0


def read_png(path: Path) -> np.ndarray:
    """The PNG at `path` as stored: HxW (grey or raw Bayer) or HxWx3 RGB, uint8 or uint16."""

    problem = png_problem(path) or size_problem(*png_header(path)[:2])
    if problem:
        raise UserError(f"{path}: {problem}")
    try:
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    except cv2.error:
        image = None
    if image is None:
        raise UserError(f"{path}: corrupt PNG (could not be decoded)")
    if image.ndim == 3:
        if image.shape[2] == 4:
            image = image[:, :, :3]
        image = image[:, :, ::-1]  # OpenCV decodes to BGR
    return np.ascontiguousarray(image)


def demosaic(raw: np.ndarray, pattern: str) -> np.ndarray:
    """Bilinear demosaicing of a Bayer mosaic, as `colour_demosaicing.demosaicing_CFA_Bayer_bilinear`.

    `pattern` names the colours of the top-left 2x2 block row by row ("gbrg", "rggb", ...). Returns float64
    HxWx3 RGB in the mosaic's units. Borders are reflected (scipy's 'reflect' = OpenCV's BORDER_REFLECT).
    """
    pattern = pattern.upper()
    if sorted(pattern) != ["B", "G", "G", "R"]:
        raise UserError(f"unknown Bayer pattern {pattern!r}")
    cfa = raw.astype(np.float64)
    masks = {c: np.zeros(raw.shape, dtype=np.float64) for c in "RGB"}
    for colour, (y, x) in zip(pattern, ((0, 0), (0, 1), (1, 0), (1, 1)), strict=True):
        masks[colour][y::2, x::2] = 1.0
    h_g = np.array([[0, 1, 0], [1, 4, 1], [0, 1, 0]], dtype=np.float64) / 4
    h_rb = np.array([[1, 2, 1], [2, 4, 2], [1, 2, 1]], dtype=np.float64) / 4
    kernels = {"R": h_rb, "G": h_g, "B": h_rb}
    planes = [cv2.filter2D(cfa * masks[c], -1, kernels[c], borderType=cv2.BORDER_REFLECT) for c in "RGB"]
    return np.stack(planes, axis=-1)


def crop_box(crop: str | None, height: int, width: int, source: str = "image") -> tuple[int, int, int, int]:
    """(top, bottom, left, right) pixel rows/columns of a named crop preset on an image of this size; a
    UserError naming `source` when the image is not a full RobotCar frame (4:3) at some resolution, on which
    the crop would cut the wrong rows and columns."""
    if crop is None:
        return 0, height, 0, width
    if crop not in CROPS:
        raise UserError(f"unknown crop {crop!r}; choose one of {', '.join(sorted(CROPS))} or none")
    raw_h, raw_w = RAW_ROBOTCAR_SIZE
    if abs(width * raw_h / (height * raw_w) - 1) > ASPECT_TOLERANCE:
        raise UserError(f"{source}: {height}x{width} is not a full RobotCar frame ({raw_h}x{raw_w}, 4:3), so the "
                        f"crop {crop!r} cannot apply to it (already cropped, or another camera)")
    top, bottom, left, right = CROPS[crop]
    return (round(top * height / raw_h), round(bottom * height / raw_h), round(left * width / raw_w),
            round(right * width / raw_w))


def crop_and_resize(image: np.ndarray, box: tuple[int, int, int, int], size: tuple[int, int] | None,
                    resize: str = "area") -> np.ndarray:
    """Crop `image` to `box` and resize it to `size` (H, W). `resize` (RESIZE_FILTERS): "area" averages when
    shrinking and is bilinear otherwise; "lanczos" is PIL's LANCZOS filter (Monodepth2's test_simple.py)."""
    if resize not in RESIZE_FILTERS:
        raise UserError(f"unknown resize filter {resize!r}; choose one of {', '.join(RESIZE_FILTERS)}")
    top, bottom, left, right = box
    image = image[top:bottom, left:right]
    if size is None or tuple(size) == image.shape[:2]:
        return np.ascontiguousarray(image)
    height, width = size
    if resize == "lanczos":
        from PIL import Image

        return np.asarray(Image.fromarray(np.ascontiguousarray(image)).resize((width, height), Image.LANCZOS))
    shrink = height < image.shape[0] and width < image.shape[1]
    return cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)


def adjust_intrinsics(k: np.ndarray, box: tuple[int, int, int, int], size: tuple[int, int] | None) -> np.ndarray:
    """The 3x3 pixel intrinsics `k` of the full image, matched to `crop_and_resize(image, box, size)`."""
    top, bottom, left, right = box
    k = np.array(k, dtype=np.float64)
    k[0, 2] -= left
    k[1, 2] -= top
    if size is not None:
        sy, sx = size[0] / (bottom - top), size[1] / (right - left)
        k[0, 0] *= sx
        k[1, 1] *= sy
        k[0, 1] *= sx
        k[0, 2] = (k[0, 2] + 0.5) * sx - 0.5
        k[1, 2] = (k[1, 2] + 0.5) * sy - 0.5
    return k
