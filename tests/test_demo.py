"""The demo pipeline: stage commands parse, done stages are skipped, an interrupted run resumes."""

import argparse
import json

import pytest

from adfa.core.errors import UserError
from vpr_night.studies.demo import build_stages, run_stages


def _parser(cli):
    import adfa.commands
    import vpr_night.commands
    from adfa.core.cli import build_parser

    package = adfa.commands if cli == "adfa" else vpr_night.commands
    return build_parser(cli, "", package)


@pytest.mark.parametrize("full", [False, True])
def test_every_stage_is_a_valid_command_line(tmp_path, full):
    stages = build_stages("tiny", tmp_path, full=full)
    names = [s.name for s in stages]
    assert len(names) == len(set(names))
    assert ("ablate-stages" in names) == full
    parsers = {cli: _parser(cli) for cli in ("adfa", "vpr-night")}
    for stage in stages:
        args = parsers[stage.cli].parse_args(list(stage.argv))  # exits on an unknown flag
        assert args.command == stage.argv[0]
        if stage.name == "adfa-other":  # the other town's day model adapts against that town's day images
            assert args.day == str(tmp_path / "town-seed1" / "day-train")
            assert str(args.day_model) == str(tmp_path / "runs" / "md2-day-seed1")
        if stage.name == "paired":  # the paired reference learns from night-train's day twin
            assert (args.objective, args.day) == ("paired", "night-train-by-day")
        if stage.name == "compare":  # the ceiling row always; the paired reference with --full
            assert args.day_twin == "night-test-by-day"
            assert args.paired == (str(tmp_path / "runs" / "paired") if full else None)
    assert names.index("town") < names.index("day-twins") < names.index("compare")
    assert ("paired" in names) == full
    if full:
        assert names.index("day-twins") < names.index("paired") < names.index("compare")


@pytest.mark.parametrize("profile", ["tiny", "demo", "reference"])
def test_the_heads_train_after_the_baselines_on_the_day_model_and_join_every_vpr_stage(tmp_path, profile):
    from vpr_night.methods import TRAINED_HEADS

    stages = {s.name: s for s in build_stages(profile, tmp_path)}
    names = list(stages)
    assert names.index("train-sem-c5") + 1 == names.index("train-ours-vlad") == names.index("train-ours-gem") - 1
    for method in ("ours-vlad", "ours-gem"):
        settings = stages[f"train-{method}"].settings
        assert (settings["method"], settings["day_model"]) == (method, tmp_path / "runs" / "md2-day")
        assert settings["stop_at_plateau"] and settings["select_best"]
    for name in ("vpr-index", "vpr-query", "vpr-index-center", "vpr-query-center", "vpr-query-ceiling"):
        settings = stages[name].settings
        assert set(TRAINED_HEADS) <= set(settings["method"]) and settings["method"][:6] == [
            "ours-c5", "md2-c5", "nv", "nv-c5", "obj-c5", "sem-c5"]
        assert {f"{m}={tmp_path / 'runs' / f'baseline-{m}' / 'head.pt'}" for m in ("ours-vlad", "ours-gem")} <= set(
            settings["weights"])
        assert names.index("train-ours-gem") < names.index(name)


def _as_text(value):
    """A setting as its command line spells it: a sequence item by item, a flag's True as is."""
    if isinstance(value, (list, tuple)):
        return [str(item) for item in value]
    return value if isinstance(value, bool) or value is None else str(value)


@pytest.mark.parametrize("profile", ["tiny", "reference"])
def test_each_stage_line_is_rendered_from_its_settings_and_parses_back_into_them(tmp_path, profile):
    from vpr_night.studies.demo import stage_parser

    for stage in build_stages(profile, tmp_path, full=True):
        parser = stage_parser(stage)
        parsed = vars(parser.parse_args(list(stage.argv[1:])))
        assert stage.argv[0] == stage.command
        for dest, value in stage.settings.items():
            assert _as_text(parsed[dest]) == _as_text(value) or (value is False and parsed[dest] is None), (
                stage.name, dest)
        untouched = {a.dest: a.default for a in parser._actions
                     if a.option_strings and a.dest not in stage.settings and a.dest != "help"}
        assert {dest: parsed[dest] for dest in untouched if dest in parsed} == {
            dest: default for dest, default in untouched.items() if dest in parsed}, stage.name


def test_a_setting_no_flag_of_the_command_takes_is_refused(tmp_path):
    from vpr_night.studies.demo import Stage

    with pytest.raises(ValueError, match="adfa train-day: no flag sets 'day_model'"):
        _ = Stage("x", "adfa", "train-day", {"day_model": tmp_path}, 1.0).argv


def test_trainers_resume_an_interrupted_run(tmp_path):
    fresh = {s.name: s.argv for s in build_stages("tiny", tmp_path)}
    assert "--resume" not in fresh["md2-day"]
    (tmp_path / "runs" / "md2-day").mkdir(parents=True)
    (tmp_path / "runs" / "md2-day" / "run.json").write_text("{}")
    again = {s.name: s.argv for s in build_stages("tiny", tmp_path)}
    assert again["md2-day"][-1] == "--resume" and "--resume" not in again["md2-night"]


def test_run_stages_skips_done_stages_and_stops_on_failure(tmp_path):
    stages = build_stages("tiny", tmp_path)[:4]
    ran = []

    def flaky(stage):
        ran.append(stage.name)
        if stage.name == stages[2].name and ran.count(stage.name) == 1:
            raise UserError("killed")

    with pytest.raises(UserError, match="killed"):
        run_stages(stages, tmp_path, run=flaky, log=lambda _: None)
    assert ran == [s.name for s in stages[:3]]
    timings = run_stages(stages, tmp_path, run=flaky, log=lambda _: None)
    assert ran == [s.name for s in stages[:3]] + [stages[2].name, stages[3].name]
    assert set(timings) == {s.name for s in stages}
    messages = []
    run_stages(stages, tmp_path, run=flaky, log=messages.append)
    assert all("done already" in m for m in messages)
    # each invocation that ran a stage says on which machine, with the seconds of the stages it finished
    hosts = json.loads((tmp_path / "hosts.json").read_text())
    assert len(hosts) == 2 and all(h["cpu"] and h["cores"] >= 1 and h["fp32_gflops"] > 0 for h in hosts)
    assert set(hosts[0]["stages"]) == {s.name for s in stages[:2]}
    assert set(hosts[1]["stages"]) == {s.name for s in stages[2:]}
    assert {**hosts[0]["stages"], **hosts[1]["stages"]} == timings


def test_unknown_profile_is_refused(tmp_path):
    with pytest.raises(UserError, match="tiny, demo, reference profile, not 'paper'"):
        build_stages("paper", tmp_path)


def test_reference_profile_is_always_full_and_validates_its_trainers(tmp_path):
    stages = {s.name: s.argv for s in build_stages("reference", tmp_path)}
    assert {"ablate-stages", "adfa-other", "paired", "train-nv", "train-obj-c5", "train-sem-c5"} <= set(stages)
    # every Table 1 trainer validated, stopped and selected on the validation streets, never on a test traverse
    for name, gt in (("md2-day", "day-val"), ("md2-night", "night-val"), ("adfa", "night-val"),
                     ("cyclegan", "night-val"), ("adfa-repeat1", "night-val"), ("adfa-repeat2", "night-val")):
        argv = stages[name]
        assert argv[argv.index("--val-gt") + 1] == str(tmp_path / "gt" / f"{gt}.npz")
        assert argv[argv.index("--val-traverse") + 1] == gt
        assert "--stop-at-plateau" in argv and "--select-best" in argv
    assert "--steps" not in stages["md2-night"]  # Monodepth2 (Night) gets Monodepth2 (Day)'s budget
    for method in ("nv", "obj-c5", "sem-c5"):  # the command's default validation traverses are the val streets
        assert "--stop-at-plateau" in stages[f"train-{method}"] and "--val-traverse" not in stages[f"train-{method}"]
    assert {"gt-day-val", "gt-night-val", "eval-adfa-repeat1", "eval-adfa-repeat2"} <= set(stages)
    index = stages["vpr-index"]
    assert f"--weights=obj-c5={tmp_path / 'runs' / 'baseline-obj-c5' / 'encoder.pth'}" in index
    assert "obj-c5-untrained" in index and "sem-c5-untrained" in index


def test_a_study_without_extra_rows_drops_their_stages_and_compare_inputs_and_says_so(tmp_path):
    from vpr_night.commands.demo import configure
    from vpr_night.studies.demo import record_cuts, record_profile, recorded_cuts

    full = {s.name for s in build_stages("reference", tmp_path)}
    stages = {s.name: s for s in build_stages("reference", tmp_path, without=("ablation", "paired"))}
    assert full - set(stages) == {"ablate-stages", "paired"}
    compare = _parser("adfa").parse_args(list(stages["compare"].argv))
    assert compare.paired is None and compare.adfa_other == str(tmp_path / "runs" / "adfa-other")
    other = {s.name: s for s in build_stages("reference", tmp_path, without=("adfa-other",))}
    assert full - set(other) == {"md2-day-seed1", "adfa-other"} and "seed1-adfa" in other
    assert _parser("adfa").parse_args(list(other["compare"].argv)).adfa_other is None
    with pytest.raises(UserError, match="--without tables: the rows a study may go without are adfa-other"):
        build_stages("reference", tmp_path, without=("tables",))
    with pytest.raises(UserError, match="only with --full"):
        build_stages("tiny", tmp_path, without=("paired",))
    record_profile(tmp_path, "reference")
    assert recorded_cuts(tmp_path) == []
    record_cuts(tmp_path, ("paired", "ablation"))
    assert recorded_cuts(tmp_path) == ["Table 2, the stage ablation (`--without ablation`)",
                                       "Table 1's paired-features reference row (`--without paired`)"]
    assert json.loads((tmp_path / "demo.json").read_text())["profile"] == "reference"
    parser = argparse.ArgumentParser()
    configure(parser)
    assert parser.parse_args(["--without", "ablation", "paired"]).without == ["ablation", "paired"]


def test_shipped_weights_are_evaluated_where_they_exist(tmp_path, monkeypatch):
    import vpr_night.studies.demo

    monkeypatch.setattr(vpr_night.studies.demo, "SHIPPED_WEIGHTS", tmp_path / "weights")
    assert not any(s.name.startswith("shipped-") for s in build_stages("tiny", tmp_path))
    (tmp_path / "weights").mkdir()
    (tmp_path / "weights" / "manifest.json").write_text("{}")
    stages = {s.name: s.argv for s in build_stages("tiny", tmp_path)}
    argv = stages["shipped-adfa-night-test"]
    assert argv[argv.index("--model") + 1] == str(tmp_path / "weights" / "adfa")
    assert argv[argv.index("--name") + 1] == "ADFA (reference weights)"
    assert {"shipped-md2-day-day-test", "shipped-md2-day-night-test"} <= set(stages)
    assert not any(s.name.startswith("shipped-") for s in build_stages("reference", tmp_path))


def test_stop_after_runs_the_stages_up_to_it(tmp_path):
    stages = build_stages("tiny", tmp_path)
    ran = []
    run_stages(stages, tmp_path, run=lambda s: ran.append(s.name), log=lambda _: None, stop_after="day-twins")
    assert ran == ["town", "day-twins"]
    with pytest.raises(UserError, match="--stop-after 'nope': no such stage; the stages are town, day-twins"):
        run_stages(stages, tmp_path, run=lambda s: None, log=lambda _: None, stop_after="nope")


def test_report_reads_the_stage_outputs(tmp_path, monkeypatch):
    import json

    from vpr_night.studies.report import write_report

    monkeypatch.setenv("VPR_NIGHT_DATA", str(tmp_path / "data"))
    metrics = ("abs_rel", "sq_rel", "rmse", "rmse_log", "a1", "a2", "a3")

    def results(abs_rel):
        return {cap: dict(zip(metrics, (abs_rel, 1.0, 5.0, 0.3, 0.7, 0.9, 0.95), strict=True)) for cap in ("40", "60")}

    depth = tmp_path / "depth"
    depth.mkdir()
    rows = [{"name": "Monodepth2 (Day)", "results": results(0.5), "protocol": "monodepth2"},
            {"name": "ADFA", "results": results(0.25), "protocol": "monodepth2"}]
    (depth / "table1.json").write_text(json.dumps({"caps": ["40", "60"], "rows": rows}))
    (depth / "day-test.json").write_text(json.dumps({"results": results(0.2)}))
    (depth / "shipped-adfa-night-test.json").write_text(json.dumps(
        {"name": "ADFA (reference weights)", "traverse": "night-test", "results": results(0.125)}))
    (depth / "bounds.json").write_text(json.dumps({"cap": "40", "bounds": ["the day twin gives Abs Rel 0.2100"]}))
    (tmp_path / "timings.json").write_text(json.dumps({"town": 60.0, "md2-day": 120.0}))
    for name, kind, config in (
            ("md2-day", "day-depth", {"steps": 300, "batch_size": 8, "height": 64, "width": 128, "poses": "vo"}),
            ("adfa", "night-encoder", {"input_size": [64, 128], "train": {"steps": 400, "batch_size": 8,
                                                                          "adapt_stages": [3, 4, 5]}}),
            ("paired", "night-encoder", {"input_size": [64, 128], "train": {
                "steps": 400, "batch_size": 8, "adapt_stages": [1, 2, 3, 4, 5], "objective": "paired"}})):
        (tmp_path / "runs" / name).mkdir(parents=True)
        (tmp_path / "runs" / name / "run.json").write_text(json.dumps({"kind": kind, "config": config}))
    text = write_report("tiny", tmp_path, ["town", "md2-day"]).read_text()
    assert text.index("| town | 60.0 |") < text.index("| md2-day | 120.0 |")  # in stage order, not by name
    assert "| md2-day | day-depth | 300 | 8 | 64x128 | known vo poses | 120 |" in text
    assert "| adfa | night-encoder | 400 | 8 | 64x128 | stages cnv-3,4,5 | nan |" in text
    assert "| paired | night-encoder | 400 | 8 | 64x128 | paired features, stages cnv-1,2,3,4,5 | nan |" in text
    assert "- met:" not in text and "MISS" not in text
    assert "- bound: the day twin gives Abs Rel 0.2100" in text
    assert "| ADFA | **0.2500** |" in text
    assert "| 40 m | 0.2000 | 0.5000 | 2.50x |" in text  # the day model's night/day gap
    assert "| ADFA (reference weights) on night-test | 0.1250 |" in text
    assert "ADFA (with Oxford) — paper, RobotCar | 0.2005" in text
    assert "Total: 3.0 minutes." in text
    assert "Study 2" in text and "(not run)" in text


def test_report_shows_recall_intervals_and_the_paired_difference(tmp_path):
    import json

    from vpr_night.studies.report import _vpr_section

    def method(r1, interval, **extra):
        return {"label": extra.pop("label"), "weights": "w", "queries": 160,
                "recall_at_25m": {"1": r1, "5": 0.3, "10": 0.4, "20": 0.6},
                "recall_at_25m_interval": {"1": interval}, "chance_recall_at_25m": 0.143, **extra}

    (tmp_path / "vpr").mkdir()
    (tmp_path / "vpr" / "recall_curve.json").write_text(json.dumps({"methods": {
        "md2-c5": method(0.175, [0.119, 0.238], label="MD2-C5"),
        "ours-c5": method(0.169, [0.112, 0.231], label="Ours-C5", versus={
            "baseline": "md2-c5", "difference": -0.00625, "interval": [-0.075, 0.0625], "separated": False}),
        "obj-c5": method(0.0625, [0.025, 0.1], label="Obj-C5", versus={
            "baseline": "md2-c5", "difference": -0.1125, "interval": [-0.175, -0.05], "separated": True})}}))
    text = "\n".join(_vpr_section(tmp_path))
    assert "| MD2-C5 | w | 160 | 17.5 [11.9, 23.8] | 30.0 | 40.0 | 60.0 | (baseline) |" in text
    assert ("| Ours-C5 | w | 160 | 16.9 [11.2, 23.1] | 30.0 | 40.0 | 60.0 | "
            "-0.6 [-7.5, +6.2] vs md2-c5, within the noise of the queries |") in text
    assert "| -11.2 [-17.5, -5.0] vs md2-c5 |" in text
    assert "Random retrieval (a reference drawn uniformly) reaches R@1 14.3 at 25 m" in text


def test_a_workdir_records_its_profile_and_refuses_another(tmp_path):
    from vpr_night.studies.demo import record_profile, workdir_profile

    assert workdir_profile(tmp_path) is None
    record_profile(tmp_path, "tiny")
    assert workdir_profile(tmp_path) == ("tiny", tmp_path / "demo.json")
    record_profile(tmp_path, "tiny")                                  # the same profile goes on
    with pytest.raises(UserError, match="made by the 'tiny' profile .*demo.json.*not 'reference'"):
        record_profile(tmp_path, "reference")
    old = tmp_path / "old"
    (old / "stages").mkdir(parents=True)
    (old / "stages" / "town.done").write_text("adfa make-town --profile demo --preview\n")
    with pytest.raises(UserError, match="made by the 'demo' profile .*town.done"):
        record_profile(old, "tiny")


def test_eta_follows_this_runs_pace_once_enough_stages_are_timed(tmp_path, monkeypatch):
    import dataclasses

    import vpr_night.studies.demo as demo

    stages = [dataclasses.replace(s, estimate_s=600.0) for s in build_stages("tiny", tmp_path)[:3]]
    clock = iter([0.0, 200.0, 200.0, 400.0, 400.0, 600.0])   # each stage takes 200 s: a third of its estimate
    monkeypatch.setattr(demo.time, "perf_counter", lambda: next(clock))
    messages = []
    run_stages(stages, tmp_path, run=lambda s: None, log=messages.append,
               host=lambda: {"cpu": "test", "cores": 2, "threads": 2, "fp32_gflops": 1.0, "stages": {}})
    etas = [m.splitlines()[-1] for m in messages if "about" in m]
    assert etas[0].endswith("about 10m00s (all remaining stages: about 30m00s)")   # nothing timed yet: the plan
    assert "about 3m20s (all remaining stages: about 6m40s, at this run's pace so far: 0.33x" in etas[1]
    assert "about 3m20s (all remaining stages: about 3m20s" in etas[2]


def test_pace_waits_for_stages_long_enough_to_judge():
    from vpr_night.studies.demo import Pace

    pace = Pace()
    pace.finished(30.0, 2.0)           # a 30 s stage that took 2 s says little about the host
    assert pace.ratio() is None and "pace" not in pace.describe(60.0, 600.0)
    pace.finished(570.0, 598.0)
    assert pace.ratio() == pytest.approx(1.0)
    assert "about 1m00s (all remaining stages: about 10m00s, at this run's pace so far: 1.00x" in \
        pace.describe(60.0, 600.0)
