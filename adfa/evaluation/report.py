"""Tables of depth results in the form of the paper's Table 1: rows = methods, columns = the seven metrics,
one block per cap; as Markdown (best value per column in bold), CSV (one line per method and cap) or JSON.

A row is a dict {"name": str, "results": {"40": {metric: value}, ...}} and may carry more string fields
(e.g. "run", "protocol"), which CSV and JSON keep; `result_row(name, evaluation, run=...)` makes one.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from adfa.core.errors import UserError
from adfa.core.fileio import write_text
from adfa.evaluation.evaluate import Evaluation
from adfa.evaluation.metrics import HIGHER_IS_BETTER, METRIC_NAMES

HEADERS = {"abs_rel": "Abs Rel", "sq_rel": "Sq Rel", "rmse": "RMSE", "rmse_log": "RMSE log",
           "a1": "δ<1.25", "a2": "δ<1.25²", "a3": "δ<1.25³"}
DECIMALS = {"abs_rel": 4, "sq_rel": 4, "rmse": 3, "rmse_log": 3, "a1": 3, "a2": 3, "a3": 3}


def result_row(name: str, evaluation: Evaluation, **fields: Any) -> dict[str, Any]:
    """A table row of an evaluation: its name, `Evaluation.to_dict()` and any other fields (run, files)."""
    return {"name": name, **evaluation.to_dict(), **fields}


def summary_lines(result: dict[str, Any]) -> list[str]:
    """Counts and scale-ratio statistics per cap of an evaluation's row, printed under its table."""
    counts = result["counts"]
    lines = [f"frames {counts['frames']}, excluded by the protocol {counts['excluded']}; invalid pixels: "
             f"GT {counts['gt_nonfinite_pixels']} non-finite and {counts['gt_negative_pixels']} negative, "
             f"predictions {counts['pred_invalid_pixels']} non-finite or non-positive"
             + ("; raw RobotCar GT cropped" if counts["gt_cropped"] else "")]
    for key, per_cap in counts["per_cap"].items():
        ratios = result["scale_ratios"][key]
        lines.append(f"{key} m: {per_cap['evaluated']} frames evaluated, {per_cap['skipped_no_gt']} without GT "
                     f"and {per_cap['skipped_bad_predictions']} with too few valid predictions skipped, "
                     f"{per_cap['pixels']} pixels; scale ratio median {ratios['median']:.3f}, "
                     f"std/median {ratios['std_rel']:.3f}")
    return lines


def table_caps(rows: Sequence[dict[str, Any]], caps: Sequence[str] | None = None) -> list[str]:
    """The cap keys to show: `caps`, or every cap of the rows in first-seen order; checks the rows."""
    if not rows:
        raise UserError("no results to tabulate")
    seen: list[str] = []
    for row in rows:
        if "name" not in row or not isinstance(row.get("results"), dict):
            raise UserError(f"a result row needs 'name' and 'results', got keys {sorted(row)}")
        for key, metrics in row["results"].items():
            missing = set(METRIC_NAMES) - set(metrics)
            if missing:
                raise UserError(f"{row['name']}: results at {key} m lack {', '.join(sorted(missing))}")
            if key not in seen:
                seen.append(key)
    return list(caps) if caps is not None else seen


def _best(rows: Sequence[dict[str, Any]], cap: str, metric: str) -> float | None:
    """The best value of the metric among the rows that are methods (rows marked "reference" do not compete)."""
    values = [row["results"][cap][metric] for row in rows if cap in row["results"] and not row.get("reference")]
    values = [v for v in values if v is not None and math.isfinite(v)]
    if len(values) < 2:
        return None
    return max(values) if metric in HIGHER_IS_BETTER else min(values)


def to_markdown(rows: Sequence[dict[str, Any]], caps: Sequence[str] | None = None, bold_best: bool = True) -> str:
    """One Markdown table per cap; ↓ columns are errors, ↑ accuracies; the best of several rows in bold (rows with
    a true "reference" field, such as the day-twin ceiling, are shown in italics and never bold)."""
    lines = []
    for cap in table_caps(rows, caps):
        header = [f"{HEADERS[m]} {'↑' if m in HIGHER_IS_BETTER else '↓'}" for m in METRIC_NAMES]
        lines += [f"**Max depth {cap} m**", "", "| Method | " + " | ".join(header) + " |",
                  "|---|" + "---:|" * len(METRIC_NAMES)]
        for row in rows:
            cells = []
            for metric in METRIC_NAMES:
                value = row["results"].get(cap, {}).get(metric)
                if value is None:
                    cells.append("—")
                    continue
                text = f"{value:.{DECIMALS[metric]}f}"
                best = _best(rows, cap, metric) if bold_best and not row.get("reference") else None
                cells.append(f"**{text}**" if value == best else text)
            name = f"*{row['name']}*" if row.get("reference") else row["name"]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _extra_fields(rows: Sequence[dict[str, Any]]) -> list[str]:
    fields: list[str] = []
    for row in rows:
        for key, value in row.items():
            if key != "name" and not isinstance(value, dict | list) and key not in fields:
                fields.append(key)
    return fields


def to_csv(rows: Sequence[dict[str, Any]], caps: Sequence[str] | None = None) -> str:
    """One line per (method, cap): method, cap_m, the seven metrics, then the rows' other fields."""
    extra = _extra_fields(rows)
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["method", "cap_m", *METRIC_NAMES, *extra])
    for cap in table_caps(rows, caps):
        for row in rows:
            if cap in row["results"]:
                metrics = row["results"][cap]
                writer.writerow([row["name"], cap, *(repr(float(metrics[m])) for m in METRIC_NAMES),
                                 *(row.get(f, "") for f in extra)])
    return out.getvalue()


def to_json(rows: Sequence[dict[str, Any]], caps: Sequence[str] | None = None,
            fields: Mapping[str, Any] | None = None) -> str:
    """{"caps": [...], "rows": [...], **fields} with each row as given."""
    return json.dumps({"caps": table_caps(rows, caps), "rows": list(rows), **(fields or {})}, indent=2,
                      sort_keys=True) + "\n"


FORMATS = {".md": to_markdown, ".csv": to_csv, ".json": to_json}


def write_table(rows: Sequence[dict[str, Any]], path: str | os.PathLike, caps: Sequence[str] | None = None) -> None:
    """Write the table atomically in the format its suffix names (.md, .csv or .json)."""
    path = Path(path)
    if path.suffix not in FORMATS:
        raise UserError(f"{path}: unknown table format {path.suffix!r}; use one of {', '.join(FORMATS)}")
    write_text(path, FORMATS[path.suffix](rows, caps))
