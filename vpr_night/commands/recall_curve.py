"""Recall against localisation radius (0-100 m, the paper's Fig. 5) and recall@1/5/10/20 at 25 m."""

from __future__ import annotations

from pathlib import Path

HELP = "recall versus GPS radius per method (PNG, CSV, JSON) and recall@1/5/10/20 at 25 m"


def configure(parser) -> None:
    parser.add_argument("--methods", nargs="+", default=[], metavar="M",
                        help="methods queried in --workdir (default: every one with a matches.csv)")
    parser.add_argument("--matches", nargs="+", type=Path, default=[], metavar="FILE",
                        help="matches CSV files; the method's name is the file's stem")
    parser.add_argument("--max-radius", type=float, default=100.0)
    parser.add_argument("--workdir", type=Path, default=Path("runs/vpr"))
    parser.add_argument("--out", type=Path, help="receives recall_curve.png/.csv/.json (default: --workdir)")


def _sources(args) -> dict[str, tuple[Path, dict]]:
    from adfa.cli_tools import UserError
    from adfa.fileio import read_json

    methods = args.methods
    if not methods and not args.matches:
        methods = sorted(p.parent.name for p in args.workdir.glob("*/matches.csv"))
        if not methods:
            raise UserError(f"{args.workdir}: no */matches.csv; run `vpr-night query` or pass --matches FILE")
    sources = {}
    for method in methods:
        path = args.workdir / method / "matches.csv"
        sidecar = path.with_suffix(".json")
        sources[method] = (path, read_json(sidecar) if sidecar.exists() else {})
    for path in args.matches:
        if path.stem in sources:
            raise UserError(f"{path}: method name {path.stem!r} given twice")
        sidecar = path.with_suffix(".json")
        sources[path.stem] = (path, read_json(sidecar) if sidecar.exists() else {})
    return sources


def run(args) -> None:
    import sys

    import pandas as pd

    from adfa.cli_tools import UserError
    from adfa.fileio import atomic_path, write_json
    from vpr_night.matches import error_matrix, read_matches
    from vpr_night.plots import plot_recall_curves
    from vpr_night.recall import POSITIVE_RADIUS_M, RECALL_VALUES, recall_at_n, recall_curve

    if args.max_radius <= 0:
        raise UserError(f"--max-radius must be positive, got {args.max_radius}")
    out = args.out or args.workdir
    rows, summary, curves = [], {}, {}
    for name, (path, side) in _sources(args).items():
        errors = error_matrix(read_matches(path))
        radii, recall = recall_curve(errors[:, 0], args.max_radius)
        ranks = errors.shape[1]
        complete = side.get("database_size") == ranks          # every reference is ranked
        at_n = recall_at_n(errors, RECALL_VALUES, POSITIVE_RADIUS_M)
        for n in RECALL_VALUES:
            if n > ranks and not complete:
                print(f"vpr-night recall-curve: warning: {path}: only {ranks} ranks per query; recall@{n} left out",
                      file=sys.stderr)
                at_n[n] = None
        weights = side.get("weights", "weights not recorded")
        label = side.get("label", name)
        summary[name] = {"label": label, "weights": weights, "matches": str(path), "queries": len(errors),
                         "ranks": ranks, "recall_at_25m": {str(n): v for n, v in at_n.items()},
                         "recall_at_radius": {f"{r:g}": float(v) for r, v in zip(radii, recall, strict=True)}}
        rows += [{"method": name, "radius_m": r, "recall": v} for r, v in zip(radii, recall, strict=True)]
        curves[label if label != name else name] = (radii, recall, weights)
        shown = ", ".join(f"R@{n} {100 * v:.1f}" if v is not None else f"R@{n} -" for n, v in at_n.items())
        print(f"{name}: {len(errors)} queries; at 25 m {shown}; weights: {weights}")
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "recall_curve.csv") as tmp:
        pd.DataFrame(rows, columns=["method", "radius_m", "recall"]).to_csv(tmp, index=False)
    write_json(out / "recall_curve.json", {"max_radius_m": args.max_radius, "positive_radius_m": POSITIVE_RADIUS_M,
                                           "methods": summary})
    plot_recall_curves(curves, out / "recall_curve.png")
    print(f"recall curve -> {out / 'recall_curve.png'}, .csv, .json")
