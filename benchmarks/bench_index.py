"""City-scale place-recognition index: query latency (median, p99), bytes per reference, build time, peak RSS
and the recall@1 at 25 m each index kind loses against the exact one, at each database size, in one run; also
the share of queries whose top-1 reference is the exact search's, which stays informative where the distractors
pull recall itself near zero.

Data (`benchmarks.city_data`): the real reference and query descriptors of a night town (`--workdir`, as
`vpr-night index` and `query` left them), real distractors from towns of other seeds (`--distractors`), then
perturbed copies of those up to each size; the output says how many of each. Every kind is built with the
toolkit's own resumable sharded build in a fresh process (so its peak RSS is its own), then memory-mapped and
queried one query at a time with `--threads` threads, re-ranking where its preset does. Peak RSS is the build
and query process's maximum resident set, with its growth over the same process idle after its imports (the
store is memory-mapped: pages of it read count while resident). The exact index is built
up to `--exact-max` references; beyond, its latency is extrapolated linearly (a linear scan) and its recall
comes from the blocked exact search every size uses as ground truth. Targets at 1e6 references:
<= 10 ms/query median with 2 threads, <= 64 B/reference, <= 1 point of recall@1 lost.

    python -m benchmarks.bench_index --workdir runs/vpr --distractors runs/vpr-seed1 runs/vpr-seed2 \\
        --sizes 10000 100000 1000000
"""

from __future__ import annotations

import argparse
import platform
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from vpr_night.index_spec import PRESETS

KINDS = tuple(name for name in PRESETS if name != "flat")  # every preset once ("flat" is "exact")
TARGET_MS, TARGET_BYTES, TARGET_LOSS = 10.0, 64, 1.0


def peak_rss() -> int:
    """Bytes: this process's peak resident set (Linux VmHWM; unlike ru_maxrss, not inherited from the parent
    that spawned it)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    raise RuntimeError("no VmHWM in /proc/self/status")


def measure(store_path: str, n: int, kind: str, out: str, queries: np.ndarray, threads: int) -> dict:
    """Build `kind` over the first `n` rows of the store, then time each query alone with `threads` threads (run in
    a fresh process; the build itself is single-threaded, `vpr_night.faiss_index`)."""
    import warnings

    from adfa.core.threads import faiss_threads
    from vpr_night.faiss_index import IndexParams, read_index, search
    from vpr_night.shards import build_sharded

    with faiss_threads(threads), warnings.catch_warnings():
        warnings.simplefilter("ignore")      # settings lowered for small databases show in the factory column
        idle_rss = peak_rss()
        store = np.load(store_path, mmap_mode="r")[:n]
        start = time.perf_counter()
        _, info = build_sharded(Path(out), store, IndexParams(kind=kind), f"{store_path}:{n}", log=lambda m: None)
        build_s = time.perf_counter() - start
        index = read_index(out, info["ivf"])
        search(index, queries[:1], 1, info["rerank"], store)            # warm-up
        times, top1 = [], []
        for query in queries:
            start = time.perf_counter()
            top1.append(search(index, query[None], 1, info["rerank"], store)[1][0, 0])
            times.append(time.perf_counter() - start)
    Path(out).unlink()
    return {"info": info, "build_s": build_s, "ms": 1e3 * np.array(times), "top1": np.array(top1),
            "idle_rss": idle_rss, "peak_rss": peak_rss()}


def _in_fresh_process(*args) -> dict:
    with ProcessPoolExecutor(1, mp_context=get_context("spawn")) as pool:
        return pool.submit(measure, *args).result()


def _row(n: int, kind: str, result: dict, recall: float, exact_recall: float, agree: float, how: str) -> str:
    info, ms = result["info"], result["ms"]
    mem = info["memory_bytes"]
    build = f"{result['build_s']:.1f}" if "build_s" in result else "-"
    rss = f"{result['peak_rss'] / 2**20:,.0f} (+{(result['peak_rss'] - result['idle_rss']) / 2**20:,.0f})" \
        if "peak_rss" in result else "-"
    return (f"| {n:,} | {kind} | `{info['factory']}` | {info['rerank'] or '-'} | {mem['per_descriptor']:,} | "
            f"{mem['fixed'] / 2**20:,.1f} | {build} | {rss} | {np.median(ms):.2f} | {np.percentile(ms, 99):.2f} | "
            f"{100 * recall:.1f} | {100 * (exact_recall - recall):.1f} | {100 * agree:.1f} | {how} |")


def _is_exact(kind: str) -> bool:
    return PRESETS.get(kind, (kind, 0))[0] == "Flat"


def _extrapolated_exact(measured: dict, n_measured: int, n: int, dim: int) -> dict:
    return {"info": {**measured["info"], "memory_bytes": {"per_descriptor": 4 * dim, "fixed": 0}},
            "ms": measured["ms"] * n / n_measured}


def _targets(n: int, results: dict[str, tuple[dict, float]]) -> list[str]:
    lines = [f"Targets at {n:,} references (<= {TARGET_MS:g} ms median, <= {TARGET_BYTES} B/reference, "
             f"<= {TARGET_LOSS:g} point of recall@1 lost):", ""]
    for kind, (result, loss) in results.items():
        ms, per = float(np.median(result["ms"])), result["info"]["memory_bytes"]["per_descriptor"]
        checks = [(f"{ms:.2f} ms", ms <= TARGET_MS), (f"{per} B", per <= TARGET_BYTES),
                  (f"{loss:.1f} points lost", loss <= TARGET_LOSS)]
        lines.append(f"- {kind}: " + ", ".join(f"{text} ({'met' if ok else 'missed'})" for text, ok in checks))
    return lines


def _plot(points: list[tuple[str, int, float, float]], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from adfa.core.fileio import save_figure

    fig, ax = plt.subplots(figsize=(7, 4.5))
    sizes = sorted({n for _, n, _, _ in points})
    markers = dict(zip(sizes, "os^Dv", strict=False))
    for i, kind in enumerate(dict.fromkeys(k for k, _, _, _ in points)):
        mine = [(n, ms, loss) for k, n, ms, loss in points if k == kind]
        ax.plot([ms for _, ms, _ in mine], [loss for _, _, loss in mine], color=f"C{i}", lw=1, label=kind)
        for n, ms, loss in mine:
            ax.scatter(ms, loss, color=f"C{i}", marker=markers.get(n, "o"), zorder=3)
    for n in sizes:
        ax.scatter([], [], color="gray", marker=markers.get(n, "o"), label=f"{n:,} refs")
    ax.axhline(TARGET_LOSS, color="gray", ls=":", lw=1)
    ax.axvline(TARGET_MS, color="gray", ls=":", lw=1)
    ax.set_xscale("log")
    ax.set_xlabel("median query latency (ms, one query at a time)")
    ax.set_ylabel("recall@1 at 25 m lost vs exact (points)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


def run(args) -> list[str]:
    import faiss

    from benchmarks.city_data import assemble, load_distractors, load_town
    from vpr_night.exact import exact_search
    from vpr_night.recall import top1_recall

    town = load_town(args.workdir, args.method)
    distractors = load_distractors(args.distractors, args.method, town.meta)
    sizes = sorted(args.sizes)
    args.scratch.mkdir(parents=True, exist_ok=True)
    db = assemble(args.scratch, town, distractors, sizes[-1], args.seed)
    queries, query_pos = town.queries[:args.queries], town.query_pos[:args.queries]
    dim = queries.shape[1]
    lines = [f"Machine: {platform.processor() or platform.machine()}, faiss {faiss.__version__}, {args.threads} "
             f"thread(s); {len(queries)} real night queries of `{args.workdir}` ({args.method}, {dim}-d), k = 1; "
             f"copies' noise norm {db.noise_norm:.3f} (half the median nearest-neighbour distance of their sources).",
             "", "Databases (each a prefix of the next):", ""]
    lines += [f"- {n:,}: {db.composition(n)}" for n in sizes]
    lines += ["", "| references | index | factory | rerank | B/ref | fixed MiB | build s | peak RSS MiB (over idle) "
                  "| median ms | p99 ms | R@1 % | lost vs exact (points) | same top-1 as exact % | how |",
              "|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    points, exact_run, last = [], None, {}
    for n in sizes:
        store = db.store(n)
        exact_top1 = exact_search(store, queries, 1)[1]
        exact_recall = top1_recall(query_pos, db.positions[:n], exact_top1)
        for kind in args.kinds:
            how = "measured"
            if _is_exact(kind) and n > args.exact_max:
                if exact_run is None:
                    continue
                result, how = _extrapolated_exact(exact_run[1], exact_run[0], n, dim), \
                    f"extrapolated from {exact_run[0]:,}; recall from the blocked exact search"
                recall, agree = exact_recall, 1.0
            else:
                result = _in_fresh_process(str(db.path), n, kind, str(args.scratch / f"{n}-{len(points)}.faiss"),
                                           queries, args.threads)
                recall = top1_recall(query_pos, db.positions[:n], result["top1"][:, None])
                agree = float(np.mean(result["top1"] == exact_top1[:, 0]))
                if _is_exact(kind):
                    exact_run = (n, result)
            loss = 100 * (exact_recall - recall)
            lines.append(_row(n, kind, result, recall, exact_recall, agree, how))
            points.append((kind, n, float(np.median(result["ms"])), loss))
            last[kind] = (result, loss)
    lines += [""] + _targets(sizes[-1], last)
    _plot(points, args.plot, f"{args.method} night-town descriptors + distractors; {args.threads} thread(s)")
    lines += ["", f"Plot: `{args.plot}` (recall lost against median latency, per kind and size)."]
    return lines


def main(argv: list[str] | None = None) -> None:
    import faiss

    from benchmarks.city_data import add_town_flags, report

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    parser.add_argument("--kinds", nargs="+", default=list(KINDS), help="presets or faiss factory strings")
    add_town_flags(parser, Path("runs/bench-index"),
                   "the database store (4 d bytes per reference) and the indices being built")
    parser.add_argument("--exact-max", type=int, default=100_000, help="largest exact index built")
    parser.add_argument("--threads", type=int, default=faiss.omp_get_max_threads())
    parser.add_argument("--plot", type=Path, default=Path("docs/images/index-recall-latency.png"))
    report("Place-recognition index at city scale: latency, memory and recall lost vs exact", "bench_index", argv,
           parser.parse_args(argv or []), run)


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
