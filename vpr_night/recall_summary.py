"""One method's matches summarised (recall@N at 25 m with bootstrap intervals, the recall-versus-radius curve
with its band, random-retrieval recall), methods compared with a baseline, and the recall_curve.{csv,json,png}
files of `vpr-night recall-curve` (the paper's Fig. 5)."""

from __future__ import annotations

import hashlib
import warnings
from pathlib import Path

import numpy as np

from adfa.core.errors import UserError
from vpr_night.centering import normalization, variant_label
from vpr_night.recall import POSITIVE_RADIUS_M, RECALL_VALUES, hits_at_n, hubness, recall_curve
from vpr_night.significance import BOOTSTRAP_SAMPLES, bootstrap_interval, chance_recall, percent

DEFAULT_MAX_RADIUS_M = 100.0
DEFAULT_BASELINE = "md2-c5"   # the unadapted encoder, compared against when it is among the methods
SIDECAR_FIELDS = {"index_dir": str, "reference_traverse": str, "query_traverse": str, "weights": str, "label": str,
                  "database_size": int}
PATH_FIELDS = ("index_dir", "reference_traverse", "query_traverse")  # named relative to the record (portable)


def read_sidecar(matches: Path) -> dict:
    """The .json `vpr-night query` writes beside a matches file ({} where there is none), its fields read here
    type-checked."""
    from adfa.core.fileio import read_json
    from adfa.core.paths import expand_fields

    path = matches.with_suffix(".json")
    if not path.exists():
        return {}
    side = read_json(path)
    if not isinstance(side, dict):
        raise UserError(f"{path}: not a JSON object (the record `vpr-night query` writes beside {matches.name})")
    for name, kind in SIDECAR_FIELDS.items():
        if name in side and (not isinstance(side[name], kind) or isinstance(side[name], bool)):
            raise UserError(f"{path}: {name} must be {'an integer' if kind is int else 'text'}, got {side[name]!r}")
    return expand_fields(side, path.parent, PATH_FIELDS)


def matches_sources(workdir: Path, methods: list[str], files: list[Path]) -> dict[str, Path]:
    """{method: matches file}: `methods` in `workdir` (default, without `files`: every one with a matches.csv)
    and `files`, each named by its stem."""
    if not methods and not files:
        methods = sorted(p.parent.name for p in workdir.glob("*/matches.csv"))
        if not methods:
            raise UserError(f"{workdir}: no */matches.csv; run `vpr-night query` or pass --matches FILE")
    sources = {method: workdir / method / "matches.csv" for method in methods}
    for path in files:
        if path.stem in sources:
            raise UserError(f"{path}: method name {path.stem!r} given twice")
        sources[path.stem] = path
    return sources


def _reference_frames(side: dict):
    """The frames table of the references a method was queried against (its index's frames.csv), or None when
    the matches file does not say where its index is."""
    from vpr_night.describe import read_frames_csv

    frames = Path(side.get("index_dir", "")) / "frames.csv"
    if "index_dir" not in side or not frames.is_file():
        return None
    return read_frames_csv(frames)


def _identity(table, traverse: str | None, count: int | None) -> tuple:
    """What tells two methods' references apart, each part None where unknown: the digest of their frames'
    timestamps and positions (`table`), and the traverse's name and reference count the record gives."""
    digest = None if table is None else \
        hashlib.sha256(np.ascontiguousarray(table.to_numpy(dtype=np.float64)).tobytes()).hexdigest()
    return digest, None if traverse is None or count is None else (Path(traverse).name, count)


def _differ(a: tuple, b: tuple) -> bool:
    return any(x is not None and y is not None and x != y for x, y in zip(a, b, strict=True))


class MethodRecall:
    """One method's matches `table` (with `side`, its matches.json record), summarised: recall@N at 25 m with
    intervals, the curve with its band, chance. Recall@N beyond the ranks of an incomplete list is left out
    with a warning."""

    def __init__(self, name: str, table, side: dict, path: Path, max_radius: float = DEFAULT_MAX_RADIUS_M,
                 bootstrap: int = BOOTSTRAP_SAMPLES):
        from vpr_night.matches import error_matrix, query_timestamps

        errors = error_matrix(table)
        self.name, self.path, self.timestamps = name, path, query_timestamps(table)
        self.radii, self.recall = recall_curve(errors[:, 0], max_radius)
        self.band = bootstrap_interval(errors[:, :1] <= self.radii[None, :], bootstrap)
        ranks = errors.shape[1]
        complete = side.get("database_size") == ranks          # every reference is ranked
        hits = hits_at_n(errors, RECALL_VALUES, POSITIVE_RADIUS_M)
        for n in RECALL_VALUES:
            if n > ranks and not complete:
                warnings.warn(f"{path}: only {ranks} ranks per query; recall@{n} left out", stacklevel=2)
                hits[n] = None
        self.hits_at_1 = hits[1]
        self.weights = side.get("weights", "weights not recorded")
        self.label = side.get("label", name)
        at_n = {str(n): None if h is None else float(h.mean()) for n, h in hits.items()}
        intervals = {str(n): None if h is None else [float(v) for v in bootstrap_interval(h, bootstrap)]
                     for n, h in hits.items()}
        hubs, normalize = hubness(table.loc[table["rank"] == 1, "ref_timestamp"].to_numpy()), normalization(side)
        self.summary = {"label": self.label, "weights": self.weights, "matches": str(path), "queries": len(errors),
                        "ranks": ranks, "normalize": normalize, **hubs, "recall_at_25m": at_n,
                        "recall_at_25m_interval": intervals,
                        "recall_at_radius": {f"{r:g}": float(v) for r, v in zip(self.radii, self.recall,
                                                                                  strict=True)}}
        self.chance = None
        queries = table.drop_duplicates("query_timestamp")[["query_northing", "query_easting"]]
        references = _reference_frames(side)
        self.traverses = {what: Path(side.get(f"{what}_traverse", f"{what} traverse not recorded")).name
                          for what in ("reference", "query")}
        self.summary.update({f"{what}_traverse": name for what, name in self.traverses.items()})
        self.reference = _identity(None if references is None else references[["timestamp", "northing", "easting"]],
                                   side.get("reference_traverse"), side.get("database_size"))
        if references is not None:
            chance = chance_recall(queries.to_numpy(),
                                   references[["northing", "easting"]].to_numpy(), [*self.radii, POSITIVE_RADIUS_M])
            self.chance = (self.radii, chance[:-1], self.traverses["reference"])
            self.summary["chance_recall_at_25m"] = float(chance[-1])
        shown = ", ".join(f"R@{n} {percent(at_n[str(n)], intervals[str(n)])}" for n in RECALL_VALUES)
        self.line = (f"{name}: {len(errors)} queries; at 25 m {shown}; top-5 hubs take {hubs['top5_hub_share']:.1f}% "
                     f"of the queries, {hubs['distinct_top1']} distinct top-1; weights: {self.weights}"
                     + ("" if normalize["mode"] == "l2" else f"; {variant_label('normalised', normalize)}"))

    @classmethod
    def read(cls, name: str, path: Path, max_radius: float = DEFAULT_MAX_RADIUS_M, bootstrap: int = BOOTSTRAP_SAMPLES):
        """The summary of a matches file and its matches.json."""
        from vpr_night.matches import read_matches

        return cls(name, read_matches(path), read_sidecar(path), path, max_radius, bootstrap)


def check_same_frames(methods: list[MethodRecall]) -> None:
    """Refuse methods queried against other references (where their records tell), or with other queries,
    than another: one table, curve figure and chance line compare methods on the same frames only."""
    for first in methods:
        odd = [m for m in methods if _differ(m.reference, first.reference)]
        if odd:
            groups = "; ".join(f"{m.name}: {m.traverses['reference']}" for m in [first, *odd])
            raise UserError(f"{odd[0].name} was queried against other references than {first.name} ({groups}): "
                            "one table, curve and chance line compare methods on the same references only; "
                            "pass each set of methods in a run of its own (--methods, --matches, --out)")
    for method in methods[1:]:
        _check_same_queries(method, methods[0])


def _check_same_queries(method: MethodRecall, other: MethodRecall) -> None:
    if set(method.timestamps) != set(other.timestamps):
        shared = len(set(method.timestamps) & set(other.timestamps))
        raise UserError(f"{method.path} and {other.path} hold other queries ({len(method.timestamps)} and "
                        f"{len(other.timestamps)}, {shared} shared): compare methods on the same queries")


def compare(method: MethodRecall, baseline: MethodRecall, samples: int = BOOTSTRAP_SAMPLES) -> dict:
    """recall@1 at 25 m of `method` minus `baseline`'s over the same queries, paired-bootstrapped."""
    from vpr_night.significance import paired_difference

    _check_same_queries(method, baseline)
    order = {ts: i for i, ts in enumerate(baseline.timestamps)}
    aligned = np.empty_like(method.hits_at_1)
    aligned[[order[ts] for ts in method.timestamps]] = method.hits_at_1
    return {"baseline": baseline.name, **paired_difference(aligned, baseline.hits_at_1, samples)}


def comparison_line(method: MethodRecall, found: dict) -> str:
    from vpr_night.significance import points, verdict

    return (f"{method.name} - {found['baseline']}: R@1 at 25 m {points(found, 'points')} (95%, paired bootstrap "
            f"of the queries): {verdict(found)}")


def versus_single_image(methods: list[MethodRecall], samples: int = BOOTSTRAP_SAMPLES) -> list[str]:
    """Each sequence row `METHOD+seqL` against its single-image row METHOD where both are among `methods`: recall@1
    at 25 m paired-bootstrapped, kept as the row's `versus_single_image`; one line each."""
    from vpr_night.sequence import single_image_name

    by_name = {m.name: m for m in methods}
    lines = []
    for method in methods:
        single = by_name.get(single_image_name(method.name) or "")
        if single is not None:
            method.summary["versus_single_image"] = compare(method, single, samples)
            lines.append(comparison_line(method, method.summary["versus_single_image"]))
    return lines


def pick_baseline(methods: list[MethodRecall], name: str | None) -> MethodRecall | None:
    """The method named `name` (an error when it is not among them), else the default baseline where present."""
    by_name = {m.name: m for m in methods}
    if name is not None and name not in by_name:
        raise UserError(f"--baseline {name}: not among the methods ({', '.join(by_name)})")
    return by_name.get(name or DEFAULT_BASELINE)


def chance_source(methods: list[MethodRecall]) -> MethodRecall | None:
    """The first method whose references are known, whose random-retrieval recall the curve shows."""
    return next((m for m in methods if m.chance is not None), None)


def figure_rows(r1: dict[str, float]) -> list[str]:
    """The rows the recall figure draws, of {row name: R@1}: every single-image row and the best sequence row
    (METHOD+seqL, the highest R@1); the table and recall_curve.json keep every row. Dozens of sequence rows
    would make the legend unreadable."""
    from vpr_night.sequence import single_image_name

    singles = [name for name in r1 if single_image_name(name) is None]
    sequences = [name for name in r1 if single_image_name(name) is not None]
    return singles + ([max(sequences, key=r1.__getitem__)] if sequences else [])


def write_recall_curve(out: Path, methods: list[MethodRecall], max_radius: float, bootstrap: int) -> None:
    """recall_curve.csv (method, radius_m, recall), .json (every method's summary, its matches file relative to
    `out`) and .png in `out`."""
    import pandas as pd

    from adfa.core.fileio import atomic_path, write_json
    from adfa.core.paths import portable
    from vpr_night.plots import plot_recall_curves

    rows = [{"method": m.name, "radius_m": r, "recall": v} for m in methods
            for r, v in zip(m.radii, m.recall, strict=True)]
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "recall_curve.csv") as tmp:
        pd.DataFrame(rows, columns=["method", "radius_m", "recall"]).to_csv(tmp, index=False)
    def relative(summary: dict) -> dict:  # a method's matches file and its nested variants' (center, ceiling)
        return {key: portable(Path(value), out) if key == "matches" else
                relative(value) if isinstance(value, dict) and "matches" in value else value
                for key, value in summary.items()}

    summaries = {m.name: relative(m.summary) for m in methods}
    write_json(out / "recall_curve.json", {"max_radius_m": max_radius, "positive_radius_m": POSITIVE_RADIUS_M,
                                           "interval": {"level": 0.95, "bootstrap_samples": bootstrap},
                                           "methods": summaries})
    shown = set(figure_rows({m.name: m.summary["recall_at_25m"]["1"] for m in methods}))
    curves = {(m.label if m.label != m.name else m.name): (m.radii, m.recall, m.weights, m.band)
              for m in methods if m.name in shown}
    with_chance = chance_source(methods)
    plot_recall_curves(curves, out / "recall_curve.png", chance=with_chance.chance if with_chance else None)
