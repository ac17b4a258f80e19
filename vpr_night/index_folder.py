"""The index of one method's reference descriptors on disk: `index.faiss` + `index.json` (which records the
sha256 of index.faiss) beside the descriptors (`descriptors.npy`, the exact store re-ranking reads) and
`frames.csv` (a centred index: its day mean, mean.npy, too; a whitened one its whitening.npy); rebuilt only when
the descriptors or the index settings change, built in resumable shards (`vpr_night.shards`), checked for
presence and agreement and memory-mapped when opened."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from adfa.core.errors import UserError
from adfa.core.fileio import file_sha256, write_json
from adfa.core.paths import expand_fields, portable_record
from vpr_night.centering import check_stored_mean, normalization
from vpr_night.describe import read_frames_csv
from vpr_night.faiss_index import read_index, set_search_params
from vpr_night.index_spec import IndexParams
from vpr_night.shards import build_sharded
from vpr_night.store import FORMAT, cache_record, load_descriptors, read_record
from vpr_night.whitening import read_whitening

INDEX_FIELDS = ("factory", "ivf", "dim", "count", "kind", "rerank", "method", "label", "weights", "traverse",
                "model", "preprocessing")   # what queries read (an index.json of before "factory" lacks them all)
REBUILD = "rerun `vpr-night index`"


class OpenIndex(NamedTuple):
    """An index folder opened for searching: the memory-mapped faiss index, index.json, the references'
    frames table, their memory-mapped descriptor store, and the folder."""

    index: Any
    info: dict
    refs: Any
    store: np.ndarray
    folder: Path


def build_method_index(folder: Path, descriptors: np.ndarray, meta: dict, params: IndexParams,
                       shard_rows: int | None = None) -> dict:
    """Index `descriptors` (described by `meta`) into `folder`; returns index.json's content."""
    info_path, index_path = folder / "index.json", folder / "index.faiss"
    settings = dataclasses.asdict(params)
    if info_path.exists() and index_path.exists():
        old = cache_record(info_path)
        if old.get("descriptors_key") != meta["key"]:
            info_path.unlink()   # it indexes references this folder no longer holds
        elif old.get("params") == settings and old.get("index_sha256") in (None, file_sha256(index_path)):
            return old
    # an index of these references stays usable until the new one replaces index.faiss (a build killed or
    # refused before leaves it); a kill between that and index.json leaves a file index.json's sha256 disowns
    _, details = build_sharded(index_path, descriptors, params, meta["key"], shard_rows, progress=True)
    info = {**details, "format": FORMAT, "index_sha256": file_sha256(index_path),
            "params": settings, "descriptors_key": meta["key"], "method": meta["method"],
            "label": meta["label"], "weights": meta["weights"], "dim": meta["dim"], "count": meta["count"],
            "traverse": meta["traverse"], "model": meta["parts"]["model"],
            "preprocessing": meta["parts"]["preprocessing"], "normalize": normalization(meta)}
    write_json(info_path, portable_record(info, folder))
    return info


def open_method_index(folder: Path, nprobe: int | None = None, ef_search: int | None = None) -> OpenIndex:
    """An index folder, checked for consistency; `nprobe` / `ef_search` set for the queries to come."""
    info = expand_fields(read_record(folder / "index.json", INDEX_FIELDS, REBUILD), folder, ("traverse",))
    index_path, frames_path = folder / "index.faiss", folder / "frames.csv"
    if not frames_path.is_file():
        raise UserError(f"{frames_path}: missing (index.json refers to it); rerun `vpr-night index`")
    if "index_sha256" in info and file_sha256(index_path) != info["index_sha256"]:
        raise UserError(f"{index_path}: damaged (its sha256 disagrees with index.json's); rerun `vpr-night index`")
    index = read_index(index_path, info["ivf"])
    if index.d != info["dim"]:
        raise UserError(f"{index_path}: holds {index.d}-dimensional vectors, but index.json says {info['dim']}; "
                        "rerun `vpr-night index`")
    set_search_params(index, nprobe, ef_search)
    check_stored_mean(folder, info)
    if normalization(info)["mode"] == "whiten":
        read_whitening(folder, info)
    refs = read_frames_csv(frames_path)
    store, _ = load_descriptors(folder, mmap=True)
    if not index.ntotal == info["count"] == len(refs) == len(store):
        raise UserError(f"{folder}: index holds {index.ntotal} references, index.json {info['count']}, frames.csv "
                        f"{len(refs)}, descriptors.npy {len(store)}; rerun `vpr-night index`")
    return OpenIndex(index, info, refs, store, folder)


def check_compatible(index_info: dict, folder: Path, method: str, model: dict, weights: str,
                     preprocessing: dict) -> None:
    """Refuse queries described by another method, model or preprocessing than the index's references
    (checked before describing the queries)."""
    if index_info["method"] != method:
        raise UserError(f"index {folder} holds {index_info['method']} descriptors ({index_info['dim']} "
                        f"dimensions), but the queries are to be described with {method}")
    if index_info["model"] != model:
        raise UserError(f"index {folder} was built with {method} weights '{index_info['weights']}', the queries "
                        f"use '{weights}' (the model changed since); rerun `vpr-night index`")
    ref_pre = {k: v for k, v in index_info["preprocessing"].items() if k != "domain"}
    query_pre = {k: v for k, v in preprocessing.items() if k != "domain"}
    if ref_pre != query_pre:
        changed = sorted(k for k in set(ref_pre) | set(query_pre) if ref_pre.get(k) != query_pre.get(k))
        raise UserError(f"index {folder} used other preprocessing than the queries ({', '.join(changed)}: "
                        f"{[ref_pre.get(k) for k in changed]} vs {[query_pre.get(k) for k in changed]}); "
                        "describe both with the same settings")


def check_dimensions(folder: Path, index_info: dict, query_meta: dict) -> None:
    """Refuse query descriptors of another dimension than the index's references (before a whitening: its input)."""
    dim = normalization(index_info).get("input_dim", index_info["dim"])
    if dim != query_meta["dim"]:
        raise UserError(f"index {folder} holds {index_info['method']} descriptors of {dim} dimensions, but the "
                        f"queries are {query_meta['method']} descriptors of {query_meta['dim']}")
