"""`--normalize center`: each domain's descriptors centred on that domain's mean and L2-normalised again.

The night offset in feature space makes night queries collapse onto a few "hub" references; subtracting each
domain's mean removes it. The means come from training frames of the domain (day-train's descriptors centre the
day references, night-train's the night queries), never from the queries. `center-queries` centres the queries
on their own mean instead: transductive (it has seen the test set), and labelled so in every output. `l2`, the
plain L2-normalised descriptors, is the paper's protocol and the default.

`whiten` centres each domain so too, then applies a PCA whitening learnt on the centred references
(`vpr_night.whitening`). On disk a centred set is a descriptor folder (`vpr_night.store`) whose descriptors.json
has `normalize` (mode, the traverse and frame count of the mean, its digest; whiten: the whitening's too) and
`mean.npy` (the D-dim float32 mean) beside it. Results are named by their variant: `METHOD+center`,
`METHOD+center-queries`, `METHOD+whiten`, and `METHOD+day` for queries described as day images (a night
traverse's day twin: the method's ceiling).
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from adfa.core.errors import UserError

NORMALIZATIONS = ("l2", "center", "center-queries", "whiten")
L2 = {"mode": "l2"}
MEAN_FILE = "mean.npy"
CHUNK_ROWS = 1 << 15
DESCRIBED = ("method", "label", "weights", "traverse", "domain", "size")   # describe's fields of descriptors.json
_VARIANT = re.compile(r"^(?P<method>.+?)\+(?P<variant>center|center-queries|whiten|day)$")


def variant_name(method: str, normalize: str = "l2", day: bool = False) -> str:
    """The results' name: METHOD, METHOD+center, METHOD+center-queries, METHOD+whiten; METHOD+day for day-image
    queries."""
    return method + ("" if normalize == "l2" else f"+{normalize}") + ("+day" if day else "")


def split_variant(name: str) -> tuple[str, str | None]:
    """(METHOD, "center" | "center-queries" | "whiten" | "day") of a variant's name; (name, None) for any other."""
    match = _VARIANT.match(name)
    return (match["method"], match["variant"]) if match else (name, None)


def normalization(record: dict) -> dict:
    """The `normalize` record of descriptors.json, index.json or matches.json (records of before it: l2)."""
    return record.get("normalize") or L2


def variant_label(label: str, record: dict) -> str:
    """A method's label with its normalisation (a matches record's: the queries' mean, and the references' as
    `reference_mean_traverse`): "Obj-C5 (center on day-train / night-train)", "Obj-C5 (center-queries:
    transductive, the queries' own mean)", "Obj-C5 (whiten on day-train / night-train, 64 dims)"."""
    mode = record["mode"]
    if mode == "l2":
        return label
    references = f"{record['reference_mean_traverse']} / " if "reference_mean_traverse" in record else ""
    if record.get("transductive"):
        return f"{label} ({mode}: transductive, {references}the queries' own mean)"
    dims = f", {record['whiten_dims']} dims" if mode == "whiten" else ""
    return f"{label} ({mode} on {references}{record['mean_traverse']}{dims})"


def mean_of_rows(array: np.ndarray) -> np.ndarray:
    """The float32 mean of the rows, summed in float64 in chunks (a memory-mapped array stays on disk)."""
    total = np.zeros(array.shape[1], np.float64)
    for start in range(0, len(array), CHUNK_ROWS):
        total += np.asarray(array[start:start + CHUNK_ROWS], np.float64).sum(axis=0)
    return (total / len(array)).astype(np.float32)


def read_mean(path: Path, dim: int) -> np.ndarray:
    """A stored mean: a finite 1-D float array of `dim` values, else a UserError naming the file."""
    try:
        mean = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as err:
        raise UserError(f"{path}: not a readable mean .npy ({err})") from None
    if mean.ndim != 1 or mean.dtype.kind != "f" or not np.isfinite(mean).all():
        raise UserError(f"{path}: a mean must be one finite float vector, got {mean.dtype} of shape {mean.shape}")
    if len(mean) != dim:
        raise UserError(f"{path}: a mean of {len(mean)} dimensions for descriptors of {dim}; centre with a mean "
                        "of the same method's descriptors")
    return mean.astype(np.float32)


def resolve_mean(descriptors, mean_of, index) -> tuple[np.ndarray, dict[str, Any]]:
    """(mean, the `normalize` record) for `descriptors` (api.Descriptors): `mean_of` the same method's
    descriptors of the domain's training frames, or a mean .npy file; None: the queries' own mean
    (center-queries, transductive: only for queries, with their `index`)."""
    meta = descriptors.meta
    if normalization(meta)["mode"] != "l2":
        raise UserError(f"{descriptors.folder}: already centred ({normalization(meta)['mode']}); centre the "
                        "L2-normalised descriptors")
    if mean_of is None:
        if index is None:
            raise UserError(f"{descriptors.folder}: the set's own mean is for queries (center-queries, "
                            "transductive); centre references on their training frames' descriptors")
        return mean_of_rows(descriptors.array), {"mode": "center-queries", "transductive": True,
                                                 "mean_traverse": Path(meta["traverse"]).name,
                                                 "mean_frames": meta["count"]}
    if isinstance(mean_of, (str, Path)):
        return read_mean(Path(mean_of), meta["dim"]), {"mode": "center", "transductive": False,
                                                       "mean_traverse": f"file {Path(mean_of).name}"}
    _check_mean_source(descriptors, mean_of)
    return mean_of_rows(mean_of.array), {"mode": "center", "transductive": False,
                                         "mean_traverse": Path(mean_of.meta["traverse"]).name,
                                         "mean_frames": mean_of.meta["count"]}


def _check_mean_source(descriptors, mean_of) -> None:
    """Refuse a mean of another method, model, domain or dimension, or of the very frames it would centre."""
    meta, other, where = descriptors.meta, mean_of.meta, mean_of.folder
    if (other["method"], other["parts"]["model"]) != (meta["method"], meta["parts"]["model"]):
        raise UserError(f"{where}: {other['method']} descriptors ({other['weights']}) cannot centre {meta['method']}"
                        f" descriptors ({meta['weights']}); describe the training frames with the same method")
    if other["domain"] != meta["domain"]:
        raise UserError(f"{where}: {other['domain']} descriptors cannot centre {meta['domain']} ones: each domain "
                        "is centred on its own training frames")
    if other["dim"] != meta["dim"]:
        raise UserError(f"{where}: a mean of {other['dim']} dimensions for descriptors of {meta['dim']}")
    if other["parts"]["images"] == meta["parts"]["images"]:
        raise UserError(f"{where}: the mean would come from the very frames it centres; use the domain's training "
                        "frames, or the queries' own mean as center-queries (transductive)")


def check_index_normalization(info: dict, folder: Path, mode: str) -> None:
    """Refuse queries normalised otherwise than the index's references (centred queries need centred ones,
    whitened queries whitened ones)."""
    wanted, found = (mode if mode in ("l2", "whiten") else "center"), normalization(info)["mode"]
    if found != wanted:
        raise UserError(f"{folder / 'index.json'}: references normalised {found!r}, queries {mode!r}; query an index "
                        f"built with `vpr-night index --normalize {wanted}`")


def check_stored_mean(folder: Path, info: dict) -> None:
    """A centred index's mean.npy: present, of the descriptors' dimension (before whitening) and the digest
    index.json records."""
    record = normalization(info)
    if record["mode"] == "l2":
        return
    if array_digest(read_mean(folder / MEAN_FILE, record.get("input_dim", info["dim"]))) != record["mean_digest"]:
        raise UserError(f"{folder / MEAN_FILE}: not the mean index.json records (changed since); rerun "
                        f"`vpr-night index --normalize {record['mode']}`")


def array_digest(array: np.ndarray) -> str:
    """A short digest of a float32 array (a mean, a whitening), as records name it."""
    return hashlib.sha256(np.ascontiguousarray(array, np.float32).tobytes()).hexdigest()[:20]


def centre(descriptors, mean: np.ndarray, record: dict, folder: Path, dtype: str,
           log: Callable[[str], None], project: np.ndarray | None = None) -> tuple[np.ndarray, dict]:
    """(centred descriptors, meta) of `descriptors` on `mean`, each projected by `project` (D x K: the whitening)
    where given, then L2-normalised; cached in `folder` with mean.npy and frames.csv."""
    from adfa.core.fileio import atomic_path
    from vpr_night.describe import write_frames_csv
    from vpr_night.store import compute_cached

    record = {**record, "domain": descriptors.meta["domain"], "mean": MEAN_FILE, "mean_digest": array_digest(mean)}
    array = descriptors.array

    def batches(start: int):
        for first in range(start, len(array), CHUNK_ROWS):
            rows = np.asarray(array[first:first + CHUNK_ROWS], np.float32) - mean
            rows = rows if project is None else rows @ project
            yield rows / np.maximum(np.linalg.norm(rows, axis=1, keepdims=True), 1e-12)

    folder.mkdir(parents=True, exist_ok=True)
    with atomic_path(folder / MEAN_FILE) as tmp:
        np.save(tmp, mean, allow_pickle=False)
    meta = {**{k: descriptors.meta[k] for k in DESCRIBED}, "normalize": record}
    parts = {**descriptors.meta["parts"], "normalize": record}
    out, meta = compute_cached(folder, parts, len(array), batches, meta, dtype, log)
    write_frames_csv(folder / "frames.csv", descriptors.frames)
    return out, meta
