"""docs/results/reference.json from a reference demo's files: the issue's schema, row names and targets."""

import argparse
import dataclasses
import json

import pytest
from depth_fixtures import make_day_run, make_night_run

from adfa.core.errors import UserError
from adfa.evaluation.metrics import METRIC_NAMES
from adfa.inference.predictor import load_predictor
from adfa.train_day.config import PROFILES
from vpr_night.commands import reference_results


def _row(name, abs_rel, row_id=None):
    caps = {cap: {m: abs_rel if m == "abs_rel" else 0.5 for m in METRIC_NAMES} for cap in ("40", "60")}
    return {"name": name, "results": caps, **({"id": row_id} if row_id else {})}


def _method(r1, low, high, versus=None):
    m = {"recall_at_25m": {"1": r1, "5": r1 + 0.1, "10": r1 + 0.2, "20": r1 + 0.3},
         "recall_at_25m_interval": {"1": [low, high]}, "chance_recall_at_25m": 0.02}
    if versus:
        m["versus"] = {"baseline": "md2-c5", "difference": versus[0], "interval": list(versus[1:])}
    return m


@pytest.fixture
def workdir(tmp_path):
    depth, vpr = tmp_path / "depth", tmp_path / "vpr"
    depth.mkdir()
    vpr.mkdir()
    # ids as `adfa compare` writes them; the CycleGAN row without one, as tables written before rows had ids
    rows = [_row("Monodepth2 (Day)", 0.30, "md2_day"), _row("Monodepth2 (Night)", 0.35, "md2_night"),
            _row("CycleGAN", 0.28), _row("ADFA (other town)", 0.2, "adfa_other"), _row("ADFA", 0.17, "adfa"),
            _row("Paired features (reference)", 0.15, "paired"),
            _row("Monodepth2 (Day) on the day twin (ceiling)", 0.14, "ceiling")]
    (depth / "table1.json").write_text(json.dumps({"rows": rows}))
    (depth / "prior.json").write_text(json.dumps(_row("prior", 0.4)))
    (depth / "day-test.json").write_text(json.dumps(_row("Monodepth2 (Day)", 0.11)))
    methods = {"ours-c5": _method(0.40, 0.35, 0.45, (0.1, 0.05, 0.15)), "md2-c5": _method(0.30, 0.25, 0.35),
               "nv": _method(0.2, 0.15, 0.25, (-0.1, -0.15, -0.05))}
    (vpr / "recall_curve.json").write_text(json.dumps({"positive_radius_m": 25.0, "methods": methods}))
    (tmp_path / "timings.json").write_text(json.dumps({"town": 600.0, "md2-day": 3000.0}))
    (tmp_path / "demo.json").write_text(json.dumps({"profile": "reference"}))   # as `vpr-night demo` records it
    for seed, abs_rel in ((2, 0.178), (1, 0.175)):  # ADFA's repeats (depth/adfa-repeatN.json), seed 0 being "ADFA"
        (depth / f"adfa-repeat{seed}.json").write_text(json.dumps(_row(f"ADFA (repeat, seed {seed})", abs_rel)))
    adfa = tmp_path / "runs" / "adfa"
    adfa.mkdir(parents=True)
    log = [{"step": 0, "samples": 0, "val_abs_rel": 0.3, "wall_s": 1.0},
           {"step": 500, "samples": 4000, "val_abs_rel": 0.2, "wall_s": 600.0, "selected_step": 500,
            "selected_on": "night-val"},
           {"step": 500, "stopped": "plateau", "samples": 4000, "wall_s": 600.0}]
    (adfa / "log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in log))
    return tmp_path


def run(*argv):
    parser = argparse.ArgumentParser()
    reference_results.configure(parser)
    reference_results.run(parser.parse_args([str(a) for a in argv]))


def test_reference_json_has_the_issue_schema(workdir, tmp_path):
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"ADFA": 0.2, "Monodepth2 (Day)": 0.3}))
    run("--workdir", workdir, "--out", tmp_path / "docs", "--other-seed", other)
    result = json.loads((tmp_path / "docs" / "reference.json").read_text())
    assert result["town"] == {"profile": "reference", "seed": 0}
    assert set(result["depth"]["night-test"]) == {"Monodepth2 (Day)", "Monodepth2 (Night)", "CycleGAN", "ADFA",
                                                  "ADFA (other town)", "ceiling", "prior"}  # no paired row
    assert result["depth"]["night-test"]["ceiling"]["40"]["abs_rel"] == 0.14
    assert set(result["depth"]["night-test"]["ADFA"]["60"]) == set(METRIC_NAMES)
    assert result["depth"]["day-test"]["Monodepth2 (Day)"]["40"]["abs_rel"] == 0.11
    ours = result["vpr"]["methods"]["ours-c5"]
    assert ours["recall"] == {"1": 40.0, "5": 50.0, "10": 60.0, "20": 70.0}
    assert ours["r1_ci95"] == [35.0, 45.0] and ours["r1_minus_md2_c5_ci95"] == [5.0, 15.0]
    assert "r1_minus_md2_c5_ci95" not in result["vpr"]["methods"]["md2-c5"]
    assert result["vpr"]["chance_r1"] == 2.0 and result["vpr"]["radius_m"] == 25.0
    assert result["weights"] == {"md2-day": "weights/reference/md2-day", "adfa": "weights/reference/adfa"}
    assert result["splits"]["val"] == ["day-val", "night-val", "day-val-ref", "night-val-query"]
    assert not set(result["splits"]["val"]) & set(result["splits"]["test"])
    assert result["seeds"]["ADFA"]["40"]["abs_rel"] == [0.17, 0.175, 0.178]  # in seed order
    assert result["training"] == {"adfa": {"plateau": True, "samples": 4000, "wall_min": 10.0, "selected_step": 500,
                                           "selected_on": "night-val"}}
    met = {t["target"]: t["met"] for t in result["targets"]}
    assert met["ADFA / Monodepth2 (Day) <= 0.6 for each of 3 seeds (the worst)"]  # 0.178 / 0.30
    assert met["ADFA's mean over 3 seeds / ceiling <= 1.3"]  # 0.1743 / 0.14
    assert met["day-test Abs Rel <= 0.12"] and met["Monodepth2 (Day) night/day Abs Rel >= 1.5"]
    assert met["ADFA / Monodepth2 (Day) on night-test <= 0.6"]  # 0.17 / 0.30 = 0.567
    assert met["ADFA / ceiling <= 1.3"] and met["best R@1 at 25 m >= 5x chance"]
    assert met["ours-c5 minus md2-c5 R@1: 95% interval above zero"]
    assert met["other-seed town: ADFA below Monodepth2 (Day) on night-test"]
    text = (tmp_path / "docs" / "reference.md").read_text()
    assert "| ours-c5 | 40.0 | 50.0 | 60.0 | 70.0 | [35.0, 45.0] | [+5.0, +15.0] |" in text
    assert "| total | 60.0 |" in text
    assert "- Paired features (reference): Abs Rel 0.1500 at 40 m, 0.1500 at 60 m" in text  # not in the JSON


def test_an_incomplete_workdir_is_named(workdir, tmp_path):
    (workdir / "depth" / "prior.json").unlink()
    with pytest.raises(UserError, match="prior.json: file not found"):
        run("--workdir", workdir, "--out", tmp_path / "docs")



def test_the_page_says_which_rows_the_study_went_without(workdir, tmp_path):
    run("--workdir", workdir, "--out", tmp_path / "full")
    assert "Not run" not in (tmp_path / "full" / "reference.md").read_text()
    (workdir / "demo.json").write_text(json.dumps({"profile": "reference", "without": ["ablation"]}))
    run("--workdir", workdir, "--out", tmp_path / "cut")
    assert ("Not run, to fit the study's budget (`vpr-night demo`): Table 2, the stage ablation "
            "(`--without ablation`).") in (tmp_path / "cut" / "reference.md").read_text()

def test_weights_are_shipped_with_a_manifest_of_the_run(workdir, tmp_path):
    day = make_day_run(workdir / "runs" / "md2-day", dataclasses.replace(PROFILES["tiny"], poses="vo"))
    make_night_run(workdir / "runs" / "adfa", day)
    run("--workdir", workdir, "--out", tmp_path / "docs", "--weights-out", tmp_path / "weights")
    manifest = json.loads((tmp_path / "weights" / "manifest.json").read_text())
    assert manifest["town"] == {"profile": "reference", "seed": 0}
    assert manifest["metrics_40m_abs_rel"] == {"md2-day on day-test": 0.11, "md2-day on night-test": 0.30,
                                               "adfa on night-test": 0.17}
    assert "adfa/run.json" in manifest["files"] and manifest["command"].startswith("vpr-night reference-results")
    assert load_predictor(tmp_path / "weights" / "adfa").input_size == (64, 64)


def test_missed_targets_are_recorded_as_missed():
    from vpr_night.studies.reference_results import targets

    caps = {"40": {"abs_rel": 0.3}}
    depth = {"night-test": {"Monodepth2 (Day)": caps, "ADFA": {"40": {"abs_rel": 0.29}},
                            "ceiling": {"40": {"abs_rel": 0.1}}},
             "day-test": {"Monodepth2 (Day)": {"40": {"abs_rel": 0.25}}}}
    vpr = {"chance_r1": 10.0, "methods": {"ours-c5": {"recall": {"1": 20.0}, "r1_minus_md2_c5_ci95": [-3.0, 4.0]},
                                          "md2-c5": {"recall": {"1": 21.0}}}}
    found = {t["target"]: (t["value"], t["met"]) for t in targets(depth, vpr)}
    assert not any(met for _, met in found.values())
    assert found["day-test Abs Rel <= 0.12"] == (0.25, False) and found["ADFA / ceiling <= 1.3"] == (2.9, False)


def test_the_heads_have_targets_of_their_own_and_leave_the_papers_to_the_papers_methods():
    from vpr_night.studies.reference_results import head_targets, targets

    depth = {"night-test": {row: {"40": {"abs_rel": 0.2}} for row in ("Monodepth2 (Day)", "ADFA", "ceiling")},
             "day-test": {"Monodepth2 (Day)": {"40": {"abs_rel": 0.1}}}}
    methods = {"ours-c5": {"recall": {"1": 20.0}}, "md2-c5": {"recall": {"1": 10.0}},
               "ours-vlad": {"recall": {"1": 26.0}, "r1_minus_ours_c5_ci95": [1.5, 10.0]},
               "ours-gem": {"recall": {"1": 30.0}, "r1_minus_ours_c5_ci95": [-1.0, 20.0]},
               "md2-vlad": {"recall": {"1": 27.0}}, "md2-gem": {"recall": {"1": 5.0}},
               "ours-gem+seq10": {"recall": {"1": 40.0}}}
    vpr = {"chance_r1": 2.0, "methods": methods}
    paper = {t["target"]: t for t in targets(depth, vpr)}
    assert paper["ours-c5 R@1 above every other method"] == {"target": "ours-c5 R@1 above every other method",
                                                              "value": 10.0, "met": True}   # md2-c5, not the heads
    found = [(t["target"], t["value"], t["met"]) for t in head_targets(vpr)]
    assert found == [("ours-vlad (the better head) minus ours-c5 R@1: 95% interval above zero", 1.5, True),
                     ("ours-vlad minus md2-vlad R@1 (F_n against F_d under one head)", -1.0, False)]
    assert head_targets({"methods": {"ours-c5": methods["ours-c5"]}}) == []   # heads not queried


def test_sequence_rows_have_targets_of_their_own_and_the_best_single_image_setting_its_hub_share():
    from vpr_night.studies.reference_results import sequence_targets, targets

    depth = {"night-test": {row: {"40": {"abs_rel": 0.2}} for row in ("Monodepth2 (Day)", "ADFA", "ceiling")},
             "day-test": {"Monodepth2 (Day)": {"40": {"abs_rel": 0.1}}}}
    methods = {"ours-c5": {"recall": {"1": 20.0}, "top5_hub_share": 60.0,
                           "center": {"recall": {"1": 24.0}, "top5_hub_share": 30.0},
                           "whiten": {"recall": {"1": 22.0}, "top5_hub_share": 10.0}},
               "md2-c5": {"recall": {"1": 10.0}, "top5_hub_share": 98.0},
               "md2-c5+seq10": {"recall": {"1": 25.0}},     # above ours-c5, but not a single-image method
               "ours-c5+seq10": {"recall": {"1": 33.0}, "r1_minus_single_image_ci95": [4.0, 22.0]},
               "ours-c5+center+seq10": {"recall": {"1": 31.0}, "r1_minus_single_image_ci95": [-1.0, 15.0]}}
    vpr = {"chance_r1": 2.0, "methods": methods}
    paper = {t["target"]: t["value"] for t in targets(depth, vpr)}
    assert paper["ours-c5 R@1 above every other method"] == 10.0          # against md2-c5, not md2-c5+seq10
    found = [(t["target"], t["value"], t["met"]) for t in sequence_targets(vpr)]
    assert found == [("ours-c5+seq10 (the best sequence row) R@1 >= 30%", 33.0, True),
                     ("ours-c5+seq10 minus ours-c5 R@1: 95% interval above zero", 4.0, True),
                     ("ours-c5+center (the best single-image setting): top-5 hub share <= 25%", 30.0, False)]
    assert sequence_targets({"methods": {"md2-c5": {"recall": {"1": 1.0}}}}) == []   # nothing to say


def test_readme_block_is_rewritten_from_reference_json_and_nothing_else(workdir, tmp_path):
    from vpr_night.studies.reference_results import README_END, README_START

    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\nintro\n\n{README_START}\nstale numbers\n{README_END}\n\n## next\n")
    run("--workdir", workdir, "--out", tmp_path / "docs", "--readme", readme)
    text = readme.read_text()
    assert text.startswith("# title\n\nintro\n\n" + README_START) and text.endswith(README_END + "\n\n## next\n")
    assert "stale numbers" not in text and "**Max depth 60 m**" not in text  # the README shows 40 m only
    assert "| ours-c5 | 40.0 | 50.0 | 60.0 | 70.0 | [35.0, 45.0] | [+5.0, +15.0] |" in text
    assert "| *ceiling* | 0.1400 |" in text and "| day-test Abs Rel <= 0.12 | 0.11 | yes |" in text
    again = readme.read_text()
    run("--workdir", workdir, "--out", tmp_path / "docs", "--readme", readme)
    assert readme.read_text() == again  # idempotent
    readme.write_text("# no block\n")
    with pytest.raises(UserError, match="needs exactly one reference-results block"):
        run("--workdir", workdir, "--out", tmp_path / "docs", "--readme", readme)
    assert readme.read_text() == "# no block\n"  # left as it was


def test_rows_are_read_by_id_whatever_their_display_name(workdir, tmp_path):
    table = workdir / "depth" / "table1.json"
    rows = json.loads(table.read_text())["rows"]
    rows[4]["name"] = "ADFA (ours, renamed)"   # id "adfa"
    rows[0]["name"] = "ADFA"                   # id "md2_day": a display name never decides the row
    table.write_text(json.dumps({"rows": rows}))
    run("--workdir", workdir, "--out", tmp_path / "docs")
    night = json.loads((tmp_path / "docs" / "reference.json").read_text())["depth"]["night-test"]
    assert (night["ADFA"]["40"]["abs_rel"], night["Monodepth2 (Day)"]["40"]["abs_rel"]) == (0.17, 0.30)


@pytest.mark.parametrize("record", ["demo.json", "marker", None])
def test_a_workdir_of_another_or_no_recorded_profile_is_refused_and_nothing_written(workdir, tmp_path, record):
    from vpr_night.studies.reference_results import README_END, README_START

    (workdir / "demo.json").unlink()
    if record == "demo.json":
        (workdir / "demo.json").write_text(json.dumps({"profile": "tiny"}))
    elif record == "marker":   # a workdir of before demo.json: its town stage's command line
        (workdir / "stages").mkdir()
        (workdir / "stages" / "town.done").write_text("adfa make-town --profile demo --preview\n")
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n{README_START}\nthe reference numbers\n{README_END}\n")
    docs = tmp_path / "docs"
    with pytest.raises(UserError, match="records no demo profile" if record is None else
                       f"made by the '{'tiny' if record == 'demo.json' else 'demo'}' profile .*not 'reference'"):
        run("--workdir", workdir, "--out", docs, "--readme", readme, "--weights-out", tmp_path / "weights")
    assert readme.read_text() == f"# title\n{README_START}\nthe reference numbers\n{README_END}\n"
    assert not docs.exists() and not (tmp_path / "weights").exists()


def test_intervals_classes_and_vpr_variants_reach_the_json_the_targets_and_the_page(workdir, tmp_path):
    table = json.loads((workdir / "depth" / "table1.json").read_text())
    for row in table["rows"]:
        for result in row["results"].values():
            result["abs_rel_ci95"] = [result["abs_rel"] - 0.01, result["abs_rel"] + 0.01]
            if row["name"] != "ADFA":
                result["abs_rel_minus_adfa_ci95"] = [result["abs_rel"] - 0.19, result["abs_rel"] - 0.15]
    table["rows"].append(_row("Monodepth2 (Day) + AdaBN", 0.25, "adabn"))
    table["rows"][-1]["results"]["40"]["abs_rel_minus_adfa_ci95"] = [-0.01, 0.09]  # not separated
    labels = ("road", "sidewalk", "building", "car", "pole", "vegetation")
    table["classes"] = {"ADFA": dict.fromkeys(labels, 0.2), "Monodepth2 (Day)": {**dict.fromkeys(labels, 0.3),
                                                                                "pole": None}}
    (workdir / "depth" / "table1.json").write_text(json.dumps(table))
    curve = json.loads((workdir / "vpr" / "recall_curve.json").read_text())
    curve["methods"]["md2-c5"].update(versus_ours_c5={"interval": [-0.15, -0.05]}, top5_hub_share=98.0)
    curve["methods"]["nv"].update(versus_ours_c5={"interval": [-0.25, 0.01]})
    curve["methods"]["ours-c5"].update(ceiling={"recall_at_25m": {"1": 0.6}}, top5_hub_share=66.0, center={
        "recall_at_25m": {"1": 0.45}, "top5_hub_share": 40.0, "versus_md2_c5": {"interval": [0.02, 0.08]}},
        whiten={"recall_at_25m": {"1": 0.5}, "top5_hub_share": 20.0})
    (workdir / "vpr" / "recall_curve.json").write_text(json.dumps(curve))
    run("--workdir", workdir, "--out", tmp_path / "docs")
    result = json.loads((tmp_path / "docs" / "reference.json").read_text())
    night = result["depth"]["night-test"]
    assert night["CycleGAN"]["40"]["abs_rel_ci95"] == pytest.approx([0.27, 0.29])
    assert "abs_rel_minus_adfa_ci95" not in night["ADFA"]["40"]
    assert night["Monodepth2 (Day) + AdaBN"]["40"]["abs_rel"] == 0.25
    assert result["classes"]["night-test"]["Monodepth2 (Day)"]["pole"] is None
    ours = result["vpr"]["methods"]["ours-c5"]
    assert ours["ceiling_r1"] == 60.0 and ours["center"]["r1_minus_md2_c5_ci95"] == [2.0, 8.0]
    assert ours["whiten"] == {"recall": {"1": 50.0}, "top5_hub_share": 20.0}   # no md2-c5+whiten: no interval
    assert result["vpr"]["methods"]["md2-c5"]["r1_minus_ours_c5_ci95"] == [-15.0, -5.0]
    met = {t["target"]: t["met"] for t in result["targets"]}
    assert met["CycleGAN minus ADFA Abs Rel at 40 m: 95% interval above zero"]  # [0.09, 0.13]
    assert not met["Monodepth2 (Day) + AdaBN minus ADFA Abs Rel at 40 m: 95% interval above zero"]
    assert met["ours-c5 minus md2-c5 R@1: 95% interval above zero"]
    assert not met["ours-c5 minus nv R@1: 95% interval above zero"]
    assert met["under center, ours-c5 minus md2-c5 R@1: 95% interval above zero"]
    assert met["ADFA / Monodepth2 (Day) Abs Rel on car pixels < 1"]
    assert "ADFA / Monodepth2 (Day) Abs Rel on pole pixels < 1" not in met  # no pole pixels: no claim
    text = (tmp_path / "docs" / "reference.md").read_text()
    assert "| CycleGAN | 0.2800 [0.2700, 0.2900] | [+0.0900, +0.1300] | 0.2800 [0.2700, 0.2900] |" in text
    assert "| Monodepth2 (Day) | 0.3000 | 0.3000 | 0.3000 | 0.3000 | — | 0.3000 |" in text
    assert "| 45.0 | [+2.0, +8.0] | 66% / 40% | 60.0 |" in text


def test_the_budget_names_the_machine_each_stage_ran_on(tmp_path):
    from vpr_night.studies.reference_results import hosts_table

    assert hosts_table(tmp_path) == []   # a workdir of before hosts.json
    (tmp_path / "hosts.json").write_text(json.dumps([
        {"started": "2026-12-22T10:00:00+00:00", "cpu": "AMD EPYC (AVX2)", "cores": 2, "threads": 2,
         "fp32_gflops": 70.2, "stages": {"town": 1860.0, "md2-day": 3000.0}},
        {"started": "2026-12-23T09:00:00+00:00", "cpu": "Intel Xeon (AVX-512)", "cores": 2, "threads": 2,
         "fp32_gflops": 160.0, "stages": {}}]))
    rows = [line for line in hosts_table(tmp_path) if line.startswith("| 2026")]
    assert rows == ["| 2026-12-22T10:00:00+00:00 | AMD EPYC (AVX2) | 2 / 2 | 70.2 | town 31.0, md2-day 50.0 |",
                    "| 2026-12-23T09:00:00+00:00 | Intel Xeon (AVX-512) | 2 / 2 | 160 | none |"]
