"""Describe a set of frames with one method, cached: `<folder>/descriptors.npy`, `.json`, `frames.csv`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from adfa.core.fileio import atomic_path
from vpr_night.store import compute_cached


def write_frames_csv(path: Path, frames) -> None:
    """One row per descriptor: timestamp, northing, easting (UTM metres; not for unlabelled frames) and, where
    known, their UTM zone and the image file."""
    import pandas as pd

    table = pd.DataFrame({"timestamp": frames.timestamps})
    if frames.labelled:
        table["northing"], table["easting"] = frames.positions[:, 0], frames.positions[:, 1]
    if frames.zone is not None:
        table["zone"] = frames.zone
    if frames.images is not None:
        table["image"] = frames.images
    with atomic_path(path) as tmp:
        table.to_csv(tmp, index=False)


def read_frames_csv(path: Path):
    """A frames.csv written by `write_frames_csv`, type-checked (timestamp; northing and easting where the frames
    are labelled; the UTM zone where it has one: a single zone, strictly parsed), with its image files where it
    names them."""
    import csv

    import pandas as pd

    from adfa.core.errors import UserError
    from adfa.data.csv_table import open_csv, read_typed_csv
    from adfa.geometry.utm import zone_label

    with open_csv(path, "frames table missing") as handle:
        columns = next(csv.reader(handle), [])
    positions = {"northing": "float", "easting": "float"} if "northing" in columns or "easting" in columns else {}
    table = read_typed_csv(path, {"timestamp": "int", **positions}, "frames table missing", "frames")
    if "zone" in columns:
        zones = pd.read_csv(path, usecols=["zone"], dtype=str, keep_default_na=False)["zone"]
        labels = sorted({zone_label(z, str(path)) for z in zones})
        if len(labels) > 1:
            raise UserError(f"{path}: positions in several UTM zones ({', '.join(labels)}); rerun the command "
                            "that wrote it")
        table["zone"] = labels[0]
    if "image" in columns:
        table["image"] = pd.read_csv(path, usecols=["image"], dtype=str, keep_default_na=False)["image"]
    return table


def labelled(refs) -> bool:
    """Whether a frames.csv table has GPS positions (an index built without `--no-labels`)."""
    return "northing" in refs


def save_descriptors(path: Path, descriptors: np.ndarray) -> None:
    """The descriptors as one float32 .npy, rows in frames.csv's order (VPR-methods-evaluation's
    `--save_descriptors` files)."""
    with atomic_path(path) as tmp:
        np.save(tmp, np.asarray(descriptors, dtype=np.float32), allow_pickle=False)
    print(f"descriptors -> {path}")


def preprocessing(extractor, domain: str, size: tuple[int, int]) -> dict:
    """What the descriptors depend on besides the model and the images: the model's crop among them."""
    return {"crop": extractor.crop, "size": list(size), "normalize": extractor.conf["normalize"], "domain": domain,
            "conf": extractor.conf}


def describe_frames(frames, extractor, domain: str, folder: str | Path, size: tuple[int, int], batch_size: int,
             dtype: str = "float32", log: Callable[[str], None] = print) -> tuple[np.ndarray, dict]:
    """(descriptors N x D, meta) of `frames` through `extractor` for images of `domain`, reusing the cache
    in `folder` unless the model, the images or the preprocessing changed."""
    import torch
    from tqdm import tqdm

    conf = extractor.conf
    parts = {"model": extractor.fingerprint(),
             "images": {"count": len(frames), "digest": frames.digest()},   # by content: wherever they lie
             "preprocessing": preprocessing(extractor, domain, size)}
    meta = {"method": conf["method"], "label": conf["label"], "weights": extractor.weights,
            "traverse": str(Path(frames.source).absolute()), "domain": domain, "size": list(size)}

    def batches(start: int):
        bar = tqdm(total=len(frames), initial=start, desc=f"{conf['method']} {frames.name}", unit="img")
        for images in frames.batches(size, batch_size, start, extractor.crop):
            yield extractor(torch.from_numpy(images), domain).numpy()
            bar.update(len(images))
        bar.close()

    folder = Path(folder)
    descriptors, meta = compute_cached(folder, parts, len(frames), batches, meta, dtype, log)
    write_frames_csv(folder / "frames.csv", frames)
    return descriptors, meta
