"""Recall against localisation radius (0-100 m, the paper's Fig. 5) and recall@1/5/10/20 at 25 m."""

from __future__ import annotations

from pathlib import Path

HELP = "recall versus GPS radius per method (PNG, CSV, JSON) and recall@1/5/10/20 at 25 m"


MAX_RADIUS_M = 10_000.0


def configure(parser) -> None:
    from adfa.cli_tools import number
    from vpr_night.significance import BOOTSTRAP_SAMPLES

    parser.add_argument("--methods", nargs="+", default=[], metavar="M",
                        help="methods queried in --workdir (default: every one with a matches.csv)")
    parser.add_argument("--matches", nargs="+", type=Path, default=[], metavar="FILE",
                        help="matches CSV files; the method's name is the file's stem")
    parser.add_argument("--max-radius", default=100.0,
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


def _sources(args) -> dict[str, tuple[Path, dict]]:
    from adfa.cli_tools import UserError

    methods = args.methods
    if not methods and not args.matches:
        methods = sorted(p.parent.name for p in args.workdir.glob("*/matches.csv"))
        if not methods:
            raise UserError(f"{args.workdir}: no */matches.csv; run `vpr-night query` or pass --matches FILE")
    sources = {}
    for method in methods:
        path = args.workdir / method / "matches.csv"
        sources[method] = (path, _sidecar(path))
    for path in args.matches:
        if path.stem in sources:
            raise UserError(f"{path}: method name {path.stem!r} given twice")
        sources[path.stem] = (path, _sidecar(path))
    return sources


SIDECAR_FIELDS = {"index_dir": str, "reference_traverse": str, "weights": str, "label": str, "database_size": int}


def _sidecar(matches: Path) -> dict:
    """The .json `vpr-night query` writes beside a matches file ({} where there is none), its fields read here
    type-checked."""
    from adfa.cli_tools import UserError
    from adfa.fileio import read_json

    path = matches.with_suffix(".json")
    if not path.exists():
        return {}
    side = read_json(path)
    if not isinstance(side, dict):
        raise UserError(f"{path}: not a JSON object (the record `vpr-night query` writes beside {matches.name})")
    for name, kind in SIDECAR_FIELDS.items():
        if name in side and (not isinstance(side[name], kind) or isinstance(side[name], bool)):
            raise UserError(f"{path}: {name} must be {'an integer' if kind is int else 'text'}, got {side[name]!r}")
    return side


def _reference_positions(side: dict):
    """(positions, traverse name) of the references a method was queried against, from its index's
    frames.csv, or None when the matches file does not say where its index is."""
    from vpr_night.describe import read_frames_csv

    frames = Path(side.get("index_dir", "")) / "frames.csv"
    if "index_dir" not in side or not frames.is_file():
        return None
    table = read_frames_csv(frames)
    return table[["northing", "easting"]].to_numpy(), Path(side.get("reference_traverse", "references")).name


class _Method:
    """One method's matches, summarised: recall@N at 25 m with intervals, the curve with its band, chance."""

    def __init__(self, name: str, path: Path, side: dict, args):
        import sys

        from vpr_night.matches import error_matrix, query_timestamps, read_matches
        from vpr_night.recall import POSITIVE_RADIUS_M, RECALL_VALUES, hits_at_n, recall_curve
        from vpr_night.significance import bootstrap_interval, chance_recall, percent

        table = read_matches(path)
        errors = error_matrix(table)
        self.name, self.path, self.timestamps = name, path, query_timestamps(table)
        self.radii, self.recall = recall_curve(errors[:, 0], args.max_radius)
        self.band = bootstrap_interval(errors[:, :1] <= self.radii[None, :], args.bootstrap)
        ranks = errors.shape[1]
        complete = side.get("database_size") == ranks          # every reference is ranked
        hits = hits_at_n(errors, RECALL_VALUES, POSITIVE_RADIUS_M)
        for n in RECALL_VALUES:
            if n > ranks and not complete:
                print(f"vpr-night recall-curve: warning: {path}: only {ranks} ranks per query; recall@{n} left out",
                      file=sys.stderr)
                hits[n] = None
        self.hits_at_1 = hits[1]
        self.weights = side.get("weights", "weights not recorded")
        self.label = side.get("label", name)
        at_n = {str(n): None if h is None else float(h.mean()) for n, h in hits.items()}
        intervals = {str(n): None if h is None else [float(v) for v in bootstrap_interval(h, args.bootstrap)]
                     for n, h in hits.items()}
        self.summary = {"label": self.label, "weights": self.weights, "matches": str(path), "queries": len(errors),
                        "ranks": ranks, "recall_at_25m": at_n, "recall_at_25m_interval": intervals,
                        "recall_at_radius": {f"{r:g}": float(v) for r, v in zip(self.radii, self.recall,
                                                                                  strict=True)}}
        self.chance = None
        references = _reference_positions(side)
        if references is not None:
            positions = table.drop_duplicates("query_timestamp")[["query_northing", "query_easting"]].to_numpy()
            chance = chance_recall(positions, references[0], [*self.radii, POSITIVE_RADIUS_M])
            self.chance = (self.radii, chance[:-1], references[1])
            self.summary["chance_recall_at_25m"] = float(chance[-1])
        shown = ", ".join(f"R@{n} {percent(at_n[str(n)], intervals[str(n)])}" for n in RECALL_VALUES)
        print(f"{name}: {len(errors)} queries; at 25 m {shown}; weights: {self.weights}")


def _compare(method: _Method, baseline: _Method, samples: int) -> dict:
    """recall@1 at 25 m of `method` minus `baseline`'s over the same queries, paired-bootstrapped."""
    import numpy as np

    from adfa.cli_tools import UserError
    from vpr_night.significance import paired_difference, points, verdict

    if set(method.timestamps) != set(baseline.timestamps):
        shared = len(set(method.timestamps) & set(baseline.timestamps))
        raise UserError(f"{method.path} and {baseline.path} hold other queries ({len(method.timestamps)} and "
                        f"{len(baseline.timestamps)}, {shared} shared): compare methods on the same queries")
    order = {ts: i for i, ts in enumerate(baseline.timestamps)}
    aligned = np.empty_like(method.hits_at_1)
    aligned[[order[ts] for ts in method.timestamps]] = method.hits_at_1
    found = paired_difference(aligned, baseline.hits_at_1, samples)
    print(f"{method.name} - {baseline.name}: R@1 at 25 m {points(found, 'points')} (95%, paired bootstrap of "
          f"the queries): {verdict(found)}")
    return {"baseline": baseline.name, **found}


def run(args) -> None:
    import pandas as pd

    from adfa.cli_tools import UserError
    from adfa.fileio import atomic_path, write_json
    from vpr_night.plots import plot_recall_curves
    from vpr_night.recall import POSITIVE_RADIUS_M

    methods = [_Method(name, path, side, args) for name, (path, side) in _sources(args).items()]
    by_name = {m.name: m for m in methods}
    if args.baseline is not None and args.baseline not in by_name:
        raise UserError(f"--baseline {args.baseline}: not among the methods ({', '.join(by_name)})")
    baseline = by_name.get(args.baseline or "md2-c5")
    if baseline is not None:  # recall@1 is always there: every query has a first rank
        for method in methods:
            if method is not baseline:
                method.summary["versus"] = _compare(method, baseline, args.bootstrap)
    with_chance = next((m for m in methods if m.chance is not None), None)
    if with_chance is not None:
        print(f"random retrieval against {with_chance.chance[2]}: R@1 at 25 m "
              f"{100 * with_chance.summary['chance_recall_at_25m']:.1f}")
    rows = [{"method": m.name, "radius_m": r, "recall": v} for m in methods
            for r, v in zip(m.radii, m.recall, strict=True)]
    out = args.out or args.workdir
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "recall_curve.csv") as tmp:
        pd.DataFrame(rows, columns=["method", "radius_m", "recall"]).to_csv(tmp, index=False)
    write_json(out / "recall_curve.json", {"max_radius_m": args.max_radius, "positive_radius_m": POSITIVE_RADIUS_M,
                                           "interval": {"level": 0.95, "bootstrap_samples": args.bootstrap},
                                           "methods": {m.name: m.summary for m in methods}})
    curves = {(m.label if m.label != m.name else m.name): (m.radii, m.recall, m.weights, m.band) for m in methods}
    plot_recall_curves(curves, out / "recall_curve.png", chance=with_chance.chance if with_chance else None)
    print(f"recall curve -> {out / 'recall_curve.png'}, .csv, .json")
