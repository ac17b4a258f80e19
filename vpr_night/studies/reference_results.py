"""`docs/results/reference.json`: the reference study's numbers in one file the README, the report and checks
read, built from a finished `vpr-night demo --profile reference` workdir.

Schema: town {profile, seed}; splits {val, test} (the traverses choices were made on, and those scored once);
depth.night-test.ROW.{40,60}.{abs_rel, ...} for the rows of Table 1 (ROW one of NIGHT_ROWS) and
depth.day-test."Monodepth2 (Day)", with compare's abs_rel_ci95 and abs_rel_minus_adfa_ci95; classes.night-test.ROW
{road, sidewalk, building, car, pole, vegetation}; seeds.ADFA.{40,60}.abs_rel (one per seed); training.RUN {samples,
plateau, wall_min, selected_step, selected_on} (the stopping rule's verdict); vpr {radius_m, chance_r1,
methods.METHOD {recall {1,5,10,20}, r1_ci95, r1_minus_md2_c5_ci95, r1_minus_ours_c5_ci95, top5_hub_share,
ceiling_r1, center {recall, r1_minus_md2_c5_ci95, top5_hub_share}}} in percent; weights {md2-day, adfa}; and the
targets with their values and whether each was met.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from adfa.core.errors import UserError
from adfa.core.fileio import read_json
from adfa.evaluation.metrics import METRIC_NAMES
from adfa.evaluation.tables import row_id
from vpr_night.methods import TRAINED_HEADS
from vpr_night.studies.learning_curves import curve_rows, curve_table, training_table

# Table 1's row ids (adfa.evaluation.tables.TABLE1_ROWS) -> the row names of reference.json, which also holds
# "prior" (the demo's depth/prior.json)
DEPTH_ROWS = {"md2_day": "Monodepth2 (Day)", "adabn": "Monodepth2 (Day) + AdaBN", "md2_night": "Monodepth2 (Night)",
              "cyclegan": "CycleGAN", "adfa": "ADFA", "adfa_other": "ADFA (other town)", "ceiling": "ceiling"}
# the baselines ADFA must beat beyond the noise of the frames (Table 1's trained and trivial rows)
BASELINE_ROWS = ("Monodepth2 (Day)", "Monodepth2 (Day) + AdaBN", "Monodepth2 (Night)", "CycleGAN")
INTERVAL_KEYS = ("abs_rel_ci95", "abs_rel_minus_adfa_ci95")  # adfa compare's frame-bootstrap intervals
NIGHT_ROWS = (*DEPTH_ROWS.values(), "prior")  # reference.json's night-test rows, in Table 1's order
WEIGHTS = {"md2-day": "weights/reference/md2-day", "adfa": "weights/reference/adfa"}
# the traverses every choice was made on (validation, selection, stopping) and those scored once, at the end
SPLITS = {"val": ["day-val", "night-val", "day-val-ref", "night-val-query"],
          "test": ["day-test", "night-test", "day-ref", "night-query"]}


def _metrics(row: dict) -> dict[str, dict[str, float]]:
    """A row's metrics per cap, with compare's intervals where it wrote them."""
    return {cap: {m: row["results"][cap][m] for m in (*METRIC_NAMES, *INTERVAL_KEYS) if m in row["results"][cap]}
            for cap in ("40", "60") if cap in row["results"]}


def _depth(workdir: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """(depth, classes): Table 1's rows, the prior and day-test; and night-test's Abs Rel per semantic class of
    each row (empty where compare wrote none), under reference.json's row names."""
    depth = workdir / "depth"
    table = read_json(depth / "table1.json")
    names = {r["name"]: DEPTH_ROWS[row_id(r)] for r in table["rows"] if row_id(r) in DEPTH_ROWS}
    night = {names[r["name"]]: _metrics(r) for r in table["rows"] if r["name"] in names}
    night["prior"] = _metrics(read_json(depth / "prior.json"))
    classes = {names[name]: found for name, found in table.get("classes", {}).items() if name in names}
    return ({"night-test": night, "day-test": {"Monodepth2 (Day)": _metrics(read_json(depth / "day-test.json"))}},
            {"night-test": classes} if classes else {})


def _seeds(workdir: Path, depth: dict[str, Any]) -> dict[str, Any]:
    """ADFA's night-test Abs Rel per seed: the main run (seed 0) and the demo's repeats (depth/adfa-repeatN.json,
    in seed order), adapted from the same day model."""
    repeats = sorted((workdir / "depth").glob("adfa-repeat*.json"),
                     key=lambda path: int(path.stem.removeprefix("adfa-repeat")))
    runs = [depth["night-test"]["ADFA"], *[_metrics(read_json(path)) for path in repeats]]
    return {"ADFA": {cap: {"abs_rel": [run[cap]["abs_rel"] for run in runs]} for cap in ("40", "60")
                     if all(cap in run for run in runs)}}


def _percent(value: float) -> float:
    return round(100 * value, 2)


def _vpr(workdir: Path) -> dict[str, Any]:
    found = read_json(workdir / "vpr" / "recall_curve.json")
    methods = {}
    for name, m in found["methods"].items():
        entry = {"recall": {k: _percent(v) for k, v in m["recall_at_25m"].items()},
                 "r1_ci95": [_percent(v) for v in m["recall_at_25m_interval"]["1"]]}
        versus = m.get("versus")
        if versus is not None and versus["baseline"] == "md2-c5":
            entry["r1_minus_md2_c5_ci95"] = [_percent(v) for v in versus["interval"]]
        methods[name] = {**entry, **vpr_variants(m)}
    chance = next((m["chance_recall_at_25m"] for m in found["methods"].values() if "chance_recall_at_25m" in m),
                  None)
    return {"radius_m": found["positive_radius_m"], "chance_r1": None if chance is None else _percent(chance),
            "methods": methods}


def vpr_variants(m: dict[str, Any]) -> dict[str, Any]:
    """One method's entry of the demo's recall_curve.json -> the keys it adds to reference.json's vpr.methods, in
    percent, each where its results exist: ceiling_r1 (R@1 on the queries' day twins), r1_minus_ours_c5_ci95,
    top5_hub_share, and center and whiten, each {recall, r1_minus_md2_c5_ci95, top5_hub_share} (centred on
    day-train / night-train; whiten: then PCA-whitened on the references)."""
    entry = {"top5_hub_share": m["top5_hub_share"]} if "top5_hub_share" in m else {}
    if "ceiling" in m:
        entry["ceiling_r1"] = _percent(m["ceiling"]["recall_at_25m"]["1"])
    if "versus_ours_c5" in m:
        entry["r1_minus_ours_c5_ci95"] = [_percent(v) for v in m["versus_ours_c5"]["interval"]]
    if "versus_single_image" in m:   # a sequence row METHOD+seqL against METHOD
        entry["r1_minus_single_image_ci95"] = [_percent(v) for v in m["versus_single_image"]["interval"]]
    for mode in ("center", "whiten"):
        variant = m.get(mode)
        if variant is None:
            continue
        recall = {k: None if v is None else _percent(v) for k, v in variant["recall_at_25m"].items()}
        entry[mode] = {"recall": recall, "top5_hub_share": variant["top5_hub_share"]}
        if "versus_md2_c5" in variant:
            entry[mode]["r1_minus_md2_c5_ci95"] = [_percent(v) for v in variant["versus_md2_c5"]["interval"]]
    return entry


def _papers(name: str) -> bool:
    """Whether a row is one of the paper's single-image descriptors: no head trained here, no sequence row
    (issue 24's, `sequence_targets`)."""
    from vpr_night.sequence import single_image_name

    return single_image_name(name) is None and name not in TRAINED_HEADS


def _records(out: list[tuple[str, float, bool]]) -> list[dict]:
    """reference.json's target records of (target, value, met) triples."""
    return [{"target": name, "value": round(float(value), 4), "met": bool(met)} for name, value, met in out]


def targets(depth: dict[str, Any], vpr: dict[str, Any], other_seed: dict[str, Any] | None = None,
            seeds: dict[str, Any] | None = None) -> list[dict]:
    """The reference study's targets at 40 m, each with its value and whether it was met."""
    night = {row: m["40"]["abs_rel"] for row, m in depth["night-test"].items()}
    day = depth["day-test"]["Monodepth2 (Day)"]["40"]["abs_rel"]
    out = [("day-test Abs Rel <= 0.12", day, day <= 0.12),
           ("Monodepth2 (Day) night/day Abs Rel >= 1.5", night["Monodepth2 (Day)"] / day,
            night["Monodepth2 (Day)"] / day >= 1.5),
           ("ADFA / Monodepth2 (Day) on night-test <= 0.6", night["ADFA"] / night["Monodepth2 (Day)"],
            night["ADFA"] / night["Monodepth2 (Day)"] <= 0.6),
           ("ADFA / ceiling <= 1.3", night["ADFA"] / night["ceiling"], night["ADFA"] / night["ceiling"] <= 1.3)]
    repeats = (seeds or {}).get("ADFA", {}).get("40", {}).get("abs_rel", [])
    if len(repeats) > 1:
        worst = max(repeats) / night["Monodepth2 (Day)"]
        mean = sum(repeats) / len(repeats) / night["ceiling"]
        out += [(f"ADFA / Monodepth2 (Day) <= 0.6 for each of {len(repeats)} seeds (the worst)", worst, worst <= 0.6),
                (f"ADFA's mean over {len(repeats)} seeds / ceiling <= 1.3", mean, mean <= 1.3)]
    methods = vpr["methods"]
    best = max(m["recall"]["1"] for m in methods.values())
    if vpr["chance_r1"]:
        out.append(("best R@1 at 25 m >= 5x chance", best / vpr["chance_r1"], best >= 5 * vpr["chance_r1"]))
    ours = methods["ours-c5"]["recall"]["1"]
    others = max(m["recall"]["1"] for name, m in methods.items() if name != "ours-c5" and _papers(name))
    out.append(("ours-c5 R@1 above every other method", ours - others, ours > others))
    low = methods["ours-c5"].get("r1_minus_md2_c5_ci95", [float("nan")])[0]
    out.append(("ours-c5 minus md2-c5 R@1: 95% interval above zero", low, low > 0))
    if other_seed is not None:
        gap = other_seed["ADFA"] - other_seed["Monodepth2 (Day)"]
        out.append(("other-seed town: ADFA below Monodepth2 (Day) on night-test", gap, gap < 0))
    return _records(out)


def _separated_targets(result: dict[str, Any]) -> list[tuple[str, float, bool]]:
    """ADFA below each baseline row beyond the frames' noise, and ours-c5 above every other method (and under
    center above md2-c5) beyond the queries' noise: each the interval's bound nearest zero."""
    out = []
    night = result["depth"]["night-test"]
    for row in BASELINE_ROWS:
        interval = night.get(row, {}).get("40", {}).get("abs_rel_minus_adfa_ci95")
        if interval is not None:
            out.append((f"{row} minus ADFA Abs Rel at 40 m: 95% interval above zero", interval[0], interval[0] > 0))
    methods = result["vpr"]["methods"]
    for name, m in methods.items():  # md2-c5's is `targets`' "ours-c5 minus md2-c5" already; the heads: head_targets
        if name not in ("ours-c5", "md2-c5") and _papers(name) and "r1_minus_ours_c5_ci95" in m:
            high = m["r1_minus_ours_c5_ci95"][1]
            out.append((f"ours-c5 minus {name} R@1: 95% interval above zero", -high, high < 0))
    center = methods.get("ours-c5", {}).get("center", {}).get("r1_minus_md2_c5_ci95")
    if center is not None:
        out.append(("under center, ours-c5 minus md2-c5 R@1: 95% interval above zero", center[0], center[0] > 0))
    return out


def issue23_targets(result: dict[str, Any]) -> list[dict]:
    """The targets of a study a reviewer accepts: every trainer reached its plateau or ADFA's samples, the
    separations of `_separated_targets`, and ADFA below Monodepth2 (Day) on car and pole pixels."""
    out = _separated_targets(result)
    training = result["training"]
    adfa = (training.get("adfa") or {}).get("samples")
    for run, found in training.items():
        if run != "adfa" and adfa and found["samples"] is not None:
            share = found["samples"] / adfa
            out.append((f"{run}: plateau reached or >= ADFA's samples (its share)", share,
                        bool(found["plateau"]) or share >= 1))
    classes = result["classes"].get("night-test", {})
    for name in ("car", "pole"):
        ours, day = (classes.get(row, {}).get(name) for row in ("ADFA", "Monodepth2 (Day)"))
        if ours is not None and day is not None:
            out.append((f"ADFA / Monodepth2 (Day) Abs Rel on {name} pixels < 1", ours / day, ours < day))
    return _records(out)


def head_targets(vpr: dict[str, Any]) -> list[dict]:
    """Issue 24's targets of the heads trained on F_d: the better of ours-vlad and ours-gem (by the lower bound of its
    paired interval against ours-c5) above ours-c5 beyond the queries' noise, and above its F_d control (md2-vlad or
    md2-gem), which shows the adaptation carries through the head; none where the heads were not queried."""
    methods = vpr["methods"]
    heads = [name for name in ("ours-vlad", "ours-gem") if "r1_minus_ours_c5_ci95" in methods.get(name, {})]
    if not heads:
        return []
    best = max(heads, key=lambda name: methods[name]["r1_minus_ours_c5_ci95"][0])
    low = methods[best]["r1_minus_ours_c5_ci95"][0]
    out = [(f"{best} (the better head) minus ours-c5 R@1: 95% interval above zero", low, low > 0)]
    control = best.replace("ours-", "md2-")
    if control in methods:
        gap = methods[best]["recall"]["1"] - methods[control]["recall"]["1"]
        out.append((f"{best} minus {control} R@1 (F_n against F_d under one head)", gap, gap > 0))
    return _records(out)


SEQUENCE_R1 = 30.0   # issue 24: the best sequence row's R@1 at 25 m, percent
HUB_SHARE = 25.0     # issue 24: the best single-image setting's top-5 hub share, percent


def sequence_targets(vpr: dict[str, Any]) -> list[dict]:
    """Issue 24's targets of sequence matching and hubness: the best sequence row (any method, any
    normalisation) at R@1 >= SEQUENCE_R1 with its paired interval against its own single-image row above zero,
    and the best single-image setting (any method under l2, center or whiten) with at most HUB_SHARE% of the
    queries on its 5 most-returned references; none where there is no such row."""
    from vpr_night.sequence import single_image_name

    methods, out = vpr["methods"], []
    sequences = {name: m for name, m in methods.items() if single_image_name(name) is not None}
    if sequences:
        best = max(sequences, key=lambda name: sequences[name]["recall"]["1"])
        r1 = sequences[best]["recall"]["1"]
        out.append((f"{best} (the best sequence row) R@1 >= {SEQUENCE_R1:g}%", r1, r1 >= SEQUENCE_R1))
        low = sequences[best].get("r1_minus_single_image_ci95", [float("nan")])[0]
        out.append((f"{best} minus {single_image_name(best)} R@1: 95% interval above zero", low, low > 0))
    settings = [(f"{name}+{mode}" if mode else name, entry) for name, m in methods.items()
                if single_image_name(name) is None
                for mode, entry in ((None, m), ("center", m.get("center")), ("whiten", m.get("whiten")))
                if entry is not None and "top5_hub_share" in entry]
    if settings:
        name, entry = max(settings, key=lambda setting: setting[1]["recall"]["1"])
        share = entry["top5_hub_share"]
        out.append((f"{name} (the best single-image setting): top-5 hub share <= {HUB_SHARE:g}%", share,
                    share <= HUB_SHARE))
    return _records(out)


def _other_seed(workdir: Path) -> dict[str, float] | None:
    """Night-test Abs Rel at 40 m of the day model and ADFA on the other town (the demo's seed1-*.json)."""
    depth = workdir / "depth"
    files = {"Monodepth2 (Day)": depth / "seed1-md2-day.json", "ADFA": depth / "seed1-adfa.json"}
    if not all(path.exists() for path in files.values()):
        return None
    return {row: read_json(path)["results"]["40"]["abs_rel"] for row, path in files.items()}


def check_reference_workdir(workdir: Path) -> None:
    """Refuse a workdir its records do not show as a reference-profile demo's: reference.json, reference.md,
    the shipped weights and the README's block hold the reference study's numbers only."""
    from vpr_night.studies.demo import workdir_profile

    found = workdir_profile(Path(workdir))
    if found is None:
        raise UserError(f"--workdir {workdir}: records no demo profile (no demo.json nor stages/town.done): "
                        "reference results come from a `vpr-night demo --profile reference` workdir only")
    if found[0] != "reference":
        raise UserError(f"--workdir {workdir}: made by the {found[0]!r} profile ({found[1]}), not 'reference': "
                        "its numbers are not the reference study's; nothing written")


def build_reference_results(workdir: str | Path, seed: int = 0, other_seed: dict[str, Any] | None = None
                            ) -> dict[str, Any]:
    """reference.json's content from a finished reference demo in `workdir`; `other_seed` holds the trained
    models' night-test Abs Rel at 40 m on a town of another seed ({"ADFA": x, "Monodepth2 (Day)": y}), by
    default read from the demo's evaluation on its other town."""
    workdir = Path(workdir)
    try:
        (depth, classes), vpr = _depth(workdir), _vpr(workdir)
    except KeyError as err:
        raise UserError(f"{workdir}: the demo's results lack {err}: is the reference demo complete?") from None
    other_seed = other_seed if other_seed is not None else _other_seed(workdir)
    seeds = _seeds(workdir, depth)
    result = {"town": {"profile": "reference", "seed": seed}, "splits": SPLITS, "depth": depth, "vpr": vpr,
              "seeds": seeds, "classes": classes, "training": training_table(workdir / "runs"), "weights": WEIGHTS}
    if other_seed is not None:
        result["other_seed"] = other_seed
    result["targets"] = (targets(depth, vpr, other_seed, seeds) + issue23_targets(result) + head_targets(vpr)
                         + sequence_targets(vpr))
    return result


FIGURES = (("depth/fig4_qualitative.png", "Night input, every Table 1 row's depth and the ground truth (Fig. 4)"),
           ("vpr/recall_curve.png", "Recall against localisation radius with 95% bands; random retrieval dashed"),
           ("learning-curves.png", "Held-out scores of every trainer against the samples it had seen"))


def _targets_table(result: dict[str, Any]) -> list[str]:
    return ["| target | value | met |", "|---|---:|---|",
            *[f"| {t['target']} | {t['value']} | {'yes' if t['met'] else 'no'} |" for t in result["targets"]]]


def _depth_table(result: dict[str, Any], caps: tuple[str, ...] | None = None) -> list[str]:
    """Table 1 (night-test) per cap, then day-test's row at 40 m."""
    from adfa.evaluation.report import to_markdown

    night = result["depth"]["night-test"]
    rows = [{"name": name, "results": night[name], "reference": name in ("ceiling", "prior")}
            for name in NIGHT_ROWS if name in night]  # Table 1's order, whatever the JSON's
    day = result["depth"]["day-test"]["Monodepth2 (Day)"]["40"]
    return [to_markdown(rows, caps), "", "Day-test, Monodepth2 (Day), 40 m: "
            + ", ".join(f"{m} {day[m]:.4f}" for m in METRIC_NAMES) + "."]


def _span(interval) -> str:
    """"[+lo, +hi]" of a paired interval in points, "-" where there is none."""
    return "-" if interval is None else f"[{interval[0]:+.1f}, {interval[1]:+.1f}]"


def _interval_table(result: dict[str, Any]) -> list[str]:
    """compare's interval table (`adfa.evaluation.intervals`) of the night-test rows that carry intervals."""
    from adfa.evaluation.intervals import INTERVAL, intervals_markdown

    night = result["depth"]["night-test"]
    rows = [{"name": name, "results": night[name]} for name in NIGHT_ROWS
            if INTERVAL in night.get(name, {}).get("40", {})]
    return [intervals_markdown(rows)] if rows else []


def _classes_table(result: dict[str, Any]) -> list[str]:
    """compare's per-class table (`adfa.evaluation.by_class`) of night-test's rows, in Table 1's order."""
    from adfa.evaluation.by_class import classes_markdown

    classes = result["classes"].get("night-test", {})
    if not classes:
        return []
    return ["## Night-test depth by semantic class", "",
            classes_markdown({row: classes[row] for row in NIGHT_ROWS if row in classes})]


def _vpr_table(result: dict[str, Any]) -> list[str]:
    vpr = result["vpr"]
    lines = [f"Recall@N at {vpr['radius_m']:g} m in percent, the 95% bootstrap interval of R@1, R@1 minus md2-c5's "
             f"and minus ours-c5's on the same queries (paired bootstrap); under `center` (each domain centred on "
             f"its training frames' mean) R@1 and minus md2-c5's; the share of queries the 5 most-returned "
             f"references take (l2 / center); and R@1 of the queries' day twins (ceiling). Random retrieval: "
             f"{vpr['chance_r1']}%.", "",
             "| method | R@1 | R@5 | R@10 | R@20 | R@1 95% | minus md2-c5 95% | minus ours-c5 95% | center R@1 | "
             "center minus md2-c5 95% | top-5 hub share | ceiling R@1 |",
             "|---|---:|---:|---:|---:|---|---|---|---:|---|---|---:|"]
    for name, m in sorted(vpr["methods"].items()):
        center = m.get("center", {})
        hubs = " / ".join(f"{h:.0f}%" for h in (m.get("top5_hub_share"), center.get("top5_hub_share"))
                          if h is not None) or "-"
        center_r1 = center.get("recall", {}).get("1")
        lines.append(f"| {name} | " + " | ".join(f"{m['recall'][k]:.1f}" for k in ("1", "5", "10", "20"))
                     + f" | [{m['r1_ci95'][0]:.1f}, {m['r1_ci95'][1]:.1f}] | "
                     + " | ".join([_span(m.get("r1_minus_md2_c5_ci95")),
                                   _span(m.get("r1_minus_ours_c5_ci95")),
                                   "-" if center_r1 is None else f"{center_r1:.1f}",
                                   _span(center.get("r1_minus_md2_c5_ci95")), hubs,
                                   "-" if m.get("ceiling_r1") is None else f"{m['ceiling_r1']:.1f}"]) + " |")
    return lines


README_START = "<!-- reference-results: made by `vpr-night reference-results --readme`; do not edit -->"
README_END = "<!-- reference-results end -->"


def readme_block(result: dict[str, Any]) -> str:
    """The README's headline tables, from reference.json alone: Table 1 at 40 m, day-test, place
    recognition and the targets, between README_START and README_END."""
    return "\n".join([README_START, "", "Night-test depth, Monodepth2 protocol, median scaling:", "",
                      *_depth_table(result, ("40",)), "", "Place recognition, night-query against day-ref:", "",
                      *_vpr_table(result), "", "The study's targets:", "", *_targets_table(result), "",
                      README_END])


def replace_readme_block(text: str, block: str, what: str = "README") -> str:
    """`text` with its reference-results block replaced by `block`."""
    if text.count(README_START) != 1 or text.count(README_END) != 1:
        raise UserError(f"{what}: needs exactly one reference-results block, the lines {README_START!r} and "
                        f"{README_END!r}")
    head, rest = text.split(README_START)
    return head + block + rest.split(README_END, 1)[1]


def _other_rows(workdir: Path) -> list[str]:
    """Table 1's rows outside reference.json's schema (the paired-supervision reference), as bullet lines."""
    rows = [r for r in read_json(workdir / "depth" / "table1.json")["rows"] if row_id(r) not in DEPTH_ROWS]
    if not rows:
        return []
    lines = ["Also in the demo's Table 1, outside reference.json's rows (a reference, not a method):", ""]
    for row in rows:
        caps = ", ".join(f"{row['results'][cap]['abs_rel']:.4f} at {cap} m" for cap in ("40", "60")
                         if cap in row["results"])
        lines.append(f"- {row['name']}: Abs Rel {caps}")
    return [*lines, ""]


def reference_markdown(result: dict[str, Any], workdir: Path, command: str, figures: dict[str, str]) -> str:
    """docs/results/reference.md: the targets, Table 1, day-test, Table 2, place recognition, the figures and
    the budgets, from `result` (reference.json) and the demo's workdir; `figures` maps a workdir file to the
    path the document shows it under."""
    from vpr_night.studies.demo import recorded_cuts

    cuts = recorded_cuts(workdir)
    lines = ["# The reference study", "", f"Made by `{command}`; every number below is in "
             "`reference.json` beside this file.", "",
             *([f"Not run, to fit the study's budget (`vpr-night demo`): {'; '.join(cuts)}.", ""] if cuts else []),
             "## Targets", "", *_targets_table(result), "",
             "## Night-time depth: Table 1 (night-test, Monodepth2 protocol, median scaling)", "",
             *_depth_table(result), "", *_interval_table(result)]
    lines += _other_rows(workdir) + _classes_table(result)
    table2 = workdir / "depth" / "ablation" / "table2.md"
    if table2.exists():
        lines += ["## Table 2: which stages to adapt", "", table2.read_text().strip(), ""]
    lines += ["## Place recognition (night-query against day-ref)", "", *_vpr_table(result), ""]
    for source, caption in FIGURES:
        if source in figures:
            lines += [f"![{caption}]({figures[source]})", "", f"*{caption}*", ""]
    lines += ["## Learning curves (validation traverses)", "", *curve_table(curve_rows(workdir / "runs"))]
    timings = read_json(workdir / "timings.json") if (workdir / "timings.json").exists() else {}
    lines += ["", "## Budgets: wall time per stage (2-core CPU)", "", "| stage | minutes |", "|---|---:|"]
    lines += [f"| {name} | {seconds / 60:.1f} |" for name, seconds in timings.items()]
    lines += [f"| total | {sum(timings.values()) / 60:.1f} |", "", *hosts_table(workdir)]
    return "\n".join(lines)


def hosts_table(workdir: Path) -> list[str]:
    """The machines the stages ran on (the demo's hosts.json, one row per invocation that ran a stage): their
    CPU and the fp32 matrix-product rate measured as it started, and the stages each finished."""
    path = workdir / "hosts.json"
    if not path.exists():
        return []
    lines = ["Each stage's minutes above came from the machine of its row here (`hosts.json`; the rate is a "
             "2048^2 fp32 matrix product at the run's threads, measured as the invocation started):", "",
             "| started | CPU | cores / threads | fp32 GFLOP/s | stages finished (minutes) |", "|---|---|---|---:|---|"]
    for host in read_json(path):
        done = ", ".join(f"{name} {seconds / 60:.1f}" for name, seconds in host["stages"].items()) or "none"
        lines.append(f"| {host['started']} | {host['cpu']} | {host['cores']} / {host['threads']} | "
                     f"{host['fp32_gflops']:g} | {done} |")
    return [*lines, ""]


def ship_weights(workdir: Path, out: Path, result: dict[str, Any], command: str) -> dict[str, Any]:
    """Export the demo's md2-day and adfa runs into `out` (weights/reference) with a manifest recording the
    files' sha256, the command and code version, the town and the metrics measured at export."""
    from adfa.core.runs import RunDir, code_version
    from adfa.inference.manifest import MANIFEST, verify_manifest, write_manifest
    from adfa.inference.weights import export_weights

    runs = Path(workdir) / "runs"
    (out / MANIFEST).unlink(missing_ok=True)  # the weights it lists are replaced: a new one is written below
    export_weights(runs / "md2-day", out / "md2-day", overwrite=True)
    export_weights(runs / "adfa", out / "adfa", day_model="../md2-day", overwrite=True)
    night, day = result["depth"]["night-test"], result["depth"]["day-test"]
    record = {"command": command, "code_version": code_version(), "town": result["town"],
              "trained_by": {name: RunDir(runs / name).info().get("code_version") for name in ("md2-day", "adfa")},
              "metrics_40m_abs_rel": {"md2-day on day-test": day["Monodepth2 (Day)"]["40"]["abs_rel"],
                                      "md2-day on night-test": night["Monodepth2 (Day)"]["40"]["abs_rel"],
                                      "adfa on night-test": night["ADFA"]["40"]["abs_rel"]}}
    write_manifest(out, ["md2-day", "adfa"], record)
    return verify_manifest(out)
