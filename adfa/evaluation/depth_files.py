"""Reading the evaluation inputs: a GT file from `adfa export-gt` and a predictions array.

GT: an .npz with `depth` (N, H, W) float32 metres, 0 where there is none, and `timestamps` (N,) int64,
loaded with allow_pickle=False. Predictions: an .npy (N, h, w) of depths in metres in the GT's order,
memory-mapped so that a large split is not read at once.
"""

from __future__ import annotations

import dataclasses
import zipfile
from pathlib import Path

import numpy as np

from adfa.cli_tools import UserError


@dataclasses.dataclass(frozen=True)
class GroundTruth:
    path: Path
    depth: np.ndarray
    timestamps: np.ndarray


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
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as err:
        raise UserError(f"{path}: not a readable ground-truth .npz ({type(err).__name__}: {err})") from None
    if depth.ndim != 3 or not np.issubdtype(depth.dtype, np.floating):
        raise UserError(f"{path}: depth must be an N x H x W float array, got {depth.dtype} {depth.shape}")
    if timestamps.shape != (len(depth),) or not np.issubdtype(timestamps.dtype, np.integer):
        raise UserError(f"{path}: timestamps must be {len(depth)} integers (one per depth map), got "
                        f"{timestamps.dtype} {timestamps.shape}")
    if len(depth) == 0:
        raise UserError(f"{path}: the split is empty (no ground-truth frames)")
    return GroundTruth(path, depth, timestamps.astype(np.int64))


def load_pred_depths(path: str | Path) -> np.ndarray:
    """A memory-mapped (N, h, w) float array of predicted depths from an .npy file."""
    path = Path(path)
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
