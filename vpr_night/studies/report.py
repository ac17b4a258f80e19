"""`<workdir>/report.md`: the demo's tables and pictures, the training budgets, configs and timings.

Everything in the report is read from the files the demo's stages wrote; the paper's published numbers
(Oxford RobotCar, not our data) stand beside ours for orientation, marked as such.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

from adfa.core.fileio import read_json, write_text
from adfa.core.paths import default_town_dir, portable, portable_record
from adfa.core.runs import RunDir, code_version
from adfa.evaluation.published import ADFA_TABLE1, ADFA_TABLE2_40M
from adfa.evaluation.report import to_markdown
from adfa.evaluation.tables import row_id
from vpr_night.significance import percent, points, verdict
from vpr_night.studies.learning_curves import curves_section

_TRAINED_RUNS = ("md2-day", "md2-night", "adfa", "cyclegan", "md2-day-seed1", "adfa-other", "paired")


def _picture(workdir: Path, path: Path, caption: str) -> list[str]:
    """A Markdown image line for `path` (copied under `<workdir>/figures/` when it lies outside)."""
    if not path.exists():
        return []
    if workdir not in path.resolve().parents:
        target = workdir / "figures" / path.name
        target.parent.mkdir(exist_ok=True)
        shutil.copyfile(path, target)
        path = target
    return [f"![{caption}]({path.resolve().relative_to(workdir.resolve())})", "", f"*{caption}*", ""]


def _published_rows() -> list[dict[str, Any]]:
    names = sorted({name for rows in ADFA_TABLE1.values() for name in rows}, key=list(ADFA_TABLE1["40"]).index)
    return [{"name": f"{name} — paper, RobotCar", "results": {cap: ADFA_TABLE1[cap][name] for cap in ("40", "60")}}
            for name in names]


def _study(title: str, results: Path, body: Callable[[dict], list[str]]) -> list[str]:
    """A study's heading, then `body` of its results file, or "(not run)" where the demo has not made it."""
    return [f"## {title}", "", *(body(read_json(results)) if results.exists() else ["(not run)", ""])]


def _depth_section(workdir: Path) -> list[str]:
    return _study("Study 1: night-time depth (the paper's Table 1)", workdir / "depth" / "table1.json",
                  lambda table: _depth_results(workdir, table["rows"]))


def _depth_results(workdir: Path, rows: list[dict]) -> list[str]:
    depth = workdir / "depth"
    lines = ["Night-town `night-test`, protocol "
             f"`{rows[0].get('protocol', 'monodepth2')}` (per-image median scaling, caps 40 and 60 m):", "",
             to_markdown(rows)]
    bounds = depth / "bounds.json"
    if bounds.exists() and read_json(bounds)["bounds"]:
        found = read_json(bounds)
        lines += [f"What adapting the night encoder alone can reach ({found['cap']} m):", ""]
        lines += [f"- bound: {b}" for b in found["bounds"]]
        lines.append("")
    day_test = depth / "day-test.json"
    if day_test.exists():
        day = read_json(day_test)["results"]
        night = next(r for r in rows if row_id(r) == "md2_day")["results"]
        lines += ["The domain gap: the day model on `day-test` against `night-test` (Abs Rel):", "",
                  "| cap | day-test | night-test | night / day |", "|---|---:|---:|---:|"]
        lines += [f"| {cap} m | {day[cap]['abs_rel']:.4f} | {night[cap]['abs_rel']:.4f} | "
                  f"{night[cap]['abs_rel'] / day[cap]['abs_rel']:.2f}x |" for cap in day if cap in night]
        lines.append("")
    shipped = [read_json(p) for p in sorted(depth.glob("shipped-*.json"))]
    if shipped:
        lines += ["### The shipped reference weights on this town", "",
                  "Trained on the reference town (`weights/reference/`), not on this one; beside the rows "
                  "above, which this demo trained from scratch in minutes:", "",
                  to_markdown([{**r, "name": f"{r['name']} on {r['traverse']}"} for r in shipped], bold_best=False)]
    ablation = depth / "ablation" / "table2.json"
    if ablation.exists():
        lines += ["### Stage ablation (Table 2, 40 m)", "", to_markdown(read_json(ablation)["rows"], caps=["40"])]
        lines += ["Paper (RobotCar): " + "; ".join(f"{k} {v['abs_rel']:.4f}" for k, v in ADFA_TABLE2_40M.items()),
                  ""]
    lines += _picture(workdir, depth / "fig4_qualitative.png",
                      "Night input, Monodepth2 (Day) depth, CycleGAN image and depth, ADFA depth, ground truth")
    lines += _picture(workdir, depth / "failure_cases.png", "The worst night frames by Abs Rel, with error maps")
    lines += ["Published on Oxford RobotCar (other data, for orientation only):", "",
              to_markdown(_published_rows(), bold_best=False)]
    return lines


def _versus(name: str, methods: dict) -> str:
    """The paired difference of recall@1 against the baseline, "(baseline)" for the baseline itself."""
    versus = methods[name].get("versus")
    if versus is None:
        is_baseline = any(m.get("versus", {}).get("baseline") == name for m in methods.values())
        return "(baseline)" if is_baseline else ""
    return f"{points(versus)} vs {versus['baseline']}" + ("" if versus["separated"] else f", {verdict(versus)}")


def _vpr_section(workdir: Path) -> list[str]:
    return _study("Study 2: day-night place recognition (the paper's Fig. 5)", workdir / "vpr" / "recall_curve.json",
                  lambda curve: _vpr_results(workdir, curve["methods"]))


def _traverses(methods: dict, what: str) -> str:
    """The `what` ("reference" or "query") traverse(s) the methods' records name, each once."""
    names = dict.fromkeys(m.get(f"{what}_traverse", f"{what} traverse not recorded") for m in methods.values())
    return " / ".join(f"`{name}`" for name in names)


def _vpr_results(workdir: Path, methods: dict) -> list[str]:
    vpr = workdir / "vpr"
    lines = [f"References {_traverses(methods, 'reference')} against queries {_traverses(methods, 'query')} (as "
             "recall_curve.json records them); top-1 match within r metres (GPS).",
             "Brackets: 95% bootstrap intervals over the queries; the last column is recall@1 minus the "
             "baseline's on the same queries (paired bootstrap).", "",
             "| method | weights | queries | R@1 (25 m) | R@5 | R@10 | R@20 | R@1 - baseline |",
             "|---|---|---:|---|---:|---:|---:|---|"]
    for name, m in methods.items():
        r, interval = m["recall_at_25m"], m.get("recall_at_25m_interval", {}).get("1")
        lines.append(f"| {m.get('label', name)} | {m.get('weights', '')} | {m['queries']} | "
                     f"{percent(r['1'], interval)} | " + " | ".join(percent(r[k]) for k in ("5", "10", "20"))
                     + f" | {_versus(name, methods)} |")
    chance = next((m["chance_recall_at_25m"] for m in methods.values() if "chance_recall_at_25m" in m), None)
    if chance is not None:
        lines += ["", f"Random retrieval (a reference drawn uniformly) reaches R@1 {percent(chance)} at 25 m on "
                  "these traverses: the dashed line of the curve."]
    lines.append("")
    lines += _picture(workdir, vpr / "recall_curve.png", "Recall against localisation radius, 0-100 m")
    lines += _picture(workdir, vpr / "matches.png", "Night queries, their ground-truth reference and each "
                      "method's top match (green within 25 m, red beyond)")
    return lines


def _budget(info: dict[str, Any]) -> tuple[Any, Any, str, str]:
    """(steps, batch size, input size, what else bounds it) of a run.json."""
    config, (h, w) = info["config"], info["preprocessing"].get("size") or ("?", "?")
    if info["kind"] == "day-depth":
        extra = "pose network" if config.get("poses", "posenet") == "posenet" else f"known {config['poses']} poses"
    elif "adapt_stages" in config:
        extra = f"stages cnv-{','.join(map(str, config['adapt_stages']))}"
        if config.get("objective") == "paired":
            extra = f"paired features, {extra}"
    else:
        extra = f"ResNet generator {config.get('n_blocks')} blocks, width {config.get('ngf')}"
    return config.get("steps"), config.get("batch_size"), f"{h}x{w}", extra


def _runs_section(workdir: Path, timings: dict[str, float]) -> list[str]:
    lines = ["## Training budgets and resolved configurations", "",
             "| run | kind | steps | batch | size | setting | seconds |", "|---|---|---:|---:|---|---|---:|"]
    configs = []
    for name in _TRAINED_RUNS:
        info_path = workdir / "runs" / name / "run.json"
        if not info_path.exists():
            continue
        info = RunDir(info_path.parent).info()
        info = {**info, "inputs": portable_record(info["inputs"], info_path.parent)}   # earlier runs: absolute
        steps, batch, size, extra = _budget(info)
        lines.append(f"| {name} | {info['kind']} | {steps} | {batch} | {size} | {extra} | "
                     f"{timings.get(name, float('nan')):.0f} |")
        configs += [f"<details><summary>{name}: run.json</summary>", "", "```json",
                    json.dumps(info, indent=2, sort_keys=True), "```", "", "</details>", ""]
    return lines + [""] + configs


def write_report(profile: str, workdir: Path, stage_order: list[str] | None = None) -> Path:
    """Write `<workdir>/report.md` from the demo's outputs, timings in `stage_order` (the demo's stages) where
    given; returns its path."""
    workdir = Path(workdir)
    timings_path = workdir / "timings.json"
    timings = read_json(timings_path) if timings_path.exists() else {}
    town = default_town_dir(profile)
    command = f"vpr-night demo --profile {profile} --workdir {portable(workdir, Path.cwd())}"
    lines = [f"# vpr-night demo report (profile `{profile}`)", "",
             f"Code version `{code_version()}`; made by `{command}`.",
             "Every number below comes from the files of this run; rerun the command to reproduce it.", "",
             "## The night town", ""]
    lines += _picture(workdir, town / "preview.png", "Day and night of the same poses, depth and semantics")
    lines += _picture(workdir, town / "route-map.png", "The traverses of the town")
    lines += _depth_section(workdir) + _vpr_section(workdir) + curves_section(workdir)
    lines += _runs_section(workdir, timings)
    lines += ["## Timings per stage", "", "| stage | seconds |", "|---|---:|"]
    order = {name: i for i, name in enumerate(stage_order or [])}
    lines += [f"| {name} | {timings[name]:.1f} |" for name in sorted(timings, key=lambda n: order.get(n, len(order)))]
    lines += ["", f"Total: {sum(timings.values()) / 60:.1f} minutes.", ""]
    path = workdir / "report.md"
    write_text(path, "\n".join(lines))
    return path
