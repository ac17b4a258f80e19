"""Recall against localisation radius (0-100 m, the paper's Fig. 5) and recall@1/5/10/20 at 25 m."""

from __future__ import annotations

from pathlib import Path

HELP = "recall versus GPS radius per method (PNG, CSV, JSON) and recall@1/5/10/20 at 25 m"


MAX_RADIUS_M = 10_000.0


def configure(parser) -> None:
    from adfa.core.cli import number
    from vpr_night.recall_summary import DEFAULT_MAX_RADIUS_M
    from vpr_night.significance import BOOTSTRAP_SAMPLES

    parser.add_argument("--methods", nargs="+", default=[], metavar="M",
                        help="methods queried in --workdir (default: every one with a matches.csv)")
    parser.add_argument("--matches", nargs="+", type=Path, default=[], metavar="FILE",
                        help="matches CSV files; the method's name is the file's stem")
    parser.add_argument("--max-radius", default=DEFAULT_MAX_RADIUS_M,
                        type=number(float, 0, MAX_RADIUS_M, low_open=True, why="one curve point per metre"))
    parser.add_argument("--baseline", metavar="M",
                        help="compare every other method with M: the difference of recall@1 at 25 m and its "
                             "95%% paired-bootstrap interval over the queries (default: md2-c5, the "
                             "unadapted encoder, when it is among the methods)")
    parser.add_argument("--bootstrap", type=number(int, 100, why="a 95% interval needs 100 samples"),
                        default=BOOTSTRAP_SAMPLES, metavar="N",
                        help="bootstrap samples of the queries behind the 95%% intervals")
    parser.add_argument("--workdir", type=Path, default=Path("runs/vpr"))
    parser.add_argument("--out", type=Path, help="receives recall_curve.png/.csv/.json (default: --workdir)")


def run(args) -> None:
    from vpr_night.cli_args import warnings_to_stderr
    from vpr_night.recall_summary import (
        MethodRecall,
        chance_source,
        check_same_frames,
        compare,
        comparison_line,
        matches_sources,
        pick_baseline,
        versus_single_image,
        write_recall_curve,
    )
    from vpr_night.recall_table import nest_variants, write_table

    methods = []
    with warnings_to_stderr("vpr-night recall-curve"):
        for name, path in matches_sources(args.workdir, args.methods, args.matches).items():
            methods.append(MethodRecall.read(name, path, args.max_radius, args.bootstrap))
    check_same_frames(methods)
    for method in methods:
        print(method.line)
    every = list(methods)   # a sequence row of a nested variant (METHOD+center+seqL) is compared with that variant
    methods, lines = nest_variants(methods, args.bootstrap)   # METHOD+center, +whiten, ... into METHOD
    baseline = pick_baseline(methods, args.baseline)
    if baseline is not None:  # recall@1 is always there: every query has a first rank
        for method in methods:
            if method is not baseline:
                method.summary["versus"] = compare(method, baseline, args.bootstrap)
                print(comparison_line(method, method.summary["versus"]))
    for line in [*lines, *versus_single_image(every, args.bootstrap)]:   # METHOD+seqL against METHOD
        print(line)
    with_chance = chance_source(methods)
    if with_chance is not None:
        print(f"random retrieval against {with_chance.chance[2]}: R@1 at 25 m "
              f"{100 * with_chance.summary['chance_recall_at_25m']:.1f}")
    out = args.out or args.workdir
    write_recall_curve(out, methods, args.max_radius, args.bootstrap)
    write_table(out, methods)
    print(f"recall curve -> {out / 'recall_curve.png'}, .csv, .json, .md")
