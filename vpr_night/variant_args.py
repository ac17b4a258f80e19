"""The flags of `vpr-night index` and `query` that make a variant of a method's results (`vpr_night.centering`,
`vpr_night.whitening`): --normalize, --mean-traverse, (index) --whiten-dims and (query) --day-queries, and the
descriptors they give."""

from __future__ import annotations

from vpr_night.centering import NORMALIZATIONS, variant_name

MEAN_TRAVERSES = {"index": "day-train", "query": "night-train"}   # each side's training frames


def add_variant_flags(parser, role: str) -> None:
    """--normalize (index: l2, center, whiten; query: also center-queries) and --mean-traverse; --whiten-dims
    (index), --day-queries (query)."""
    from adfa.core.cli import positive_int
    from vpr_night.whitening import WHITEN_DIMS

    parser.add_argument("--normalize", choices=[n for n in NORMALIZATIONS if role == "query" or n != "center-queries"],
                        default="l2", help="l2: the paper's L2-normalised descriptors; center: centred on the "
                                           "mean of --mean-traverse, then L2-normalised (<workdir>/<method>+center/)"
                        + ("; center-queries: on the queries' own mean (transductive, labelled so)"
                           if role == "query" else "")
                        + "; whiten: centred so, then PCA-whitened as fitted on the centred references "
                          "(--whiten-dims), then L2-normalised (<workdir>/<method>+whiten/)")
    parser.add_argument("--mean-traverse", metavar="NAME",
                        help=f"training traverse whose descriptors' mean centres this side under --normalize "
                             f"center or whiten (default: {MEAN_TRAVERSES[role]}; never the queries)")
    if role == "index":
        parser.add_argument("--whiten-dims", type=positive_int, metavar="K",
                            help=f"dimensions of --normalize whiten (default {WHITEN_DIMS}; at most the references "
                                 "less one, and their dimensions); query applies its index's whitening")
    if role == "query":
        parser.add_argument("--day-queries", action="store_true",
                            help="the queries are day images (a night traverse's day twin, e.g. "
                                 "night-query-by-day): described by day, written to <workdir>/<method>+day/, "
                                 "and recall-curve reports their R@1 as the method's ceiling")


def check_variant_flags(args) -> None:
    """Refuse flags that do not go together, before anything is described."""
    from adfa.core.errors import UserError

    if args.mean_traverse is not None and args.normalize not in ("center", "whiten"):
        raise UserError(f"--mean-traverse goes with --normalize center or whiten, not {args.normalize}")
    if getattr(args, "whiten_dims", None) is not None and args.normalize != "whiten":
        raise UserError(f"--whiten-dims goes with --normalize whiten, not {args.normalize}")
    if getattr(args, "day_queries", False) and args.normalize != "l2":
        raise UserError("--day-queries measures the ceiling under l2: leave out --normalize")


def open_indices(args) -> dict:
    """{method: its opened index}: --index-dir (one method), else <workdir>/<method>/index, or
    <workdir>/<method>+center/index for centred queries (+whiten/ for whitened ones)."""
    from adfa.core.errors import UserError
    from vpr_night import api

    if args.index_dir is not None and len(args.method) != 1:
        raise UserError("--index-dir names one index; pass a single --method")
    kind = args.normalize if args.normalize in ("l2", "whiten") else "center"
    return {method: api.open_index(args.index_dir or args.workdir / variant_name(method, kind) / "index",
                                   args.nprobe, args.ef_search) for method in args.method}


def describe_side(args, extractor, frames, role: str, config, ctx, dtype: str, index=None):
    """`frames`' descriptors for `role` ("index": day references, "query"): described into <workdir>/<method>/
    (<method>+day/ for --day-queries) and, under --normalize center / center-queries / whiten, centred (and
    whitened) into the variant's folder on the mean of --mean-traverse's descriptors (cached in
    <workdir>/<method>/mean-<traverse>/)."""
    from vpr_night import api
    from vpr_night.cli_args import traverse_frames_for

    method, day = extractor.conf["method"], getattr(args, "day_queries", False)
    domain = "day" if role == "index" or day else "night"
    raw = api.describe(extractor, frames, args.workdir / variant_name(method, day=day) / role, domain=domain,
                       context=ctx, settings=config, dtype=dtype, index=index)
    if args.normalize == "l2":
        return raw
    mean_of = None   # center-queries: the queries' own
    if args.normalize in ("center", "whiten"):
        train = traverse_frames_for(args, args.mean_traverse or MEAN_TRAVERSES[role], config)
        mean_of = api.describe(extractor, train, args.workdir / method / f"mean-{train.name}", domain=domain,
                               context=ctx, settings=config)
    folder = args.workdir / variant_name(method, args.normalize) / role
    if args.normalize == "whiten":
        return api.whiten(raw, mean_of, folder, dims=getattr(args, "whiten_dims", None), index=index, dtype=dtype)
    return api.center(raw, mean_of, folder, index=index, dtype=dtype)
