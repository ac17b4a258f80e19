"""Sequence matching (SeqSLAM, `vpr_night.sequence`) at city scale: milliseconds per query, exhaustive and through
each query frame's top-K candidates of a faiss index, and the recall@1 at 25 m the candidates lose against the
exhaustive sequence search, at each database size.

Data: the descriptors `bench_index` uses (`benchmarks.city_data`: a night town's real references and queries from
`--workdir`, real distractors from `--distractors`, perturbed copies up to each size). The database is in store
order (the town's references in time order, then each distractor traverse, then copies in their sources' order),
the queries in the town's order. Both searches run over all queries at once, as `vpr-night query --sequence`
does, with `--threads` threads (BLAS and faiss), and are reported as wall time over the number of queries; the
candidates' time is the faiss search of their index (built once per size, not timed) plus the sequence search.
Velocities: OpenSeqSLAM's 0.8-1.2 times the ratio of the town's GPS steps. Targets at 1e5 references, with
candidates: <= 20 ms/query on 2 threads and <= 1 point of recall@1 lost against the exhaustive sequence search.

    python -m benchmarks.bench_sequence --workdir runs/vpr --distractors runs/vpr-seed1 --sizes 10000 100000
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np

TARGET_MS, TARGET_LOSS = 20.0, 1.0


def _timed(call):
    start = time.perf_counter()
    result = call()
    return result, time.perf_counter() - start


def _row(n: int, search: str, ms: float | None, recall: float, exhaustive: float | None = None,
         same: float | None = None) -> str:
    cells = ["-" if ms is None else f"{ms:.2f}", f"{100 * recall:.1f}",
             "-" if exhaustive is None else f"{100 * (exhaustive - recall):.1f}",
             "-" if same is None else f"{100 * same:.1f}"]
    return f"| {n:,} | {search} | " + " | ".join(cells) + " |"


def measure(db, n: int, town, params, args) -> tuple[list[str], tuple[float, float]]:
    """The rows of one database size and (candidates' ms/query, points lost)."""
    import warnings

    from vpr_night.exact import exact_search
    from vpr_night.faiss_index import build_index, search
    from vpr_night.index_spec import IndexParams
    from vpr_night.recall import top1_recall
    from vpr_night.sequence_search import search_sequences

    store, positions, queries = db.store(n), db.positions[:n], town.queries
    stamps, query_stamps = np.arange(n), np.arange(len(queries))
    single = top1_recall(town.query_pos, positions, exact_search(store, queries, 1)[1])
    (_, full), full_s = _timed(lambda: search_sequences(store, stamps, queries, query_stamps, params, 1))
    exhaustive = top1_recall(town.query_pos, positions, full)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")              # settings lowered for small databases show in the factory
        index, info = build_index(store, IndexParams(kind=args.index))
    k = min(args.candidates, n)
    (_, near), faiss_s = _timed(lambda: search(index, queries, k, info["rerank"], store))
    (_, seq), seq_s = _timed(lambda: search_sequences(store, stamps, queries, query_stamps, params, 1, near))
    recall = top1_recall(town.query_pos, positions, seq)
    ms = 1e3 * (faiss_s + seq_s) / len(queries)
    rows = [_row(n, "single image, exact", None, single),
            _row(n, f"single image, `{info['factory']}`", None, top1_recall(town.query_pos, positions, near[:, :1])),
            _row(n, "exhaustive", 1e3 * full_s / len(queries), exhaustive),
            _row(n, f"top {k} of `{info['factory']}` ({1e3 * faiss_s / len(queries):.2f} ms faiss + "
                    f"{1e3 * seq_s / len(queries):.2f} ms sequence)", ms, recall, exhaustive,
                 float(np.mean(seq[:, 0] == full[:, 0])))]
    return rows, (ms, 100 * (exhaustive - recall))


def run(args) -> list[str]:
    import faiss
    from threadpoolctl import threadpool_limits

    from benchmarks.city_data import assemble, load_distractors, load_town
    from vpr_night.sequence import VELOCITY, SequenceParams
    from vpr_night.sequence_search import nominal_velocity

    town = load_town(args.workdir, args.method)
    if args.queries:
        town.queries, town.query_pos = town.queries[:args.queries], town.query_pos[:args.queries]
    distractors = load_distractors(args.distractors, args.method, town.meta)
    sizes = sorted(args.sizes)
    args.scratch.mkdir(parents=True, exist_ok=True)
    db = assemble(args.scratch, town, distractors, sizes[-1], args.seed)
    nominal = nominal_velocity(town.query_pos, town.ref_pos)
    params = SequenceParams(args.length, VELOCITY[0] * nominal, VELOCITY[1] * nominal).validate()
    lines = [f"Machine: {platform.processor() or platform.machine()}, faiss {faiss.__version__}, {args.threads} "
             f"thread(s); {len(town.queries)} real night queries of `{args.workdir}` ({args.method}, "
             f"{town.queries.shape[1]}-d); SeqSLAM L = {params.length}, velocity {params.v_min:.2f}-"
             f"{params.v_max:.2f} (moves {', '.join(map(str, params.moves()))}), R_window {params.window}.",
             "", "Databases (each a prefix of the next):", ""]
    lines += [f"- {n:,}: {db.composition(n)}" for n in sizes]
    lines += ["", "| references | search | ms/query | R@1 % | lost vs exhaustive (points) | same top-1 as "
                  "exhaustive % |", "|---:|---|---:|---:|---:|---:|"]
    previous = faiss.omp_get_max_threads()
    faiss.omp_set_num_threads(args.threads)
    try:
        with threadpool_limits(args.threads):
            for n in sizes:
                rows, last = measure(db, n, town, params, args)
                lines += rows
    finally:
        faiss.omp_set_num_threads(previous)
    checks = [(f"{last[0]:.2f} ms/query", last[0] <= TARGET_MS), (f"{last[1]:.1f} points lost", last[1] <= TARGET_LOSS)]
    lines += ["", f"Targets at {sizes[-1]:,} references with candidates (<= {TARGET_MS:g} ms/query, <= "
                  f"{TARGET_LOSS:g} point of recall@1 lost): " +
              ", ".join(f"{text} ({'met' if ok else 'missed'})" for text, ok in checks)]
    return lines


def main(argv: list[str] | None = None) -> None:
    from benchmarks.city_data import add_town_flags, report

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000])
    add_town_flags(parser, Path("runs/bench-sequence"), "the database store (4 d bytes per reference)")
    parser.add_argument("--length", type=int, default=10, help="L, query frames per sequence")
    parser.add_argument("--candidates", type=int, default=50, help="K, candidates per query frame")
    parser.add_argument("--index", default="city",
                        help="the preset or factory string giving the candidates (city: its top 100 re-ranked exactly)")
    parser.add_argument("--threads", type=int, default=2)
    report("Sequence matching at city scale: ms per query, exhaustive and through candidates", "bench_sequence",
           argv, parser.parse_args(argv or []), run)


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
