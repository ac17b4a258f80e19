"""The recall table of `vpr-night recall-curve` (recall_curve.md, and the rows of recall_curve.json): each method
under l2 with its variants (`vpr_night.centering`) nested in its row: `center` / `center-queries` (transductive),
`whiten` (`vpr_night.whitening`) and `ceiling`, the method's R@1 on the day twins of the same queries. Every row's
R@1 is paired-bootstrapped against ours-c5's (`versus_ours_c5`), every centred or whitened row's against md2-c5's
row of the same variant (`versus_md2_c5`)."""

from __future__ import annotations

from pathlib import Path

from vpr_night.centering import split_variant
from vpr_night.recall_summary import MethodRecall, compare, comparison_line
from vpr_night.significance import BOOTSTRAP_SAMPLES, percent, points

OURS, UNADAPTED = "ours-c5", "md2-c5"
NORMALISED = ("center", "center-queries", "whiten")   # the variants of a row under another normalisation


def nest_variants(methods: list[MethodRecall], samples: int = BOOTSTRAP_SAMPLES
                  ) -> tuple[list[MethodRecall], list[str]]:
    """(the rows: methods that are no variant of another one present, each with its variants' summaries nested
    and its comparison with ours-c5; the comparison lines printed)."""
    by_name = {m.name: m for m in methods}
    lines, nested = [], set()
    for method in methods:
        base, variant = split_variant(method.name)
        if variant is None or base not in by_name:
            continue
        nested.add(method.name)
        by_name[base].summary["ceiling" if variant == "day" else variant] = method.summary
        unadapted = by_name.get(f"{UNADAPTED}+{variant}")
        if variant in NORMALISED and unadapted is not None:
            method.summary["versus_md2_c5"] = compare(method, unadapted, samples)
            if method is not unadapted:
                lines.append(comparison_line(method, method.summary["versus_md2_c5"]))
    rows = [m for m in methods if m.name not in nested]
    ours = by_name.get(OURS)
    for row in rows if ours is not None else []:
        row.summary["versus_ours_c5"] = compare(row, ours, samples)
        if row is not ours:
            lines.append(comparison_line(row, row.summary["versus_ours_c5"]))
    return rows, lines


def _versus(summary: dict, key: str, name: str, baseline: str | None = None) -> str:
    """A comparison's cell: blank for none, one with itself, or one with another baseline than `baseline`."""
    found = summary.get(key)
    if found is None or found["baseline"] == name or baseline not in (None, found["baseline"]):
        return ""
    return points(found)


def _line(name: str, variant: str | None, summary: dict, ceiling: float | None) -> str:
    at, ci = summary["recall_at_25m"], summary["recall_at_25m_interval"]
    full = name if variant is None else f"{name}+{variant}"
    md2 = _versus(summary, "versus_md2_c5", full) or _versus(summary, "versus", full, UNADAPTED)
    r1 = at["1"]
    share = "" if not ceiling else f"{100 * r1 / ceiling:.0f}%"
    return (f"| {name} | {_mode(summary)} | {percent(r1, ci['1'])} | "
            + " | ".join(percent(at[k]) for k in ("5", "10", "20"))
            + f" | {_versus(summary, 'versus_ours_c5', full)} | {md2} | {summary['top5_hub_share']:.1f} | "
            + f"{summary['distinct_top1']} | {'' if ceiling is None else percent(ceiling)} | {share} |")


def _mode(summary: dict) -> str:
    from vpr_night.centering import variant_label

    return variant_label("", summary["normalize"]).strip(" ()") or "l2"


def table_markdown(rows: list[MethodRecall]) -> str:
    """The recall table in percent at 25 m: R@N, R@1 minus ours-c5's and minus md2-c5's (under center or whiten:
    md2-c5's so normalised), the top-5 hub share and distinct top-1 references, the ceiling and the share of it
    reached."""
    lines = ["| method | normalize | R@1 [95%] | R@5 | R@10 | R@20 | R@1 minus ours-c5 [95%] | R@1 minus md2-c5 [95%]"
             " | top-5 hub share % | distinct top-1 | ceiling R@1 | of ceiling |",
             "|---|---|---:|---:|---:|---:|---|---|---:|---:|---:|---:|"]
    for row in rows:
        ceiling = row.summary.get("ceiling", {}).get("recall_at_25m", {}).get("1")
        lines.append(_line(row.name, None, row.summary, ceiling))
        lines += [_line(row.name, v, row.summary[v], ceiling) for v in NORMALISED if v in row.summary]
    return "\n".join(["Recall at 25 m in percent; intervals are 95% bootstrap (paired for differences) over the "
                      "queries; the ceiling is the method's R@1 on the day twins of the same queries; "
                      "transductive rows saw the queries' own mean.", "", *lines, ""])


def write_table(out: Path, rows: list[MethodRecall]) -> None:
    from adfa.core.fileio import write_text

    write_text(out / "recall_curve.md", table_markdown(rows))
