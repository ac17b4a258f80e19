"""Depth prediction with any depth run (day model, ADFA night encoder, CycleGAN cascade).

`predict_traverse` returns the depths of a traverse's frames as one (N, H, W) array at the network's input
size (eval-depth and the comparison tables use it); `predict_to_folder` writes one float32 `.npy` of metres
and one magma-coloured PNG per image, skipping images already done so that a stopped run resumes.
The predictor is `adfa.inference.predictor.load_predictor(run, device)`: `predict_depth((B, 3, H, W) in [0, 1])` ->
(B, 1, H, W) metres, and `input_size` (H, W).
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from adfa.core.errors import UserError
from adfa.core.fileio import atomic_path, read_json, write_json
from adfa.core.paths import portable_record
from adfa.core.preprocessing import Preprocessing
from adfa.inference.resize import resize_depth

MANIFEST = "predict.json"


def images_to_batch(images: Sequence[np.ndarray]):
    """A (B, 3, H, W) float32 tensor in [0, 1] from H x W x 3 uint8 RGB images."""
    import torch

    for image in images:
        if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
            raise UserError(f"expected H x W x 3 uint8 RGB images, got {image.dtype} {image.shape}")
    batch = torch.from_numpy(np.stack(images)).permute(0, 3, 1, 2)
    return batch.float().div_(255.0).contiguous()


def predict_batch(predictor: Any, images: Sequence[np.ndarray]) -> np.ndarray:
    """Depths (B, H, W) float32 in metres for images at the predictor's input size (the predictor moves the
    batch to its device)."""
    import torch

    with torch.inference_mode():
        depth = predictor.predict_depth(images_to_batch(images))
    return depth[:, 0].float().cpu().numpy()


def _check_batch_size(batch_size: int) -> int:
    if batch_size < 1:
        raise UserError(f"--batch-size must be at least 1, got {batch_size}")
    return batch_size


def _batches(predictor: Any, count: int, load: Callable[[int], np.ndarray], batch_size: int,
             progress: bool, desc: str) -> Iterator[tuple[int, np.ndarray]]:
    """(i, depth) for i in range(count), predicted `batch_size` images at a time under a tqdm bar."""
    from tqdm import tqdm

    _check_batch_size(batch_size)
    with tqdm(total=count, desc=desc, unit="img", disable=not progress) as bar:
        for start in range(0, count, batch_size):
            indices = range(start, min(start + batch_size, count))
            yield from zip(indices, predict_batch(predictor, [load(i) for i in indices]), strict=True)
            bar.update(len(indices))


def input_resize(predictor: Any) -> str:
    """The filter that brings images to the predictor's input size (`adfa.data.images.RESIZE_FILTERS`): its own
    `resize` where it has one (an imported Monodepth2 model: "lanczos"), else "area"."""
    return getattr(predictor, "resize", "area")


def input_preprocessing(predictor: Any) -> Preprocessing:
    """The `adfa.core.preprocessing.Preprocessing` of the predictor's model (set by
    `adfa.inference.predictor.load_predictor`; for a predictor built otherwise, whole frames at its input size)."""
    recorded = getattr(predictor, "preprocessing", None)
    return recorded or Preprocessing(tuple(predictor.input_size), resize=input_resize(predictor))


def input_crop(predictor: Any) -> str | None:
    """The crop preset the predictor's model was trained on, which its inputs are cut to before resizing; None:
    whole frames."""
    return input_preprocessing(predictor).crop


def predict_traverse(predictor: Any, traverse: Any, timestamps: Sequence[int] | None = None,
                     batch_size: int = 8, progress: bool = True) -> np.ndarray:
    """(N, H, W) float32 depths in metres of an `adfa.data.Traverse`'s frames (those of `timestamps`, in that
    order; an unknown timestamp is an error), each cut to the model's crop first."""
    indices = range(len(traverse)) if timestamps is None else traverse.index(timestamps)
    size, resize, crop = tuple(predictor.input_size), input_resize(predictor), input_crop(predictor)
    out = np.empty((len(indices), *size), dtype=np.float32)
    for i, depth in _batches(predictor, len(indices),
                             lambda i: traverse.load_image(indices[i], size=size, crop=crop, resize=resize),
                             batch_size, progress, "predict"):
        out[i] = depth
    return out


def colorize_depth(depth: np.ndarray) -> np.ndarray:
    """H x W x 3 uint8 RGB of the disparity 1 / depth in magma, normalised from its minimum to its 95th
    percentile (Monodepth2's test_simple.py), so near is bright and far is dark."""
    from matplotlib import colormaps

    with np.errstate(divide="ignore", invalid="ignore"):
        disp = np.where(np.isfinite(depth) & (depth > 0), 1.0 / depth, np.nan)
    finite = disp[np.isfinite(disp)]
    lo, hi = (float(finite.min()), float(np.percentile(finite, 95))) if finite.size else (0.0, 1.0)
    scaled = np.clip((np.nan_to_num(disp, nan=lo) - lo) / max(hi - lo, 1e-12), 0.0, 1.0)
    return (colormaps["magma"](scaled)[..., :3] * 255).astype(np.uint8)


def write_prediction(out_dir: Path, stem: str, depth: np.ndarray) -> None:
    """`<stem>.npy` (float32 metres) and `<stem>.png` (magma), each written atomically; the PNG last, so its
    presence marks the image as done."""
    import cv2

    with atomic_path(out_dir / f"{stem}.npy") as tmp:
        np.save(tmp, depth.astype(np.float32), allow_pickle=False)
    with atomic_path(out_dir / f"{stem}.png") as tmp:
        if not cv2.imwrite(str(tmp), cv2.cvtColor(colorize_depth(depth), cv2.COLOR_RGB2BGR)):
            raise UserError(f"{out_dir / stem}.png: could not be written")


def open_output(out_dir: Path, manifest: dict[str, Any], overwrite: bool) -> None:
    """Create `out_dir`, or check that it holds predictions of the same model and source (resume). The manifest
    names its paths in `portable` form (the absolute ones of earlier versions compare equal)."""
    path, manifest = out_dir / MANIFEST, portable_record(manifest, out_dir)
    if path.exists() and not overwrite and portable_record(read_json(path), out_dir) != manifest:
        raise UserError(f"{out_dir}: holds predictions of another model or input ({read_json(path)}); pass "
                        "--overwrite or choose another --out")
    write_json(path, manifest)


def folder_crop(path: Path) -> str | None:
    """The crop preset the depth maps of an `adfa predict` folder cover (its model's, in predict.json); None for
    whole frames, and for a predictions file or a folder that does not say."""
    manifest = path / MANIFEST
    if not manifest.is_file():
        return None
    return (read_json(manifest).get("preprocessing") or {}).get("crop")


def predict_to_folder(predictor: Any, stems: Sequence[str], load: Callable[[int], tuple[np.ndarray, tuple]],
                      out_dir: str | os.PathLike, batch_size: int = 8, overwrite: bool = False,
                      progress: bool = True) -> int:
    """Predict and write every item not yet done; `load(i)` gives (image at input size, output size (H, W)).

    A resumed run predicts the whole batches of an unbroken run that hold an unfinished image (writing only
    those), so that its depths equal the unbroken run's bit for bit: a network's output can change in the
    last bit with the batch it is computed in. Returns how many images were predicted (the rest were already
    there).
    """
    out_dir = Path(out_dir)
    repeated = sorted(stem for stem, n in Counter(stems).items() if n > 1)
    if repeated:
        raise UserError(f"several images would write the same output name: {', '.join(repeated[:5])}")
    done = [not overwrite and (out_dir / f"{stem}.png").exists() for stem in stems]
    unfinished = {i // _check_batch_size(batch_size) for i, finished in enumerate(done) if not finished}
    todo = [i for i in range(len(stems)) if i // batch_size in unfinished]
    sizes: dict[int, tuple] = {}

    def load_todo(k: int) -> np.ndarray:
        image, sizes[k] = load(todo[k])
        return image

    for k, depth in _batches(predictor, len(todo), load_todo, batch_size, progress, "predict"):
        size = sizes.pop(k)
        if not done[todo[k]]:
            write_prediction(out_dir, stems[todo[k]], resize_depth(depth, size))
    return done.count(False)


def load_model(run: str | os.PathLike, device: str) -> Any:
    """The predictor of a depth run folder (adfa.inference.predictor.load_predictor)."""
    from adfa.inference.predictor import load_predictor

    return load_predictor(Path(run), device)


def open_traverse(name: str, profile: str, **options: Any) -> Any:
    """The traverse called `name` (a night-town traverse name or a folder) for `profile`, opened with the
    `Traverse` keywords `options` (`adfa.data.bad_input.frame_options`)."""
    from adfa.data import Traverse, resolve_traverse

    return Traverse(resolve_traverse(name, profile), **options)


def run_profile(run: str | os.PathLike) -> str:
    """The profile a run was trained with, to find the night town it belongs to."""
    from adfa.core.runs import RunDir

    return RunDir(run).info().get("profile", "demo")
