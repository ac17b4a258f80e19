"""Describe the reference traverse and build a faiss index per method (`<workdir>/<method>/index/`)."""

from __future__ import annotations

HELP = "describe a reference (day) traverse and build its faiss index, per method"


def configure(parser) -> None:
    from adfa.cli_tools import positive_int
    from vpr_night.options import add_common

    add_common(parser)
    parser.add_argument("--index", choices=("flat", "ivfpq", "pca-flat"), default="flat",
                        help="flat: exact IndexFlatL2, 4d bytes/descriptor; pca-flat: PCA to --pca-dim then "
                             "flat, 4*pca_dim bytes; ivfpq: IVF + PQ, --pq-m bytes (+8 for the id)")
    parser.add_argument("--pca-dim", type=positive_int, default=256)
    parser.add_argument("--pq-m", type=positive_int, default=64, help="PQ sub-quantisers (bytes per code at 8 bits)")
    parser.add_argument("--nlist", type=positive_int, help="IVF lists (default 4 sqrt(N), fewer for small databases)")
    parser.add_argument("--nprobe", type=positive_int, default=32)
    parser.add_argument("--float16", action="store_true", help="store descriptors as float16 (half the disk)")


def run(args) -> None:
    from adfa.locks import locked

    with locked(args.workdir, wait=args.wait):
        _run(args)


def _run(args) -> None:
    from vpr_night.confs import make_extractor
    from vpr_night.describe import describe, save_descriptors
    from vpr_night.index import IndexParams
    from vpr_night.indexing import build_method_index
    from vpr_night.options import context, frames_for, vpr_config, warnings_to_stderr

    config = vpr_config(args)
    frames = frames_for(args, "database", config)
    ctx = context(args, config)
    params = IndexParams(kind=args.index, pca_dim=args.pca_dim, pq_m=args.pq_m, nlist=args.nlist,
                         nprobe=args.nprobe)
    sampled = "" if args.dataset == "vpr-folder" else f" (every ~{config.spacing_m:g} m)"
    print(f"references: {len(frames)} frames of {frames.source}{sampled}")
    for method in args.method:
        folder = args.workdir / method / "index"
        extractor = make_extractor(method, ctx)
        descriptors, meta = describe(frames, extractor, "day", folder, ctx.size, config.batch_size,
                                     "float16" if args.float16 else "float32")
        if args.save_descriptors:
            save_descriptors(args.workdir / method / "database_descriptors.npy", descriptors)
        with warnings_to_stderr("vpr-night index"):
            info = build_method_index(folder, descriptors, meta, params)
        mem = info["memory_bytes"]
        print(f"{method}: {meta['count']} x {meta['dim']} descriptors ({meta['weights']}); {info['kind']} index, "
              f"{mem['per_descriptor']} B/descriptor + {mem['fixed']} B -> {folder}")
