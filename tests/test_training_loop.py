"""The one training loop (adfa.training.loop): the stopping and selection rule on synthetic curves and on a tiny
trainer end to end, and that no other product module writes a run's log or checkpoints or runs a step bar."""

import dataclasses
import json
import re
import sys
from pathlib import Path

import pytest
import torch
from torch import nn

from adfa.core.config import config_to_dict
from adfa.core.runs import RunDir
from adfa.training.stopping import Score, StoppingSettings, Verdict, plateaued
from baselines.vpr.supervised import WEIGHTS_FILE, SupervisedConfig, Task, train_supervised

ROOT = Path(__file__).resolve().parents[1]


def test_plateau_needs_less_than_one_percent_over_the_last_quarter_and_the_last_three_validations():
    falling = [(0, 1.0), (100, 0.8), (200, 0.7), (300, 0.6), (400, 0.5)]
    assert not plateaued(falling, higher_is_better=False)
    flat = [(0, 1.0), (100, 0.6), (200, 0.5), (300, 0.499), (400, 0.498), (500, 0.497)]
    assert plateaued(flat, higher_is_better=False)  # best before the last 3 validations 0.5: 0.6% better since
    assert not plateaued(flat[:5], higher_is_better=False)  # the last 3 validations reach back to 0.6
    assert not plateaued(flat[:3], higher_is_better=False, patience=1)  # fewer than MIN_VALIDATIONS
    worse = [(0, 0.5), (100, 0.4), (200, 0.3), (300, 0.3), (400, 0.35), (500, 0.32)]
    assert plateaued(worse, higher_is_better=False)  # a late rise is no gain
    rising = [(0, 0.1), (10, 0.2), (20, 0.3), (30, 0.4), (40, 0.404), (50, 0.404)]
    assert not plateaued(rising, higher_is_better=True)  # 0.3 before the last 3: 35% since
    assert plateaued([*rising, (60, 0.405), (80, 0.405)], higher_is_better=True)  # best by 40 was 0.404
    long = [(k * 10, 0.5 - 0.001 * k) for k in range(40)]   # the quarter reaches further back than 3 validations
    assert not plateaued(long, higher_is_better=False)       # 0.471 at 3/4 of the samples: 2% since
    assert plateaued([(0, 0.0), (10, 0.0), (20, 0.0), (30, 0.0)], higher_is_better=True)
    assert not plateaued([(0, 0.0), (10, 0.0), (20, 0.0), (30, 0.1)], higher_is_better=True)


def test_one_bad_validation_early_in_a_run_does_not_stop_it():
    """Monodepth2 (Night) in the reference rerun of 2026-12-24: best at step 500, then two worse validations; the
    quarter-only rule stopped it at 1,500 of its 4,000 steps."""
    swinging = [(0, 0.6464), (4000, 0.2201), (8000, 0.6182), (12000, 0.5255)]
    assert not plateaued(swinging, higher_is_better=False)
    score = Score("val_abs_rel", False, "night-val")
    verdict = Verdict(score, StoppingSettings(stop_at_plateau=True))
    for step, value in [(0, 0.5), (500, 0.3), (1000, 0.31), (1500, 0.32), (2000, 0.33)]:
        verdict.add({"step": step, "samples": 8 * step, "val_abs_rel": value})
    assert plateaued(verdict.points, higher_is_better=False)
    assert not verdict.should_stop(share=0.4)   # flat, but less than half of its budget trained
    assert verdict.should_stop(share=0.5)


def test_verdict_selects_the_best_validation_and_rebuilds_from_the_log():
    score = Score("val_abs_rel", False, "day-val")
    verdict = Verdict(score, StoppingSettings(select_best=True))
    records = [{"step": s, "samples": 2 * s, "val_abs_rel": v} for s, v in ((0, 0.5), (2, 0.3), (4, 0.31))]
    assert [verdict.add(r) for r in records] == [True, True, False]
    assert verdict.selected_step == 2 and records[-1]["selected_step"] == 2
    assert records[-1]["selected_on"] == "day-val"
    again = Verdict(score, StoppingSettings(select_best=True), [{"step": 1, "loss": 1.0}, *records])
    assert again.selected_step == 2 and again.points == verdict.points
    assert Verdict(score, StoppingSettings(), records).selected_step is None  # selection off


def _task(scores):
    """A tiny supervised baseline whose held-out score follows `scores`, one per validation."""
    torch.manual_seed(0)
    model = nn.Sequential(nn.Flatten(), nn.Linear(4, 2))
    calls = iter(scores)

    def batch(step):
        g = torch.Generator().manual_seed(step)
        return torch.rand(2, 1, 2, 2, generator=g), torch.randint(2, (2,), generator=g)

    return Task("toy", model, batch, nn.functional.cross_entropy, lambda m: {"val_acc": next(calls)},
                lambda m: m.state_dict(), "val_acc")


def _train(out, config, scores, resume=False):
    return train_supervised(RunDir(out), _task(scores), config, {"val_traverse": "/town/day-val"}, {}, {},
                            "tiny", resume=resume, progress=False)


CONFIG = SupervisedConfig(steps=20, batch_size=2, val_every=2, log_every=1, checkpoint_every=100, amp=False)


def test_a_tiny_trainer_stops_at_its_plateau_and_keeps_the_selected_checkpoint(tmp_path, monkeypatch):
    writers = set()
    for name in ("log", "save"):
        real = getattr(RunDir, name)

        def spy(self, *args, real=real, **kwargs):
            writers.add(sys._getframe(1).f_globals["__name__"])
            return real(self, *args, **kwargs)

        monkeypatch.setattr(RunDir, name, spy)
    config = dataclasses.replace(CONFIG, stop_at_plateau=True, select_best=True)
    out = tmp_path / "run"
    final = _train(out, config, [0.1, 0.5, 0.6, 0.7, 0.7, 0.7, 0.7, 0.9])
    assert writers == {"adfa.training.loop"}  # the trainer wrote no log line and no checkpoint itself
    run = RunDir(out)
    log = run.read_log()
    # validations every 2 steps of 20; none stops the run before step 10 (half its budget). At 10 the best
    # before its last 3 validations (0.6, step 4) had gained 17%; by 12 (24 samples) the best before them (0.7,
    # step 6) gained nothing
    stop = log[-1]
    assert {k: stop[k] for k in ("step", "stopped", "samples")} == {"step": 12, "stopped": "plateau", "samples": 24}
    # the training wall time, carried by every validation and the stop record, only grows
    walls = [r["wall_s"] for r in log if "wall_s" in r]
    assert len(walls) == 8 and walls == sorted(walls) and walls[-1] == stop["wall_s"] >= 0
    assert max(r["step"] for r in run.records("loss")) == 12
    assert [r["selected_step"] for r in run.records("val_acc")] == [0, 2, 4, 6, 6, 6, 6]
    assert {r["selected_on"] for r in run.records("val_acc")} == {"day-val"}
    assert sorted(p.name for p in run.checkpoint_dir.iterdir()) == ["step-00000006.pt", "step-00000012.pt"]
    assert run.require_checkpoint() == run.checkpoint_path(6)  # readers load the selected weights
    selected = run.load(run.checkpoint_path(6))[0]["model"]
    weights = torch.load(final, weights_only=True)
    assert all(torch.equal(weights[k], v) for k, v in selected.items())
    assert run.info()["config"]["stop_at_plateau"] is True and run.info()["config"]["select_best"] is True
    assert _train(out, config, [], resume=True) == final  # finished: reused


def test_the_rule_is_off_by_default_and_a_budget_stop_is_recorded(tmp_path):
    short = dataclasses.replace(CONFIG, steps=4)
    _train(tmp_path / "off", short, [0.1, 0.5, 0.5])
    run = RunDir(tmp_path / "off")
    assert not run.records("stopped") and not run.records("selected_step")
    assert "stop_at_plateau" not in json.loads(run.info_path.read_text())["config"]  # run.json as before
    assert run.require_checkpoint() == run.checkpoint_path(4)
    _train(tmp_path / "budget", dataclasses.replace(short, stop_at_plateau=True), [0.1, 0.5, 0.9])
    [stop] = RunDir(tmp_path / "budget").records("stopped")
    assert stop["stopped"] == "budget" and stop["samples"] == 8 and stop["step"] == 4
    assert config_to_dict(short) == {k: v for k, v in dataclasses.asdict(short).items()
                                     if k not in ("stop_at_plateau", "select_best")}


def test_a_run_stopped_at_its_plateau_is_not_trained_further_on_resume(tmp_path, capsys):
    config = dataclasses.replace(CONFIG, stop_at_plateau=True)
    out = tmp_path / "run"
    _train(out, config, [0.5] * 6)   # flat: stopped at half its budget, step 10
    (out / WEIGHTS_FILE).unlink()  # as if killed before the weights file was written
    _train(out, config, [], resume=True)
    assert max(r["step"] for r in RunDir(out).records("loss")) == 10 and (out / WEIGHTS_FILE).exists()



def test_untrained_networks_that_validate_best_are_the_selected_checkpoint(tmp_path):
    out = tmp_path / "run"
    config = dataclasses.replace(CONFIG, steps=4, select_best=True)
    _train(out, config, [0.9, 0.5, 0.4])  # validation only worsens after step 0
    run = RunDir(out)
    assert run.selected_step() == 0 and run.checkpoint_path(0).exists()
    initial = _task([]).model.state_dict()  # the same seed's untrained model
    saved = torch.load(out / WEIGHTS_FILE, weights_only=True)
    assert all(torch.equal(saved[k], v) for k, v in initial.items())


def test_the_wall_time_of_a_resumed_run_counts_its_earlier_calls(tmp_path):
    out = tmp_path / "run"
    short = dataclasses.replace(CONFIG, steps=4, checkpoint_every=2, keep_checkpoints=3, stop_at_plateau=True)
    _train(out, short, [0.1, 0.2, 0.3])
    run = RunDir(out)
    run.checkpoint_path(4).unlink()  # as if killed after step 2, when the first call had trained for 1000 s
    (out / WEIGHTS_FILE).unlink()
    earlier = [r for r in run.read_log() if r["step"] <= 2]
    earlier[-1]["wall_s"] = 1000.0
    (out / "log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in earlier))
    _train(out, short, [0.4, 0.5, 0.6], resume=True)
    assert run.records("stopped")[-1]["step"] == 4 and run.records("stopped")[-1]["wall_s"] >= 1000.0


# Calls that write a run's log or checkpoints, and step/epoch progress bars: only the loop makes them. The import
# of published Monodepth2 weights and AdaBN's re-estimated statistics (one checkpoint each, no training) and the
# shipped-weights export stage theirs.
WRITES = re.compile(r"\b(run|run_dir|self\.run)\.(log|save|resume)\(|RunDir\.(log|save)\b|save_checkpoint\(|"
                    r"unit=\"(step|epoch)\"")
ALLOWED = {"adfa/training/loop.py", "adfa/core/runs.py", "adfa/core/fileio.py", "adfa/inference/monodepth2.py",
           "adfa/inference/weights.py", "adfa/inference/adabn.py"}


def test_only_the_training_loop_writes_run_logs_and_checkpoints():
    offenders = []
    for package in ("adfa", "baselines", "vpr_night"):
        for path in sorted((ROOT / package).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if rel not in ALLOWED:
                offenders += [f"{rel}: {m.group(0)}" for m in WRITES.finditer(path.read_text())]
    assert offenders == []
    loops = [p.relative_to(ROOT).as_posix() for p in (ROOT / "adfa").rglob("*.py")
             if "def train(" in p.read_text() or "for step in bar" in p.read_text()]
    assert loops == ["adfa/training/loop.py"]


@pytest.mark.parametrize("module", ["adfa.train_day.loop", "adfa.train_night.loop", "baselines.depth.cyclegan_train",
                                    "baselines.vpr.supervised", "baselines.vpr.netvlad_train",
                                    "baselines.vpr.head_train"])
def test_every_trainer_is_a_task_of_the_loop(module):
    import importlib

    from adfa.training.loop import TrainingTask

    found = importlib.import_module(module)
    assert any(isinstance(v, type) and issubclass(v, TrainingTask) and v.__module__ == module
               for v in vars(found).values())
    assert "tqdm" not in vars(found)
