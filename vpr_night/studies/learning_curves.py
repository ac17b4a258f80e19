"""Validation scores of the demo's trainers against the samples they had seen: would more training have helped?

Each trainer logs its score on the town's validation traverses during training (adfa.training.validation,
baselines.vpr.supervised, baselines.vpr.triplets: NetVLAD and the heads) and the loop logs the stopping rule's verdict
(adfa.training.stopping). This module reads them from the run folders into one figure, one panel per run, and
one table row per run: the score at the start, at its best and at the end, the change over the last quarter of
the samples seen, the verdict (plateau reached or budget spent), the selected step and the training wall time.
"""

from __future__ import annotations

from pathlib import Path

from adfa.core.fileio import save_figure
from adfa.core.runs import RunDir

# (run folder under runs/, its name in reference.json, logged key, what it measures, lower is better)
CURVES = (("md2-day", "md2-day", "val_abs_rel", "Monodepth2 (Day): day-val Abs Rel", True),
          ("md2-night", "md2-night", "val_abs_rel", "Monodepth2 (Night): night-val Abs Rel", True),
          ("adfa", "adfa", "val_abs_rel", "ADFA: night-val Abs Rel of G_d(F_n)", True),
          ("cyclegan", "cyclegan", "val_abs_rel", "CycleGAN: night-val Abs Rel of G_d(F_d(G_A))", True),
          ("baseline-nv", "nv", "val_r1", "NetVLAD: R@1 at 25 m, night-val-query-by-day vs day-val-ref", False),
          ("baseline-obj-c5", "obj-c5", "val_class_accuracy", "Obj-C5: day-val class accuracy", False),
          ("baseline-sem-c5", "sem-c5", "val_miou", "Sem-C5: day-val mean IoU", False),
          ("baseline-ours-vlad", "ours-vlad", "val_r1", "NetVLAD head on F_d: R@1 at 25 m, as NetVLAD's", False),
          ("baseline-ours-gem", "ours-gem", "val_r1", "GeM head on F_d: R@1 at 25 m, as NetVLAD's", False))


def verdict(run: Path) -> dict:
    """The stopping rule's verdict on a run, from its log: plateau (True: reached; False: budget spent; None:
    the rule was off), the samples seen, the training wall time in minutes, and the selected step with the
    traverse it was selected on (None: no selection)."""
    if not (run / "log.jsonl").exists():
        return {"plateau": None, "samples": None, "wall_min": None, "selected_step": None, "selected_on": None}
    log = RunDir(run).read_log()
    stops, selected = [r for r in log if "stopped" in r], [r for r in log if "selected_step" in r]
    stop = stops[-1] if stops else {}
    return {"plateau": stop["stopped"] == "plateau" if stop else None, "samples": stop.get("samples"),
            "wall_min": round(stop["wall_s"] / 60, 1) if "wall_s" in stop else None,
            "selected_step": selected[-1]["selected_step"] if selected else None,
            "selected_on": selected[-1]["selected_on"] if selected else None}


def read_curve(run: Path, key: str) -> list[tuple[int, float]]:
    """(samples seen, score) of a run's held-out records, in step order (a resumed run's log holds each step once)."""
    if not (run / "log.jsonl").exists():
        return []
    return [(r["samples"], float(r[key])) for r in RunDir(run).records(key) if "samples" in r]


def late_change(points: list[tuple[int, float]]) -> float | None:
    """The score at the end minus the score a quarter of the samples earlier (None with fewer than 3 points)."""
    if len(points) < 3:
        return None
    end = points[-1][0]
    earlier = [s for n, s in points if n <= 0.75 * end]
    return points[-1][1] - earlier[-1] if earlier else None


def curve_rows(runs: Path) -> list[dict]:
    """One row per run that logged validation scores: first, best, last, samples, the late change and the rule's
    verdict (`verdict`)."""
    rows = []
    for folder, name, key, what, lower in CURVES:
        points = read_curve(runs / folder, key)
        if not points:
            continue
        scores = [s for _, s in points]
        change = late_change(points)
        rows.append({"run": name, "what": what, "first": scores[0], "best": min(scores) if lower else max(scores),
                     "last": scores[-1], "samples": points[-1][0], "late_change": change,
                     "still_improving": change is not None and (change < -0.01 * abs(scores[-1]) if lower
                                                                else change > 0.01 * abs(scores[-1])),
                     "verdict": verdict(runs / folder)})
    return rows


def training_table(runs: Path) -> dict[str, dict]:
    """reference.json's "training": each run's verdict (`verdict`), by run name."""
    return {name: verdict(runs / folder) for folder, name, *_ in CURVES if (runs / folder / "log.jsonl").exists()}


def plot_learning_curves(runs: Path, path: Path) -> Path | None:
    """learning-curves.png: one panel per run with held-out scores, against samples seen; None if none."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    found = [(what, read_curve(runs / folder, key)) for folder, _, key, what, _ in CURVES]
    found = [(what, points) for what, points in found if points]
    if not found:
        return None
    fig, axes = plt.subplots(1, len(found), figsize=(4.2 * len(found), 3.4), squeeze=False)
    for ax, (what, points) in zip(axes[0], found, strict=True):
        ax.plot(*zip(*points, strict=True), marker="o", ms=3)
        ax.set_title(what, fontsize=9)
        ax.set_xlabel("training samples seen")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def curves_section(workdir: Path) -> list[str]:
    """The report's learning-curve section: the figure and the table (empty where no run logged scores)."""
    rows = curve_rows(workdir / "runs")
    if not rows:
        return []
    figure = plot_learning_curves(workdir / "runs", workdir / "learning-curves.png")
    return ["## Learning curves", "", f"![validation scores against samples seen]({figure.name})", "",
            *curve_table(rows), ""]


def curve_table(rows: list[dict]) -> list[str]:
    """The markdown table of `curve_rows`."""
    lines = ["| run | validation score | first | best | last | samples seen | change over the last quarter | "
             "stopped by | selected step | wall (min) |", "|---|---|---:|---:|---:|---:|---|---|---:|---:|"]
    for r in rows:
        change = "n/a" if r["late_change"] is None else (
            f"{r['late_change']:+.4f} ({'still improving' if r['still_improving'] else 'flat'})")
        v = r["verdict"]
        stopped = {True: "plateau", False: "budget", None: "-"}[v["plateau"]]
        lines.append(f"| {r['run']} | {r['what']} | {r['first']:.4f} | {r['best']:.4f} | {r['last']:.4f} | "
                     f"{r['samples']:,} | {change} | {stopped} | {_dash(v['selected_step'])} | "
                     f"{_dash(v['wall_min'])} |")
    return lines


def _dash(value) -> str:
    return "-" if value is None else f"{value:,}" if isinstance(value, int) else str(value)
