"""Descriptor files: `descriptors.npy` (N x D, float32 or float16) beside `descriptors.json`, cached by key.

The key is a hash of everything the descriptors depend on: the method's configuration and weights, the
images (content hashes) and the preprocessing. `compute_cached` reuses the file when the key matches,
recomputes (saying why) when it does not, and resumes an interrupted extraction from its partial file.
Large files are written and read memory-mapped, so a database need not fit in RAM. `descriptors.json`
records the sha256 of `descriptors.npy`, verified on every load (caches made before it was recorded load
unchecked).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from adfa.core.errors import UserError
from adfa.core.fileio import file_sha256, read_json, write_failed, write_json
from adfa.core.paths import expand_fields, portable_record

MMAP_BYTES = 256 << 20
DTYPES = {"float32": np.float32, "float16": np.float16}
FORMAT = 1  # of descriptors.json and index.json ("format"; records without one are of format 1)


def read_record(path: Path, required: tuple[str, ...], remedy: str) -> dict[str, Any]:
    """A JSON record this package writes (descriptors.json, index.json), refused by name when another version
    wrote it in a newer format or it lacks one of the `required` fields (`remedy` says what to do)."""
    info = read_json(path)
    if not isinstance(info, dict):
        raise UserError(f"{path}: not a JSON object; {remedy}")
    found = info.get("format", 1)
    if not isinstance(found, int) or found > FORMAT:
        raise UserError(f"{path}: format {found!r}, written by a newer vpr-night (this one reads format {FORMAT}); "
                        f"upgrade vpr-night, or {remedy}")
    missing = [name for name in required if name not in info]
    if missing:
        raise UserError(f"{path}: lacks {', '.join(missing)}; {remedy}")
    return info


def cache_record(path: Path) -> dict[str, Any]:
    """The JSON object describing a cache at `path`; {} (a stale cache, made again) when it is none."""
    info = read_json(path)
    return info if isinstance(info, dict) else {}


def hash_key(obj: Any) -> str:
    """A stable hex digest of a JSON-able object."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:20]


def file_digest(path: str | Path, chunk: int = 1 << 22) -> str:
    """Content hash of one file (blake2b)."""
    h = hashlib.blake2b(digest_size=16)
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def load_descriptors(folder: str | Path, mmap: bool | None = None) -> tuple[np.ndarray, dict]:
    """(descriptors, meta) from `folder`; memory-mapped when `mmap`, or by default when larger than 256 MiB."""
    folder = Path(folder)
    meta = read_record(folder / "descriptors.json", ("count", "dim"), f"delete {folder} and rerun the command "
                       "that made it")
    path = folder / "descriptors.npy"
    if not path.is_file():
        raise UserError(f"{path}: descriptors missing (rerun the command that made {folder})")
    if "sha256" in meta and file_sha256(path) != meta["sha256"]:
        raise UserError(f"{path}: damaged descriptors (its contents disagree with the sha256 recorded in "
                        f"descriptors.json; delete {folder} and rerun the command that made it)")
    try:
        mmap = path.stat().st_size > MMAP_BYTES if mmap is None else mmap
        array = np.load(path, mmap_mode="r" if mmap else None)
    except ValueError as err:
        raise UserError(f"{path}: not a readable .npy file ({err})") from None
    if list(array.shape) != [meta["count"], meta["dim"]]:
        raise UserError(f"{path}: holds {array.shape}, but descriptors.json says {meta['count']} x {meta['dim']}")
    return array, expand_fields(meta, folder, ("traverse",))


def compute_cached(folder: str | Path, parts: dict[str, Any], count: int,
                   batches: Callable[[int], Iterator[np.ndarray]], meta: dict[str, Any], dtype: str = "float32",
                   log: Callable[[str], None] = print) -> tuple[np.ndarray, dict]:
    """Descriptors of `count` items in `folder`, computed by `batches(start)` (yielding (b, D) arrays from
    item `start` on) unless `folder` already holds those of the same key and dtype. The key hashes `parts`
    (e.g. {"model": ..., "images": ..., "preprocessing": ...}); a stale cache names the parts that changed.

    The partial file `descriptors.partial.npy` (+ `.json` with the rows done) lets an interrupted run resume.
    """
    if dtype not in DTYPES:
        raise UserError(f"unknown descriptor dtype {dtype!r}; choose one of {', '.join(DTYPES)}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    key = hash_key(parts)
    final, info_path = folder / "descriptors.npy", folder / "descriptors.json"
    partial, partial_info = folder / "descriptors.partial.npy", folder / "descriptors.partial.json"
    if info_path.exists() and final.exists():
        old = cache_record(info_path)
        if old.get("key") == key and old.get("dtype") == dtype:
            return load_descriptors(folder)
        old_parts = old.get("parts", {})
        changed = sorted(k for k in set(old_parts) | set(parts) if old_parts.get(k) != parts.get(k))
        log(f"{folder}: cached descriptors are stale ({', '.join(changed) or 'dtype'} changed); recomputing")
    done, out = 0, None
    if partial_info.exists() and partial.exists():
        state = cache_record(partial_info)
        if state.get("key") == key and state.get("dtype") == dtype and state.get("count") == count:
            out = np.load(partial, mmap_mode="r+")
            done = int(state["done"])
            log(f"{folder}: resuming descriptor extraction at {done}/{count}")
    for batch in batches(done):
        batch = np.asarray(batch)
        try:
            if out is None:
                out = np.lib.format.open_memmap(partial, mode="w+", dtype=DTYPES[dtype],
                                                shape=(count, batch.shape[1]))
            out[done:done + len(batch)] = batch
            out.flush()
        except OSError as err:
            raise write_failed(partial, err) from None
        done += len(batch)
        write_json(partial_info, {"key": key, "dtype": dtype, "count": count, "done": done})
    if out is None or done != count:
        raise RuntimeError(f"descriptor extraction produced {done} of {count} rows")
    dim = out.shape[1]
    del out
    info_path.unlink(missing_ok=True)  # a kill before the new record must not leave the old one vouching for it
    os.replace(partial, final)
    write_json(info_path, {**portable_record(meta, folder), "parts": parts, "key": key, "dtype": dtype,
                           "count": count, "dim": dim, "sha256": file_sha256(final), "format": FORMAT})
    partial_info.unlink(missing_ok=True)
    return load_descriptors(folder)
