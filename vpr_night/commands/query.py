"""Describe the query traverse, search each method's index, write `<workdir>/<method>/matches.csv`."""

from __future__ import annotations

from pathlib import Path

HELP = "describe a query (night) traverse and retrieve its nearest references, per method"


def configure(parser) -> None:
    from adfa.cli_tools import nonnegative_int, positive_int
    from vpr_night.cli_args import add_common

    add_common(parser)
    parser.add_argument("--top-k", type=positive_int, help="references per query (profile: 20, for recall@20)")
    parser.add_argument("--index-dir", type=Path, help="an index folder (default <workdir>/<method>/index); "
                                                       "needs a single --method")
    parser.add_argument("--nprobe", type=positive_int, help="IVF lists searched (default: the index's)")
    parser.add_argument("--ef-search", type=positive_int, help="HNSW search depth (default: the index's)")
    parser.add_argument("--rerank", type=nonnegative_int, metavar="K",
                        help="re-rank the index's top K exactly from the memory-mapped reference descriptors "
                             "(default: the preset's, e.g. 100 for city; 0: off)")
    parser.add_argument("--skip-exact", action="store_true",
                        help="do not search exactly to print the recall a compressed index loses")
    parser.add_argument("--save-matches", type=nonnegative_int, default=0, metavar="N",
                        help="draw N queries with their ground truth and each method's top match "
                             "(<workdir>/matches.png, green within 25 m, red beyond)")
    parser.add_argument("--float16", action="store_true", help="store query descriptors as float16")
    add_sequence_flags(parser)


def add_sequence_flags(parser) -> None:
    """--sequence L and its settings (`vpr_night.sequence`: SeqSLAM with OpenSeqSLAM's defaults)."""
    from adfa.cli_tools import nonnegative_int, positive_float, positive_int
    from vpr_night.sequence import VELOCITY, WINDOW
    from vpr_night.sequence_search import CANDIDATES, EXHAUSTIVE_MAX

    parser.add_argument("--sequence", type=positive_int, metavar="L",
                        help="also match sequences (SeqSLAM): score each query by the best straight trajectory "
                             "through the contrast-normalised distances of the L query frames ending at it (fewer "
                             "for the first L-1 queries); writes <workdir>/<method>+seqL/matches.csv")
    parser.add_argument("--sequence-velocity", type=positive_float, nargs=2, metavar=("VMIN", "VMAX"),
                        help=f"reference frames per query frame (default: OpenSeqSLAM's {VELOCITY[0]:g}-"
                             f"{VELOCITY[1]:g} times the ratio of the traverses' median GPS steps, 1 at the same "
                             "spacing)")
    parser.add_argument("--sequence-window", type=positive_int, metavar="R",
                        help=f"references of the local contrast normalisation (default: R_window = {WINDOW})")
    parser.add_argument("--sequence-candidates", type=nonnegative_int, metavar="K",
                        help="search only the trajectories through each query frame's top K references of the "
                             f"index (default: exhaustive up to {EXHAUSTIVE_MAX:,} references, else {CANDIDATES}; "
                             "0: exhaustive); prints what that loses against the exhaustive search unless "
                             "--skip-exact")


def run(args) -> None:
    from adfa.locks import locked

    with locked(args.workdir, wait=args.wait):
        _run(args)


def _run(args) -> None:
    from adfa.cli_tools import UserError
    from vpr_night import api
    from vpr_night.cli_args import context, frames_for, report_skipped, vpr_config, warnings_to_stderr
    from vpr_night.describe import save_descriptors
    from vpr_night.sequence import VELOCITY, WINDOW, SequenceParams

    if args.index_dir is not None and len(args.method) != 1:
        raise UserError("--index-dir names one index; pass a single --method")
    given = [flag for flag in ("velocity", "window", "candidates") if getattr(args, f"sequence_{flag}") is not None]
    if given and args.sequence is None:
        raise UserError(f"--sequence-{given[0]} needs --sequence L")
    if args.sequence:   # checked before describing anything
        SequenceParams(args.sequence, *(args.sequence_velocity or VELOCITY), args.sequence_window or WINDOW).validate()
    config = vpr_config(args)
    frames = frames_for(args, "queries", config)
    ctx = context(args, config)
    print(f"queries: {len(frames)} frames of {frames.source}")
    indices = {method: api.open_index(args.index_dir or args.workdir / method / "index", args.nprobe,
                                      args.ef_search) for method in args.method}   # every one, before any writes
    results = {}
    for method, index in indices.items():
        extractor = api.load_extractor(api.method_conf(method), ctx)
        with warnings_to_stderr("vpr-night query"):
            queries = api.describe(extractor, frames, args.workdir / method / "query", domain="night", context=ctx,
                                   settings=config, dtype="float16" if args.float16 else "float32", index=index)
        frames = queries.frames   # in the references' UTM zone (vpr_night.zones)
        if args.save_descriptors:
            save_descriptors(args.workdir / method / "queries_descriptors.npy", queries.array)
        top_k = config.top_k if args.top_k is None else args.top_k
        with warnings_to_stderr("vpr-night query"):
            matches = api.search(index, queries, top_k, args.rerank)
            if args.sequence:
                sequences = api.search_sequences(index, queries, args.sequence, top_k, args.sequence_candidates,
                                                 args.sequence_velocity, args.sequence_window, args.rerank)
        out = matches.save(args.workdir / method / "matches.csv")
        print(f"{method}: {len(frames)} queries x {matches.neighbours.shape[1]} references -> {out} "
              f"({_recall_note(index, queries, matches, args.skip_exact)})")
        if args.sequence:
            name = sequences.record["method"]
            out = sequences.save(args.workdir / name / "matches.csv")
            print(f"{name}: {len(frames)} queries x {sequences.neighbours.shape[1]} references -> {out} "
                  f"({_sequence_note(index, queries, sequences, args)})")
        results[method] = (index.info, index.refs, matches.neighbours[:, 0])
    if args.save_matches:
        from vpr_night.plots import match_grid

        path = match_grid(frames, results, args.save_matches, ctx.size, args.workdir / "matches.png")
        print(f"match grid -> {path}")
    report_skipped(args, frames)


def _recall_note(index, queries, matches, skip_exact: bool) -> str:
    """recall@1 at 25 m of the matches and, for a compressed index, what exact search gives and it loses."""
    from vpr_night.exact import exact_search
    from vpr_night.recall import top1_recall

    info, rerank = index.info, matches.record["rerank"]
    ref_pos = index.refs[["northing", "easting"]].to_numpy()
    r1 = top1_recall(queries.frames.positions, ref_pos, matches.neighbours)
    note = f"recall@1 at 25 m: {100 * r1:.1f}% with {info['kind']}" + (f", rerank {rerank}" if rerank else "")
    if info["factory"] != "Flat" and not skip_exact:
        exact = top1_recall(queries.frames.positions, ref_pos, exact_search(index.store, queries.array, 1)[1])
        note += f"; exact: {100 * exact:.1f}%, lost {100 * (exact - r1):.1f} points"
    return note


def _sequence_note(index, queries, sequences, args) -> str:
    """recall@1 at 25 m of the sequence matches, their settings and, searched through candidates, what the
    exhaustive sequence search gives and they lose."""
    from vpr_night import api
    from vpr_night.recall import top1_recall

    seq = sequences.record["sequence"]
    ref_pos = index.refs[["northing", "easting"]].to_numpy()
    r1 = top1_recall(queries.frames.positions, ref_pos, sequences.neighbours)
    note = (f"recall@1 at 25 m: {100 * r1:.1f}% with SeqSLAM L={seq['length']}, velocity {seq['velocity'][0]:.2f}-"
            f"{seq['velocity'][1]:.2f} (moves {', '.join(map(str, seq['moves']))}), window {seq['window']}, "
            f"candidates {seq['candidates']}")
    if seq["candidates"] != "all" and not args.skip_exact:
        exhaustive = api.search_sequences(index, queries, seq["length"], 1, 0, tuple(seq["velocity"]), seq["window"])
        exact = top1_recall(queries.frames.positions, ref_pos, exhaustive.neighbours)
        note += f"; exhaustive: {100 * exact:.1f}%, lost {100 * (exact - r1):.1f} points"
    return note
