"""The report's learning curves: held-out scores read from run logs, and whether each curve had flattened."""

import json

from vpr_night.studies.learning_curves import curve_rows, curves_section, late_change, read_curve


def _log(run, records):
    run.mkdir(parents=True)
    (run / "log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))


def test_rows_tell_a_falling_curve_from_a_flat_one(tmp_path):
    runs = tmp_path / "runs"
    _log(runs / "md2-day", [{"step": 0, "loss": 1.0}] + [
        {"step": s, "samples": 8 * s, "val_abs_rel": v} for s, v in ((0, 0.5), (100, 0.3), (200, 0.2), (300, 0.15),
                                                                     (400, 0.1))])
    _log(runs / "baseline-nv", [{"epoch": e, "samples": 50 * e, "val_r1": r}
                                for e, r in ((0, 0.1), (1, 0.4), (2, 0.5), (3, 0.5), (4, 0.5))])
    rows = {r["run"]: r for r in curve_rows(runs)}
    assert set(rows) == {"md2-day", "nv"}
    day, nv = rows["md2-day"], rows["nv"]
    assert (day["first"], day["best"], day["last"], day["samples"]) == (0.5, 0.1, 0.1, 3200)
    assert round(day["late_change"], 9) == -0.05 and day["still_improving"]  # 0.15 at 2400 samples -> 0.1 at 3200
    assert nv["best"] == 0.5 and nv["late_change"] == 0.0 and not nv["still_improving"]
    lines = curves_section(tmp_path)
    assert (tmp_path / "learning-curves.png").stat().st_size > 1000
    assert any("still improving" in line and "md2-day" in line for line in lines)


def test_short_curves(tmp_path):
    run = tmp_path / "adfa"
    _log(run, [{"step": 0, "samples": 0, "val_abs_rel": 0.3}, {"step": 5, "loss_d": 0.7},
               {"step": 5, "samples": 40, "val_abs_rel": 0.27}])
    assert read_curve(run, "val_abs_rel") == [(0, 0.3), (40, 0.27)]
    assert late_change(read_curve(run, "val_abs_rel")) is None
    assert curves_section(tmp_path / "nothing") == []


def test_the_verdict_tells_a_plateau_from_a_spent_budget_and_a_rule_left_off(tmp_path):
    from vpr_night.studies.learning_curves import curve_table, training_table

    runs = tmp_path / "runs"
    _log(runs / "adfa", [{"step": 4, "samples": 32, "val_abs_rel": 0.2, "wall_s": 90.0, "selected_step": 4,
                          "selected_on": "night-val"},
                         {"step": 4, "stopped": "plateau", "samples": 32, "wall_s": 90.0}])
    _log(runs / "cyclegan", [{"step": 8, "samples": 8, "val_abs_rel": 0.3, "wall_s": 30.0},
                             {"step": 8, "stopped": "budget", "samples": 8, "wall_s": 30.0}])
    _log(runs / "md2-night", [{"step": 2, "samples": 16, "val_abs_rel": 0.4}])
    found = training_table(runs)
    assert found["adfa"] == {"plateau": True, "samples": 32, "wall_min": 1.5, "selected_step": 4,
                             "selected_on": "night-val"}
    assert found["cyclegan"]["plateau"] is False and found["cyclegan"]["selected_step"] is None
    assert found["md2-night"]["plateau"] is None and found["md2-night"]["wall_min"] is None
    table = "\n".join(curve_table(curve_rows(runs)))
    assert "| plateau | 4 | 1.5 |" in table and "| budget | - | 0.5 |" in table and "| - | - | - |" in table
