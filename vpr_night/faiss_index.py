"""faiss indices over reference descriptors: trained from a bounded sample, filled in row ranges, searched with
per-query nprobe / efSearch and optional exact re-ranking (`vpr_night.index_spec` says which index).

Distances are squared L2 inside faiss; `search` returns Euclidean distances (their square roots). Saved indices
are memory-mapped when read: IVF lists with faiss's IO_FLAG_MMAP, flat codes with IO_FLAG_MMAP_IFC.

Training and adding run single-threaded (`adfa.core.threads.single_threaded`): faiss's k-means, OPQ, HNSW construction
and the BLAS products of its transforms give other bits at other thread counts, so an index built (or resumed) in
any process is byte-identical for the same descriptors, settings and library versions (`build_env`, recorded in
index.json). Searching uses the caller's threads.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from adfa.core.errors import UserError
from adfa.core.fileio import atomic_path, write_failed
from adfa.core.threads import single_threaded
from vpr_night.index_spec import IndexParams, Resolved, resolve

ADD_BATCH_BYTES = 256 << 20


def fit_pca(sample: np.ndarray, k: int, whiten: bool = False, rotate: bool = False):
    """A trained faiss.PCAMatrix from `sample` (n x d), through the n x n Gram matrix when n < d: faiss's own
    training takes ~1 minute for 1,024 conv5 vectors, this a second. `whiten` scales each component to unit
    variance (PCAW), `rotate` applies a random rotation after the projection (PCAR)."""
    import faiss

    mean = sample.mean(axis=0, dtype=np.float64)
    x = (sample - mean.astype(np.float32)).astype(np.float32)
    if len(x) < x.shape[1]:
        lam, u = np.linalg.eigh((x @ x.T).astype(np.float64))
        order = np.argsort(lam)[::-1][:k]
        lam, u = lam[order], u[:, order]
        components = (u.T.astype(np.float32) @ x) / np.sqrt(np.maximum(lam, 1e-12)).astype(np.float32)[:, None]
    else:
        lam, v = np.linalg.eigh((x.T @ x).astype(np.float64))
        order = np.argsort(lam)[::-1][:k]
        lam, components = lam[order], v[:, order].T
    # a floor keeps whitening finite along directions the sample does not span
    variance = np.maximum(lam, 1e-6 * max(lam[0], 1e-12)) / max(1, len(x) - 1)
    pca = faiss.PCAMatrix(x.shape[1], k, -0.5 if whiten else 0.0, rotate)
    faiss.copy_array_to_vector(mean.astype(np.float32), pca.mean)
    faiss.copy_array_to_vector(variance.astype(np.float32), pca.eigenvalues)
    faiss.copy_array_to_vector(components.astype(np.float32).ravel(), pca.PCAMat)
    pca.prepare_Ab()
    pca.is_trained = True
    return pca


def _rows(descriptors, index: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(descriptors[index], dtype=np.float32)


def _inner(index):
    import faiss

    index = faiss.downcast_index(index)
    return faiss.downcast_index(index.index) if isinstance(index, faiss.IndexPreTransform) else index


def _quiet_training(index, res: Resolved) -> list:
    """Let every product quantiser train on fewer than 39 points per centroid without faiss printing one line per
    sub-quantiser (`resolve` warns once). Returns the OPQ quantisers made here, to keep alive while training."""
    import faiss

    kept = []
    index = faiss.downcast_index(index)
    if isinstance(index, faiss.IndexPreTransform):
        for i in range(index.chain.size()):
            opq = faiss.downcast_VectorTransform(index.chain.at(i))
            if isinstance(opq, faiss.OPQMatrix):
                pq = faiss.ProductQuantizer(opq.d_out, opq.M, res.pq_bits)
                pq.cp.min_points_per_centroid = 1
                opq.pq = pq
                kept.append((opq, pq))
    inner = _inner(index)
    if hasattr(inner, "pq"):
        inner.pq.cp.min_points_per_centroid = 1
    return kept


def _sample(descriptors, count: int, pca=None) -> np.ndarray:
    """`count` evenly spaced references, through `pca` when given (read in batches of bounded size)."""
    picks = np.linspace(0, len(descriptors) - 1, count).round().astype(np.int64)
    if pca is None:
        return _rows(descriptors, picks)
    step = max(1, ADD_BATCH_BYTES // (4 * descriptors.shape[1]))
    return np.concatenate([pca.apply(_rows(descriptors, picks[i:i + step])) for i in range(0, count, step)])


@single_threaded()
def train_index(descriptors, params: IndexParams):
    """(empty trained index, Resolved) for `descriptors` (N x d, float32/16, memory-mapped is fine)."""
    import faiss

    n, dim = descriptors.shape
    if n == 0:
        raise UserError("no reference descriptors to index")
    res = resolve(params, n, dim)
    pca = fit_pca(_sample(descriptors, res.n_train_pca), res.pca_dim, res.whiten, res.rotate) \
        if res.pca_dim else None
    try:
        index = faiss.index_factory(res.pca_dim or dim, res.factory)
        if not index.is_trained:
            kept = _quiet_training(index, res)
            index.train(_sample(descriptors, res.n_train, pca))
            for opq, _pq in kept:
                opq.pq = None
    except RuntimeError as err:
        reason = re.split(r"\.cpp:\d+: ", str(err).splitlines()[0])[-1]
        raise UserError(f"--index {params.kind!r}: faiss cannot build {res.factory!r} ({reason})") from None
    if pca is not None:
        chain = faiss.downcast_index(index)   # a view: `index` keeps owning the object
        if isinstance(chain, faiss.IndexPreTransform):
            chain.prepend_transform(pca)
            pca.this.disown()                 # the chain (own_fields) deletes it
        else:
            index = faiss.IndexPreTransform(pca, index)
    set_search_params(index, params.nprobe, params.ef_search, strict=False)
    return index, res


@single_threaded()
def add_rows(index, descriptors, start: int, stop: int) -> None:
    """Encode references `start`..`stop` into `index` in batches of bounded size, with their row numbers as ids."""
    import faiss

    ivf = faiss.try_extract_index_ivf(index) is not None
    step = max(1, ADD_BATCH_BYTES // (4 * descriptors.shape[1]))
    for lo in range(start, stop, step):
        hi = min(stop, lo + step)
        batch = np.ascontiguousarray(descriptors[lo:hi], dtype=np.float32)
        if ivf:
            index.add_with_ids(batch, np.arange(lo, hi, dtype=np.int64))
        else:
            index.add(batch)


def memory_bytes(index, n: int) -> dict[str, int]:
    """Bytes the index holds: per reference (code, plus the id in IVF lists) and fixed (its trained parts)."""
    import faiss

    ivf = faiss.try_extract_index_ivf(index)
    per = ivf.code_size + 8 if ivf is not None else _inner(index).code_size
    fixed = faiss.serialize_index(index).size - per * index.ntotal
    return {"per_descriptor": int(per), "fixed": int(fixed), "total": int(per * n + fixed)}


def build_env() -> dict:
    """What the bits of a built index depend on besides its data and settings: the versions of faiss and numpy
    (`fit_pca`) and the thread count it was trained and filled at."""
    import faiss

    return {"faiss": faiss.__version__, "numpy": np.__version__, "threads": 1}


def index_info(res: Resolved, index, n: int) -> dict:
    """The JSON-able description of an index of `n` references."""
    return {"build_env": build_env(), "kind": res.kind, "factory": res.factory_full, "ivf": res.ivf, "dim": res.dim,
            "pca_dim": res.pca_dim,
            "n_train_pca": res.n_train_pca, "n_train": res.n_train, "rerank": res.rerank, "ntotal": n,
            "memory_bytes": memory_bytes(index, n)}


def build_index(descriptors, params: IndexParams):
    """(index, info) of `descriptors` in RAM (`vpr_night.shards` builds large ones on disk)."""
    index, res = train_index(descriptors, params)
    add_rows(index, descriptors, 0, len(descriptors))
    return index, index_info(res, index, len(descriptors))


def save_index(index, path: str | Path) -> None:
    import faiss

    try:
        with atomic_path(path) as tmp:
            faiss.write_index(index, str(tmp))
    except RuntimeError as err:  # faiss's writer failed: a full disk
        raise write_failed(path, err) from None


def read_index(path: str | Path, ivf: bool):
    """A saved index, memory-mapped (IVF lists or flat codes stay on disk until touched)."""
    import faiss

    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: index not found (run `vpr-night index` first)")
    try:
        return faiss.read_index(str(path), faiss.IO_FLAG_MMAP if ivf else faiss.IO_FLAG_MMAP_IFC)
    except RuntimeError as err:
        raise UserError(f"{path}: not a readable faiss index ({str(err).splitlines()[0]})") from None


def set_search_params(index, nprobe: int | None = None, ef_search: int | None = None, strict: bool = True) -> None:
    """Set IVF lists probed and HNSW search depth; with `strict`, a value the index has no use for is an error."""
    import faiss

    ivf = faiss.try_extract_index_ivf(index)
    graph = _inner(index) if ivf is None else faiss.downcast_index(ivf.quantizer)
    if nprobe is not None:
        if ivf is not None:
            ivf.nprobe = max(1, min(nprobe, ivf.nlist))
        elif strict:
            raise UserError(f"--nprobe {nprobe}: the index has no inverted lists")
    if ef_search is not None:
        if hasattr(graph, "hnsw"):
            graph.hnsw.efSearch = ef_search
        elif strict:
            raise UserError(f"--ef-search {ef_search}: the index has no HNSW graph")


def clamp_k(k: int, ntotal: int) -> int:
    """k limited to the database size, with a warning (Patch-NetVLAD #72/#73 crash on k > N instead)."""
    if k < 1:
        raise UserError(f"--top-k must be at least 1, got {k}")
    if k > ntotal:
        warnings.warn(f"--top-k {k} exceeds the {ntotal} references in the index; using {ntotal}", stacklevel=3)
        return ntotal
    return k


def _candidates(index, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """faiss's top k; queries whose probed IVF lists hold fewer than k references are searched again over all."""
    import faiss

    dist, idx = index.search(queries, k)
    incomplete = np.flatnonzero((idx < 0).any(axis=1))
    ivf = faiss.try_extract_index_ivf(index)
    if incomplete.size and ivf is not None:
        nprobe = ivf.nprobe
        ivf.nprobe = ivf.nlist
        dist[incomplete], idx[incomplete] = index.search(queries[incomplete], k)
        ivf.nprobe = nprobe
    return dist, idx


def search(index, queries: np.ndarray, k: int, rerank: int = 0, store=None) -> tuple[np.ndarray, np.ndarray]:
    """(Euclidean distances, reference indices), each queries x k, nearest first; k is clamped to the index.

    With `rerank` R > 0, the index's top max(R, k) are re-ordered by exact distances to `store` (the
    references' float descriptors, N x d, memory-mapped) and the first k kept."""
    from vpr_night.exact import check_store, rerank_exact

    k = clamp_k(k, index.ntotal)
    queries = np.ascontiguousarray(queries, dtype=np.float32)
    if queries.ndim != 2 or queries.shape[1] != index.d:
        raise UserError(f"queries of shape {queries.shape} for an index of dimension {index.d}")
    if rerank < 0:
        raise UserError(f"--rerank must be 0 (off) or positive, got {rerank}")
    if rerank:
        check_store(store, index.ntotal, index.d)
    dist, idx = _candidates(index, queries, max(k, min(rerank, index.ntotal)) if rerank else k)
    if rerank:
        dist, idx = rerank_exact(store, queries, idx, k)
    return np.sqrt(np.maximum(dist, 0.0)), idx

