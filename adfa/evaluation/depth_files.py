"""Reading the evaluation inputs: a GT file from `adfa export-gt` and a predictions array.

GT: an .npz with `depth` (N, H, W) float32 metres, 0 where there is none, `timestamps` (N,) int64 and `crop`
(the `adfa.data.images.CROPS` preset its frames were cut to, "" for whole frames; absent in files of earlier
versions, which are whole frames), loaded with allow_pickle=False. Predictions: an .npy (N, h, w) of depths in
metres in the GT's order, memory-mapped so that a large split is not read at once, or a folder of
`<timestamp>.npy` depth maps as `adfa predict` writes them (of a traverse, or of an image folder whose GPS table
has timestamps).
"""

from __future__ import annotations

import dataclasses
import zipfile
from pathlib import Path

import numpy as np

from adfa.core.errors import UserError
from adfa.data.images import CROPS


@dataclasses.dataclass(frozen=True)
class GroundTruth:
    path: Path
    depth: np.ndarray
    timestamps: np.ndarray
    crop: str | None = None  # the crop preset the depth maps cover (None: whole frames)

    def invalid_pixels(self) -> tuple[int, int]:
        """(non-finite, negative) depth pixels in the whole file: pixels that are scored as having no GT."""
        with np.errstate(invalid="ignore"):
            return int((~np.isfinite(self.depth)).sum()), int((self.depth < 0).sum())

    def check_valid(self, strict: bool) -> str | None:
        """A warning naming the file's invalid pixels (None if it has none); with `strict`, refuses them."""
        nonfinite, negative = self.invalid_pixels()
        if not nonfinite and not negative:
            return None
        problem = f"{self.path}: {negative} negative and {nonfinite} non-finite ground-truth depth pixels"
        if strict:
            raise UserError(f"{problem} (--strict refuses invalid ground truth; 0 marks a pixel without GT)")
        return f"warning: {problem}, scored as pixels without ground truth (--strict refuses them)"


def load_gt_depths(path: str | Path) -> GroundTruth:
    """The `depth` and `timestamps` arrays of a GT .npz, checked for shape, type and agreement."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: ground-truth file not found")
    try:
        with np.load(path, allow_pickle=False) as npz:
            missing = {"depth", "timestamps"} - set(npz.files)
            if missing:
                raise UserError(f"{path}: no {' or '.join(sorted(missing))} array (has {sorted(npz.files)})")
            depth, timestamps = npz["depth"], npz["timestamps"]
            crop = str(npz["crop"]) if "crop" in npz.files else ""
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as err:
        raise UserError(f"{path}: not a readable ground-truth .npz ({type(err).__name__}: {err})") from None
    if depth.ndim != 3 or not np.issubdtype(depth.dtype, np.floating):
        raise UserError(f"{path}: depth must be an N x H x W float array, got {depth.dtype} {depth.shape}")
    if timestamps.shape != (len(depth),) or not np.issubdtype(timestamps.dtype, np.integer):
        raise UserError(f"{path}: timestamps must be {len(depth)} integers (one per depth map), got "
                        f"{timestamps.dtype} {timestamps.shape}")
    if len(depth) == 0:
        raise UserError(f"{path}: the split is empty (no ground-truth frames)")
    if crop and crop not in CROPS:
        raise UserError(f"{path}: cut to an unknown crop {crop!r} (known: {', '.join(sorted(CROPS))})")
    return GroundTruth(path, depth, timestamps.astype(np.int64), crop or None)


def load_pred_folder(folder: Path, timestamps: np.ndarray) -> np.ndarray:
    """(N, h, w) float32 depths of the GT frames `timestamps` from `<timestamp>.npy` files in `folder`."""
    missing = [int(t) for t in timestamps if not (folder / f"{int(t)}.npy").is_file()]
    if missing:
        raise UserError(f"{folder}: no prediction for {len(missing)} ground-truth frame(s), first {missing[0]}.npy "
                        "(run `adfa predict` on the same frames, with a GPS table that has their timestamps)")
    maps = []
    for t in timestamps:
        path = folder / f"{int(t)}.npy"
        try:
            depth = np.load(path, allow_pickle=False)
        except ValueError as err:
            raise UserError(f"{path}: not a readable .npy array ({err})") from None
        if depth.ndim != 2 or (maps and depth.shape != maps[0].shape):
            raise UserError(f"{path}: depth of shape {depth.shape}; expected h x w"
                            + (f" = {maps[0].shape} as the first" if maps else ""))
        maps.append(depth.astype(np.float32))
    return np.stack(maps)


def load_pred_depths(path: str | Path, timestamps: np.ndarray | None = None) -> np.ndarray:
    """A memory-mapped (N, h, w) float array of predicted depths from an .npy file, or those of the GT frames
    `timestamps` from a folder of `adfa predict` outputs."""
    path = Path(path)
    if path.is_dir():
        if timestamps is None:
            raise UserError(f"{path}: a predictions folder needs the GT's timestamps to pick its files")
        return load_pred_folder(path, timestamps)
    if not path.is_file():
        raise UserError(f"{path}: predictions file not found")
    try:
        pred = np.load(path, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError) as err:
        raise UserError(f"{path}: not a readable .npy array ({type(err).__name__}: {err})") from None
    if not isinstance(pred, np.ndarray) or pred.ndim != 3 or not np.issubdtype(pred.dtype, np.floating):
        shape = getattr(pred, "shape", "?")
        raise UserError(f"{path}: predictions must be an N x h x w float array, got "
                        f"{getattr(pred, 'dtype', type(pred).__name__)} {shape}")
    return pred
