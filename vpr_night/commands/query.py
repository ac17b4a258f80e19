"""Describe the query traverse, search each method's index, write `<workdir>/<variant>/matches.csv`."""

from __future__ import annotations

from pathlib import Path

HELP = "describe a query (night) traverse and retrieve its nearest references, per method"


def configure(parser) -> None:
    from adfa.core.cli import nonnegative_int, positive_int
    from vpr_night.cli_args import add_common, add_sequence_flags
    from vpr_night.preds import add_picture_flags
    from vpr_night.variant_args import add_variant_flags

    add_common(parser)
    add_variant_flags(parser, "query")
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
    parser.add_argument("--float16", action="store_true", help="store query descriptors as float16")
    add_sequence_flags(parser)
    add_picture_flags(parser)


def run(args) -> None:
    from adfa.core.locks import locked

    with locked(args.workdir, wait=args.wait):
        _run(args)


def _run(args) -> None:
    from vpr_night import api
    from vpr_night.cli_args import context, frames_for, report_skipped, sequence_flags, vpr_config, warnings_to_stderr
    from vpr_night.describe import save_descriptors
    from vpr_night.plots import match_grid
    from vpr_night.preds import preds_count, save_preds
    from vpr_night.query_notes import compression_note, sequence_note
    from vpr_night.variant_args import check_variant_flags, describe_side, open_indices

    check_variant_flags(args)
    sequence, strips = sequence_flags(args), preds_count(args)   # checked before describing anything
    config = vpr_config(args)
    frames = frames_for(args, "queries", config)
    ctx = context(args, config)
    print(f"queries: {len(frames)} frames of {frames.source}")
    indices = open_indices(args)   # every one, before any writes
    results = {}
    for method, index in indices.items():
        extractor = api.load_extractor(api.method_conf(method), ctx)
        with warnings_to_stderr("vpr-night query"):
            queries = describe_side(args, extractor, frames, "query", config, ctx,
                                    "float16" if args.float16 else "float32", index)
            top_k = config.top_k if args.top_k is None else args.top_k
            found = [(matches := api.search(index, queries, top_k, args.rerank), compression_note)]
            if sequence:
                found.append((api.search_sequences(index, queries, top_k=top_k, rerank=args.rerank, **sequence),
                              sequence_note))
        frames = queries.frames   # in the references' UTM zone (vpr_night.zones)
        if args.save_descriptors:
            save_descriptors(queries.folder.parent / "queries_descriptors.npy", queries.array)
        for each, note in found:
            out = each.save(args.workdir / each.record["method"] / "matches.csv")
            print(f"{each.record['method']}: {len(frames)} queries x {each.neighbours.shape[1]} references -> {out} "
                  f"({note(index, queries, each, args.skip_exact)})")
            if strips:
                save_preds(each, queries, index, strips, out.parent / "preds", args.only_wrong)
        results[method] = (index.info, index.refs, matches.neighbours[:, 0])
    if args.save_matches:
        path = match_grid(frames, results, args.save_matches, ctx.size, args.workdir / "matches.png")
        print(f"match grid -> {path}")
    report_skipped(args, frames)
