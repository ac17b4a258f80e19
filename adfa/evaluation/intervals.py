"""How far Table 1's Abs Rel can be trusted: per row and cap, the frame-bootstrap 95% interval of its Abs Rel and
the paired-bootstrap interval of (row - ADFA) on the same frames (`adfa.evaluation.bootstrap`).

Abs Rel is Monodepth2's mean over frames of each frame's mean over its pixels, so the frames are the samples: a
draw resamples the frames and averages their per-frame Abs Rel, every row with the same draws. A row's interval
is over the frames it was evaluated on (those behind its Table 1 value); its difference with ADFA over the frames
both were evaluated on. ADFA's own row has no difference entry (it is the reference, not a measurement), nor has
any row where ADFA is not a row.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from adfa.evaluation.bootstrap import bootstrap_interval, paired_difference
from adfa.evaluation.tables import RowResult

REFERENCE_ROW = "adfa"  # the row every other row is compared with
INTERVAL = "abs_rel_ci95"
DIFFERENCE = "abs_rel_minus_adfa_ci95"


def add_intervals(results: Mapping[str, RowResult], reference: str = REFERENCE_ROW) -> None:
    """Add `abs_rel_ci95` [lo, hi] and, beside `reference`'s row, `abs_rel_minus_adfa_ci95` [lo, hi] to each
    row's results per cap (the row dicts of `results`, by row id)."""
    base = results.get(reference)
    for row, result in results.items():
        for cap, scored in result.evaluation.caps.items():
            abs_rel, evaluated = scored.per_frame["abs_rel"], scored.evaluated
            entry = result.row["results"][cap]
            entry[INTERVAL] = [float(v) for v in bootstrap_interval(abs_rel[evaluated])]
            if base is not None and row != reference:
                theirs = base.evaluation.caps[cap]
                both = evaluated & theirs.evaluated
                if both.any():
                    entry[DIFFERENCE] = paired_difference(abs_rel[both],
                                                          theirs.per_frame["abs_rel"][both])["interval"]


def _cell(metrics: dict[str, Any], key: str, signed: bool) -> str:
    if key not in metrics:
        return "—"
    low, high = metrics[key]
    sign = "+" if signed else ""
    value = "" if signed else f"{metrics['abs_rel']:.4f} "
    return f"{value}[{low:{sign}.4f}, {high:{sign}.4f}]"


def intervals_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The rows' Abs Rel with its 95% interval per cap and, where ADFA is a row, their (row - ADFA) interval, as
    a Markdown table; "" where no row carries intervals."""
    caps = [cap for cap in rows[0]["results"] if INTERVAL in rows[0]["results"][cap]] if rows else []
    if not caps:
        return ""
    keys = [(INTERVAL, False)]
    if any(DIFFERENCE in metrics for row in rows for metrics in row["results"].values()):
        keys.append((DIFFERENCE, True))
    titles = {INTERVAL: "Abs Rel {} m [95%]", DIFFERENCE: "− ADFA {} m [95%]"}
    header = " | ".join(titles[key].format(cap) for cap in caps for key, _ in keys)
    lines = ["**Abs Rel with frame-bootstrap 95% intervals"
             + ("; row − ADFA by paired bootstrap on the same frames**" if len(keys) > 1 else "**"),
             "", f"| Method | {header} |", "|---|" + "---:|" * (len(keys) * len(caps))]
    for row in rows:
        cells = [_cell(row["results"][cap], key, signed) for cap in caps for key, signed in keys]
        lines.append(f"| {row['name']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
