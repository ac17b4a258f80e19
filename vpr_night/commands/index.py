"""Describe the reference traverse and build a faiss index per method (`<workdir>/<method>/index/`)."""

from __future__ import annotations

HELP = "describe a reference (day) traverse and build its faiss index, per method"


def configure(parser) -> None:
    from adfa.core.cli import positive_int
    from vpr_night.cli_args import add_common
    from vpr_night.index_spec import PRESETS, IndexParams
    from vpr_night.variant_args import add_variant_flags

    add_common(parser)
    add_variant_flags(parser, "index")
    defaults = IndexParams()
    presets = "; ".join(f"{name}: {factory}" for name, (factory, _) in PRESETS.items())
    parser.add_argument("--index", default=defaults.kind, metavar="KIND",
                        help=f"a preset ({presets}; {{nlist}} = 4 sqrt(N)) or any faiss factory string, "
                             "e.g. 'OPQ64,IVF4096_HNSW32,PQ64'")
    parser.add_argument("--max-train", type=positive_int, default=defaults.max_train,
                        help="training references per stage (and at most 1 GiB of them)")
    parser.add_argument("--shard-size", type=positive_int, metavar="N",
                        help="references per shard of the resumable build (default: 1 GiB of descriptors)")
    parser.add_argument("--nprobe", type=positive_int, default=defaults.nprobe,
                        help="IVF lists searched (query default)")
    parser.add_argument("--ef-search", type=positive_int, default=defaults.ef_search,
                        help="HNSW search depth (query default)")
    parser.add_argument("--float16", action="store_true", help="store descriptors as float16 (half the disk)")


def run(args) -> None:
    from adfa.core.locks import locked
    from vpr_night.index_spec import IndexParams
    from vpr_night.variant_args import check_variant_flags

    check_variant_flags(args)
    params = IndexParams(kind=args.index, max_train=args.max_train, nprobe=args.nprobe,   # refused before the
                         ef_search=args.ef_search)                                         # workdir is touched
    with locked(args.workdir, wait=args.wait):
        _run(args, params)


def _run(args, params) -> None:
    from vpr_night import api
    from vpr_night.cli_args import context, frames_for, report_skipped, vpr_config, warnings_to_stderr
    from vpr_night.describe import save_descriptors
    from vpr_night.variant_args import describe_side

    config = vpr_config(args)
    frames = frames_for(args, "database", config)
    ctx = context(args, config)
    sampled = "" if args.dataset == "vpr-folder" else f" (every ~{config.spacing_m:g} m)"
    print(f"references: {len(frames)} frames of {frames.source}{sampled}")
    for method in args.method:
        refs = describe_side(args, api.load_extractor(api.method_conf(method), ctx), frames, "index", config, ctx,
                             "float16" if args.float16 else "float32")
        folder = refs.folder
        if args.save_descriptors:
            save_descriptors(folder.parent / "database_descriptors.npy", refs.array)
        with warnings_to_stderr("vpr-night index"):
            info = api.build_index(refs, params, args.shard_size)
        mem, meta = info["memory_bytes"], refs.meta
        print(f"{folder.parent.name}: {meta['count']} x {meta['dim']} descriptors ({meta['weights']}); {info['kind']} "
              f"index {info['factory']}, {mem['per_descriptor']} B/descriptor + {mem['fixed']} B -> {folder}")
    report_skipped(args, frames)
