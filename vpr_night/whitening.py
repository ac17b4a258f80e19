"""`--normalize whiten`: PCA whitening learnt on the reference traverse's descriptors, after each domain's centring
(`vpr_night.centering`), to K dimensions, then L2-normalised.

Each side is first centred on its domain's training mean (day-train's descriptors for the references, night-train's
for the queries). The whitening W (D x K: the first K principal axes of the centred references, each divided by the
standard deviation along it) is fitted on the centred reference descriptors, so that on them the K components are
decorrelated with unit variance, and applied to both sides: y = (x - mean of x's domain) W, then L2. It is stored
with the index as whitening.npy (float32, D x K) beside mean.npy, its digest in the `normalize` record of
index.json; queries are whitened with their index's whitening, and queries whitened with another are refused.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from adfa.core.errors import UserError

# issue 24 measured it on the demo's descriptors: whitening to 64 dimensions moved nv-c5 from 7.5% to 25.6% R@1
WHITEN_DIMS = 64
WHITENING_FILE = "whitening.npy"
FIT_ROWS = 8192       # references the whitening is fitted on at most (evenly spaced): the SVD stays at seconds
RANK_TOLERANCE = 1e-10   # a principal variance below this share of the largest is no dimension of the data


def fit_whitening(array: np.ndarray, mean: np.ndarray, dims: int, where: str) -> tuple[np.ndarray, int]:
    """(W, the rows fitted on): the D x `dims` float32 whitening of `array`'s rows (references, memory-mapped or
    not) centred on `mean`; more dimensions than the centred references span (at most min(references - 1, D):
    one is spent on their own mean) are refused naming `where`."""
    n, d = array.shape
    rows = np.unique(np.linspace(0, n - 1, min(n, FIT_ROWS)).round().astype(np.int64))
    limit = min(len(rows) - 1, d)
    if dims > limit:
        raise UserError(f"{where}: --whiten-dims {dims} exceeds what {len(rows)} references of {d} dimensions "
                        f"span (at most min(references - 1, dimensions) = {limit}); pass --whiten-dims {limit} or "
                        "fewer")
    centred = np.asarray(array[rows], np.float64) - mean
    centred -= centred.mean(axis=0)
    _, singular, axes = np.linalg.svd(centred, full_matrices=False)
    variance = singular[:dims] ** 2 / (len(rows) - 1)
    rank = int(np.sum(singular ** 2 > RANK_TOLERANCE * singular[0] ** 2)) if singular[0] > 0 else 0
    if dims > rank:
        raise UserError(f"{where}: the centred references span only {rank} dimensions; pass --whiten-dims {rank} "
                        "or fewer")
    return (axes[:dims].T / np.sqrt(variance)).astype(np.float32), len(rows)


def whiten_record(record: dict, whitening: np.ndarray, source: dict) -> dict:
    """The `normalize` record of whitened descriptors: centring's `record` made mode whiten, with the whitening's
    dimensions and digest, and where it was fitted (`source`'s "whiten_traverse" and "whiten_frames": the
    references' own, or their index's record for queries)."""
    from vpr_night.centering import array_digest

    fitted = {key: source[key] for key in ("whiten_traverse", "whiten_frames")}
    return {**record, "mode": "whiten", "input_dim": int(whitening.shape[0]), "whiten_dims": int(whitening.shape[1]),
            "whitening": WHITENING_FILE, "whitening_digest": array_digest(whitening), **fitted}


def save_whitening(folder: Path, whitening: np.ndarray) -> None:
    """whitening.npy in `folder`, written atomically."""
    from adfa.core.fileio import atomic_path

    folder.mkdir(parents=True, exist_ok=True)
    with atomic_path(folder / WHITENING_FILE) as tmp:
        np.save(tmp, whitening, allow_pickle=False)


def read_whitening(folder: Path, info: dict) -> np.ndarray:
    """A whitened index's whitening.npy: readable, D x K of its record and of the digest index.json records."""
    from vpr_night.centering import array_digest, normalization

    record, path = normalization(info), folder / WHITENING_FILE
    try:
        whitening = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as err:
        raise UserError(f"{path}: not a readable whitening .npy ({err}); rerun `vpr-night index --normalize "
                        "whiten`") from None
    if whitening.shape != (record["input_dim"], record["whiten_dims"]) or \
            array_digest(whitening) != record["whitening_digest"]:
        raise UserError(f"{path}: not the whitening index.json records (changed since); rerun `vpr-night index "
                        "--normalize whiten`")
    return whitening


def check_same_whitening(info: dict, folder: Path, queries: dict) -> None:
    """Refuse whitened queries (`queries`: their `normalize` record) whose whitening is not their index's."""
    from vpr_night.centering import normalization

    refs = normalization(info)
    if refs["mode"] == "whiten" and queries.get("whitening_digest") != refs["whitening_digest"]:
        raise UserError(f"{folder}: the queries were whitened with another whitening ({queries.get('whiten_dims')} "
                        f"dims, fitted on {queries.get('whiten_traverse')}) than the index's ({refs['whiten_dims']} "
                        f"dims, fitted on {refs['whiten_traverse']}); whiten them again against this index")
