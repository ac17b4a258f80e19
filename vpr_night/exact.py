"""Exact Euclidean distances from the references' float descriptors (the store: `descriptors.npy`, N x d,
memory-mapped): re-ranking an index's candidates, and the exact search a compressed index is measured against.
Both read the store in blocks of bounded size, so it need not fit in RAM."""

from __future__ import annotations

import numpy as np

from adfa.core.errors import UserError

BLOCK_BYTES = 64 << 20


def check_store(store, ntotal: int, dim: int, name: str = "the reference store") -> None:
    if store is None:
        raise UserError("re-ranking needs the references' descriptors (the index folder's descriptors.npy)")
    if tuple(store.shape) != (ntotal, dim):
        raise UserError(f"{name}: holds {tuple(store.shape)} descriptors, the index {ntotal} x {dim}")


def rerank_exact(store, queries: np.ndarray, candidates: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(squared distances, indices), queries x k: `candidates` (queries x R, -1 = none) ordered by their exact
    distance to each query."""
    per_query = candidates.shape[1] * queries.shape[1] * 4
    step = max(1, BLOCK_BYTES // per_query)
    dist = np.full(candidates.shape, np.inf, dtype=np.float32)
    for lo in range(0, len(queries), step):
        cand = candidates[lo:lo + step]
        valid = cand >= 0
        rows = np.zeros(cand.shape + (queries.shape[1],), dtype=np.float32)
        unique, where = np.unique(cand[valid], return_inverse=True)   # sorted: a memory map reads in order
        rows[valid] = np.asarray(store[unique], dtype=np.float32)[where]
        d = ((rows - queries[lo:lo + step, None]) ** 2).sum(axis=2)
        dist[lo:lo + step] = np.where(valid, d, np.inf)
    order = np.argsort(dist, axis=1, kind="stable")[:, :k]
    return np.take_along_axis(dist, order, axis=1), np.take_along_axis(candidates, order, axis=1)


def store_blocks(store, rows: int | None = None):
    """`store` as float32 blocks of about BLOCK_BYTES each."""
    rows = rows or max(1, BLOCK_BYTES // (4 * store.shape[1]))
    for lo in range(0, len(store), rows):
        yield np.ascontiguousarray(store[lo:lo + rows], dtype=np.float32)


def exact_search(store, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(Euclidean distances, indices), queries x k: brute force over `store`, one block at a time."""
    from faiss.contrib.exhaustive_search import knn_ground_truth

    queries = np.ascontiguousarray(queries, dtype=np.float32)
    if queries.shape[1] != store.shape[1]:
        raise UserError(f"queries of dimension {queries.shape[1]} for references of dimension {store.shape[1]}")
    dist, idx = knn_ground_truth(queries, store_blocks(store), min(k, len(store)), ngpu=0)
    return np.sqrt(np.maximum(dist, 0.0)), idx
