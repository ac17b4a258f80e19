"""faiss indices over reference descriptors: exact `flat`, compressed `ivfpq` and `pca-flat`.

Memory per reference descriptor of dimension d (float32 in RAM; see `memory_bytes`):
- flat      IndexFlatL2, exact (the convention of every VPR toolkit): 4 d bytes (65,536-d conv5: 256 KiB).
- pca-flat  PCA to `pca_dim` (default 256) then IndexFlatL2: 4 pca_dim bytes (1 KiB), plus the d x pca_dim
            projection once (64 MiB for conv5).
- ivfpq     IVF with `nlist` lists (default 4 sqrt(N)) and residual product quantisation with `pq_m` codes of
            `pq_bits` bits (default 64 x 8 bits): pq_m bytes + an 8-byte id (72 B), plus the coarse centroids
            (4 nlist d) and the PQ codebooks (4 d 2^bits) once.
Distances are squared L2 inside faiss; `search` returns Euclidean distances (their square roots).
Training uses at most `max_train` references (and at most 1 GiB of them), sampled evenly.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from pathlib import Path

import numpy as np

from adfa.cli_tools import UserError
from adfa.fileio import atomic_path

INDEX_KINDS = ("flat", "ivfpq", "pca-flat")
_TRAIN_BYTES = 1 << 30
_ADD_BATCH_BYTES = 256 << 20


@dataclasses.dataclass(frozen=True)
class IndexParams:
    kind: str = "flat"
    pca_dim: int = 256
    pq_m: int = 64
    pq_bits: int = 8
    nlist: int | None = None
    nprobe: int = 32
    max_train: int = 10_000


@dataclasses.dataclass(frozen=True)
class Resolved:
    """The settings an index of `n` references of dimension `dim` actually uses (clamped to the data)."""
    kind: str
    dim: int
    n_train: int
    pca_dim: int = 0
    pq_m: int = 0
    pq_bits: int = 0
    nlist: int = 0
    nprobe: int = 0


def _largest_divisor_at_most(n: int, limit: int) -> int:
    return max(m for m in range(1, min(n, limit) + 1) if n % m == 0)


def resolve(params: IndexParams, n: int, dim: int) -> Resolved:
    """Clamp `params` to `n` references of dimension `dim`; warn where a requested value cannot be used."""
    if params.kind not in INDEX_KINDS:
        raise UserError(f"unknown index {params.kind!r}; choose one of {', '.join(INDEX_KINDS)}")
    n_train = min(n, params.max_train, max(1, _TRAIN_BYTES // (4 * dim)))
    if params.kind == "flat":
        return Resolved("flat", dim, 0)
    if params.kind == "pca-flat":
        pca_dim = min(params.pca_dim, dim, n_train)
        if pca_dim < params.pca_dim:
            warnings.warn(f"pca-flat: {pca_dim} components instead of {params.pca_dim} "
                          f"({n_train} training descriptors of dimension {dim})", stacklevel=2)
        return Resolved("pca-flat", dim, n_train, pca_dim=pca_dim)
    pq_m = _largest_divisor_at_most(dim, params.pq_m)
    pq_bits = min(params.pq_bits, int(math.log2(n_train))) if n_train > 1 else 1
    # faiss asks for >= 39 training points per centroid; fewer lists for small databases.
    nlist = params.nlist or round(4 * math.sqrt(n))
    nlist = int(max(1, min(nlist, n_train // 39 or 1)))
    if pq_bits < params.pq_bits:
        warnings.warn(f"ivfpq: {pq_bits}-bit codes instead of {params.pq_bits} ({n_train} training descriptors)",
                      stacklevel=2)
    elif n_train < 39 * 2**pq_bits:
        warnings.warn(f"ivfpq: {n_train} training descriptors for {2**pq_bits} PQ centroids (faiss advises "
                      f"{39 * 2**pq_bits}); codes may lose recall", stacklevel=2)
    return Resolved("ivfpq", dim, n_train, pq_m=pq_m, pq_bits=pq_bits, nlist=nlist,
                    nprobe=min(params.nprobe, nlist))


def memory_bytes(res: Resolved, n: int) -> dict[str, int]:
    """Bytes the index holds: per reference and fixed (trained parameters)."""
    if res.kind == "flat":
        per, fixed = 4 * res.dim, 0
    elif res.kind == "pca-flat":
        per, fixed = 4 * res.pca_dim, 4 * res.dim * (res.pca_dim + 1)
    else:
        per = math.ceil(res.pq_m * res.pq_bits / 8) + 8
        fixed = 4 * res.dim * (res.nlist + 2**res.pq_bits)
    return {"per_descriptor": per, "fixed": fixed, "total": per * n + fixed}


def _batches(descriptors: np.ndarray, rows: int):
    for start in range(0, len(descriptors), rows):
        yield np.ascontiguousarray(descriptors[start:start + rows], dtype=np.float32)


def fit_pca(sample: np.ndarray, k: int):
    """A trained faiss.PCAMatrix (no whitening) from `sample` (n x d), through the n x n Gram matrix when
    n < d: faiss's own training takes ~1 minute for 1,024 conv5 vectors, this a second."""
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
    pca = faiss.PCAMatrix(x.shape[1], k)
    faiss.copy_array_to_vector(mean.astype(np.float32), pca.mean)
    faiss.copy_array_to_vector((lam / max(1, len(x) - 1)).astype(np.float32), pca.eigenvalues)
    faiss.copy_array_to_vector(components.astype(np.float32).ravel(), pca.PCAMat)
    pca.prepare_Ab()
    pca.is_trained = True
    return pca


def build_index(descriptors: np.ndarray, params: IndexParams = IndexParams(), progress: bool = False):
    """Train (where needed) and fill an index over `descriptors` (N x d, float32/16, memory-mapped is fine).

    Returns (index, info) where info holds the resolved settings and memory use (JSON-able)."""
    import faiss
    from tqdm import tqdm

    n, dim = descriptors.shape
    if n == 0:
        raise UserError("no reference descriptors to index")
    res = resolve(params, n, dim)
    if res.kind == "flat":
        index = faiss.IndexFlatL2(dim)
    else:
        sample = np.ascontiguousarray(descriptors[np.linspace(0, n - 1, res.n_train).round().astype(np.int64)],
                                      dtype=np.float32)
        if res.kind == "pca-flat":
            index = faiss.IndexPreTransform(fit_pca(sample, res.pca_dim), faiss.IndexFlatL2(res.pca_dim))
        else:
            index = faiss.IndexIVFPQ(faiss.IndexFlatL2(dim), dim, res.nlist, res.pq_m, res.pq_bits)
            index.nprobe = res.nprobe
            # faiss prints one line per sub-quantizer when a codebook has < 39 points per centroid;
            # `resolve` warns once instead.
            index.pq.cp.min_points_per_centroid = 1
        index.train(sample)   # pca-flat: only the flat part, already trained
        del sample
    rows = max(1, _ADD_BATCH_BYTES // (4 * dim))
    for batch in tqdm(_batches(descriptors, rows), total=math.ceil(n / rows), desc=f"index {res.kind}",
                      unit="batch", disable=not progress):
        index.add(batch)
    info = {"kind": res.kind, **dataclasses.asdict(res), "ntotal": int(index.ntotal),
            "memory_bytes": memory_bytes(res, n)}
    return index, info


def save_index(index, path: str | Path) -> None:
    import faiss

    with atomic_path(path) as tmp:
        faiss.write_index(index, str(tmp))


def load_index(path: str | Path, nprobe: int | None = None):
    import faiss

    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: index not found (run `vpr-night index` first)")
    try:
        index = faiss.read_index(str(path))
    except RuntimeError as err:
        raise UserError(f"{path}: not a readable faiss index ({str(err).splitlines()[0]})") from None
    if nprobe is not None:
        _set_nprobe(index, nprobe)
    return index


def _set_nprobe(index, nprobe: int) -> None:
    import faiss

    ivf = faiss.try_extract_index_ivf(index)
    if ivf is not None:
        ivf.nprobe = min(nprobe, ivf.nlist)


def clamp_k(k: int, ntotal: int) -> int:
    """k limited to the database size, with a warning (Patch-NetVLAD #72/#73 crash on k > N instead)."""
    if k < 1:
        raise UserError(f"--top-k must be at least 1, got {k}")
    if k > ntotal:
        warnings.warn(f"--top-k {k} exceeds the {ntotal} references in the index; using {ntotal}", stacklevel=2)
        return ntotal
    return k


def search(index, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(Euclidean distances, reference indices), each queries x k, nearest first; k is clamped to the index.

    Queries for which an IVF index's probed lists hold fewer than k references are searched again over
    all lists, so every row is complete."""
    import faiss

    k = clamp_k(k, index.ntotal)
    queries = np.ascontiguousarray(queries, dtype=np.float32)
    dist, idx = index.search(queries, k)
    incomplete = np.flatnonzero((idx < 0).any(axis=1))
    ivf = faiss.try_extract_index_ivf(index)
    if incomplete.size and ivf is not None:
        nprobe = ivf.nprobe
        ivf.nprobe = ivf.nlist
        dist[incomplete], idx[incomplete] = index.search(queries[incomplete], k)
        ivf.nprobe = nprobe
    return np.sqrt(np.maximum(dist, 0.0)), idx
