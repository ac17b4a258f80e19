"""The index of one method's reference descriptors on disk: `index.faiss` + `index.json` beside the descriptors
(`descriptors.npy`, the exact store re-ranking reads), rebuilt only when the descriptors or the index settings
change; built in resumable shards (`vpr_night.shards`) and memory-mapped when opened."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from adfa.cli_tools import UserError
from adfa.fileio import read_json, write_json
from vpr_night.index import IndexParams, read_index, set_search_params
from vpr_night.shards import build_sharded
from vpr_night.store import load_descriptors


def build_method_index(folder: Path, descriptors: np.ndarray, meta: dict, params: IndexParams,
                       shard_rows: int | None = None) -> dict:
    """Index `descriptors` (described by `meta`) into `folder`; returns index.json's content."""
    info_path, index_path = folder / "index.json", folder / "index.faiss"
    settings = dataclasses.asdict(params)
    if info_path.exists() and index_path.exists():
        old = read_json(info_path)
        if old.get("descriptors_key") == meta["key"] and old.get("params") == settings:
            return old
    info_path.unlink(missing_ok=True)
    _, details = build_sharded(index_path, descriptors, params, meta["key"], shard_rows, progress=True)
    info = {**details, "params": settings, "descriptors_key": meta["key"], "method": meta["method"],
            "label": meta["label"], "weights": meta["weights"], "dim": meta["dim"], "count": meta["count"],
            "traverse": meta["traverse"], "model": meta["parts"]["model"],
            "preprocessing": meta["parts"]["preprocessing"]}
    write_json(info_path, info)
    return info


def open_method_index(folder: Path, nprobe: int | None = None, ef_search: int | None = None):
    """(memory-mapped index, index.json, reference frames table, memory-mapped descriptor store) of an index
    folder, checked for consistency; `nprobe` / `ef_search` set for the queries to come."""
    import pandas as pd

    info = read_json(folder / "index.json")
    if "factory" not in info:
        raise UserError(f"{folder}: index built by an older vpr-night; rerun `vpr-night index`")
    index = read_index(folder / "index.faiss", info["ivf"])
    set_search_params(index, nprobe, ef_search)
    refs = pd.read_csv(folder / "frames.csv")
    store, _ = load_descriptors(folder, mmap=True)
    if not index.ntotal == info["count"] == len(refs) == len(store):
        raise UserError(f"{folder}: index holds {index.ntotal} references, index.json {info['count']}, frames.csv "
                        f"{len(refs)}, descriptors.npy {len(store)}; rerun `vpr-night index`")
    return index, info, refs, store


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
    if index_info["dim"] != query_meta["dim"]:
        raise UserError(f"index {folder} holds {index_info['method']} descriptors of {index_info['dim']} "
                        f"dimensions, but the queries are {query_meta['method']} descriptors of {query_meta['dim']}")
