"""Query latency and memory of the place-recognition indices against database size, for conv5-size
descriptors (the paper's 512x8x16 = 65,536-d), and the recall@25 m the compressed indices lose.

Peer: exact IndexFlatL2, what every VPR toolkit uses (../shared/facts/vpr-conventions.md). Ratios are taken
within this one run. Where a database does not fit this machine (flat: 256 KiB per descriptor), the exact
index is measured up to `--flat-max` references and extrapolated linearly (its search is a linear scan);
such rows say so. The compressed indices are measured at every size: their trained parts (PCA from real
vectors, PQ codebooks, IVF centroids) are real, but the databases beyond what can be encoded here are
filled with random codes (random 256-d vectors for pca-flat; uniformly spread random PQ codes for ivfpq,
i.e. balanced lists): the search cost depends on the number of codes, not on their values.

    python -m benchmarks bench_index            # or: python -m benchmarks.bench_index --workdir runs/vpr
"""

from __future__ import annotations

import argparse
import math
import platform
import time
from pathlib import Path

import numpy as np

DIM = 65_536
K = 20
N_TRAIN = 1024   # real vectors for the PCA and the PQ codebooks (10 k-means iterations)


def _unit(rng, n, d):
    x = rng.standard_normal((n, d), dtype=np.float32)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return x


def _time_search(index, queries, repeats=3) -> float:
    index.search(queries[:2], K)                  # warm-up
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        index.search(queries, K)
        best = min(best, time.perf_counter() - start)
    return best / len(queries) * 1e3             # ms per query


def _pca_flat(rng, n, pca):
    import faiss

    flat = faiss.IndexFlatL2(pca.d_out)
    for start in range(0, n, 100_000):
        flat.add(rng.standard_normal((min(100_000, n - start), pca.d_out), dtype=np.float32))
    index = faiss.IndexPreTransform(pca, flat)
    return index, flat, 4 * pca.d_out * n + 4 * DIM * (pca.d_out + 1)


def _trained_pq(train, pq_m=64):
    import faiss

    pq = faiss.ProductQuantizer(DIM, pq_m, 8)
    pq.cp.min_points_per_centroid = 1
    pq.cp.niter = 10
    pq.train(train)
    return faiss.vector_to_array(pq.centroids)


def _ivfpq(rng, n, pq_centroids, pq_m=64, nprobe=32):
    import faiss

    nlist = max(1, round(4 * math.sqrt(n)))
    quantizer = faiss.IndexFlatL2(DIM)
    quantizer.add(_unit(rng, nlist, DIM))
    index = faiss.IndexIVFPQ(quantizer, DIM, nlist, pq_m, 8)
    faiss.copy_array_to_vector(pq_centroids, index.pq.centroids)
    index.is_trained = True
    index.precompute_table()
    codes_per_list = np.bincount(rng.integers(0, nlist, n), minlength=nlist)
    next_id = 0
    for lst, count in enumerate(codes_per_list):
        if count:
            codes = rng.integers(0, 256, (count, index.code_size), dtype=np.uint8)
            ids = np.arange(next_id, next_id + count, dtype=np.int64)
            index.invlists.add_entries(lst, int(count), faiss.swig_ptr(ids), faiss.swig_ptr(codes))
            next_id += count
    index.ntotal = n
    index.nprobe = min(nprobe, nlist)
    return index, quantizer, (pq_m + 8) * n + 4 * DIM * (nlist + 256), nlist


def latency_table(sizes, n_queries, flat_max, seed=0) -> list[str]:
    import faiss

    from vpr_night.index import fit_pca

    rng = np.random.default_rng(seed)
    queries = _unit(rng, n_queries, DIM)
    train = _unit(rng, N_TRAIN, DIM)
    pca, pq_centroids = fit_pca(train, 256), _trained_pq(train)
    rows = ["| references | index | memory | ms / query | vs flat (time) | vs flat (memory) | how |",
            "|---:|---|---:|---:|---:|---:|---|"]
    flat_ms_per_ref = None
    for n in sizes:
        flat_bytes = 4 * DIM * n
        if n <= flat_max:
            flat = faiss.IndexFlatL2(DIM)
            for start in range(0, n, 2000):
                flat.add(_unit(rng, min(2000, n - start), DIM))
            flat_ms = _time_search(flat, queries)
            flat_ms_per_ref = flat_ms / n
            how = "measured"
            del flat
        else:
            flat_ms = flat_ms_per_ref * n
            how = f"extrapolated from {flat_max:,} (does not fit in RAM)"
        rows.append(f"| {n:,} | flat | {flat_bytes / 2**20:,.0f} MiB | {flat_ms:.2f} | 1.00 | 1.00 | {how} |")
        index, _flat, pca_bytes = _pca_flat(rng, n, pca)
        ms = _time_search(index, queries)
        rows.append(f"| {n:,} | pca-flat 256 | {pca_bytes / 2**20:,.0f} MiB | {ms:.2f} | {flat_ms / ms:.1f}x "
                    f"faster | {flat_bytes / pca_bytes:.0f}x smaller | PCA from {N_TRAIN:,} vectors, random codes |")
        del index, _flat
        ivf, _quantizer, ivf_bytes, nlist = _ivfpq(rng, n, pq_centroids)
        ms = _time_search(ivf, queries)
        rows.append(f"| {n:,} | ivfpq {nlist} lists, 64 B, nprobe {ivf.nprobe} | {ivf_bytes / 2**20:,.0f} MiB | "
                    f"{ms:.2f} | {flat_ms / ms:.1f}x faster | {flat_bytes / ivf_bytes:.0f}x smaller | "
                    "random codes, balanced lists |")
        del ivf, _quantizer
    return rows


def recall_loss_table(workdir: Path) -> list[str]:
    """recall@1/5/20 at 25 m of flat vs the default compressed indices, from cached town descriptors."""
    import warnings

    import pandas as pd

    from vpr_night.index import IndexParams, build_index, search
    from vpr_night.recall import recall_at_n
    from vpr_night.store import load_descriptors

    rows = ["| method | refs x dim | index | R@1 | R@5 | R@20 | R@1 lost vs flat (points) |",
            "|---|---|---|---:|---:|---:|---:|"]
    found = sorted(p.parent.parent for p in workdir.glob("*/index/descriptors.npy")
                   if (p.parent.parent / "query" / "descriptors.npy").exists())
    for method_dir in found:
        refs, meta = load_descriptors(method_dir / "index")
        queries, _ = load_descriptors(method_dir / "query")
        ref_pos = pd.read_csv(method_dir / "index" / "frames.csv")[["northing", "easting"]].to_numpy()
        q_pos = pd.read_csv(method_dir / "query" / "frames.csv")[["northing", "easting"]].to_numpy()
        exact = None
        for kind in ("flat", "pca-flat", "ivfpq"):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                index, info = build_index(refs, IndexParams(kind=kind))
                _, idx = search(index, queries, K)
            errors = np.linalg.norm(ref_pos[idx] - q_pos[:, None], axis=2)
            r = recall_at_n(errors, (1, 5, 20), 25.0)
            exact = r[1] if exact is None else exact
            rows.append(f"| {method_dir.name} | {len(refs)} x {meta['dim']} | {kind} | {100 * r[1]:.1f} | "
                        f"{100 * r[5]:.1f} | {100 * r[20]:.1f} | {100 * (exact - r[1]):.1f} |")
    if not found:
        rows.append(f"| (no descriptors in {workdir}: run `vpr-night index` and `query` first) | | | | | | |")
    return rows


def main(argv: list[str] | None = None) -> None:
    import faiss

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1_000, 10_000, 100_000, 1_000_000])
    parser.add_argument("--queries", type=int, default=100)
    parser.add_argument("--flat-max", type=int, default=10_000, help="largest exact index built (RAM)")
    parser.add_argument("--workdir", type=Path, default=Path("runs/vpr"), help="cached town descriptors")
    args = parser.parse_args(argv or [])
    print("## Index: query latency and memory vs database size (65,536-d conv5 descriptors)\n")
    print(f"Command: `python -m benchmarks.bench_index --sizes {' '.join(map(str, args.sizes))}`; machine: "
          f"{platform.processor() or platform.machine()}, faiss {faiss.__version__}, "
          f"{faiss.omp_get_max_threads()} threads; {args.queries} queries, k = {K}; peer: exact IndexFlatL2.\n")
    print("\n".join(latency_table(args.sizes, args.queries, args.flat_max)))
    print(f"\n### Recall@25 m lost by the compressed indices (descriptors cached in `{args.workdir}`)\n")
    print("\n".join(recall_loss_table(args.workdir)))
    print()


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
