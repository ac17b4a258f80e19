"""Table 1 formatting (Markdown, CSV, JSON) and the GT / prediction file readers."""

import csv
import io
import json

import numpy as np
import pytest

from adfa.core.errors import UserError
from adfa.evaluation.depth_files import load_gt_depths, load_pred_depths
from adfa.evaluation.evaluate import evaluate_depths
from adfa.evaluation.metrics import METRIC_NAMES
from adfa.evaluation.protocols import get_protocol
from adfa.evaluation.report import result_row, to_csv, to_json, to_markdown, write_table


def _metrics(base):
    return {m: base + i / 100 for i, m in enumerate(METRIC_NAMES)}


ROWS = [
    {"name": "Monodepth2 (Day)", "run": "runs/day", "results": {"40": _metrics(0.6), "60": _metrics(0.7)}},
    {"name": "ADFA", "run": "runs/adfa", "results": {"40": _metrics(0.2), "60": _metrics(0.25)}},
]


def test_markdown_has_a_block_per_cap_and_bolds_the_best():
    text = to_markdown(ROWS)
    blocks = text.split("**Max depth ")
    assert [b.split(" m**")[0] for b in blocks[1:]] == ["40", "60"]
    adfa_40 = next(line for line in blocks[1].splitlines() if line.startswith("| ADFA"))
    day_40 = next(line for line in blocks[1].splitlines() if line.startswith("| Monodepth2"))
    # errors: lower is better (ADFA); accuracies a1..a3: higher is better (Monodepth2 here)
    assert adfa_40.startswith("| ADFA | **0.2000** | **0.2100** |") and adfa_40.endswith("| 0.250 | 0.260 |")
    assert day_40.startswith("| Monodepth2 (Day) | 0.6000 | 0.6100 |") and day_40.endswith("| **0.660** |")
    assert "Abs Rel ↓" in text and "δ<1.25 ↑" in text


def test_reference_rows_are_italic_and_never_bold():
    ceiling = {"name": "ceiling", "reference": True, "results": {"40": _metrics(0.1), "60": _metrics(0.1)}}
    text = to_markdown([*ROWS, ceiling], caps=["40"])
    rows = {line.split(" | ")[0]: line for line in text.splitlines() if line.startswith("| ")}
    assert rows["| *ceiling*"].startswith("| *ceiling* | 0.1000 | 0.1100 |") and "**" not in rows["| *ceiling*"]
    assert rows["| ADFA"].startswith("| ADFA | **0.2000** |")  # the best method, though the reference is lower


def test_markdown_marks_missing_caps_and_checks_rows():
    rows = [ROWS[0], {"name": "CycleGAN", "results": {"40": _metrics(0.5)}}]
    text = to_markdown(rows, caps=["60"])
    assert "| CycleGAN | " + " | ".join(["—"] * 7) + " |" in text
    with pytest.raises(UserError, match="CycleGAN: results at 40 m lack a3"):
        to_markdown([{"name": "CycleGAN", "results": {"40": {m: 0.1 for m in METRIC_NAMES[:-1]}}}])
    with pytest.raises(UserError, match="no results"):
        to_markdown([])


def test_csv_and_json_round_trip(tmp_path):
    lines = list(csv.DictReader(io.StringIO(to_csv(ROWS))))
    assert [(r["method"], r["cap_m"]) for r in lines] == [
        ("Monodepth2 (Day)", "40"), ("ADFA", "40"), ("Monodepth2 (Day)", "60"), ("ADFA", "60")]
    assert float(lines[1]["abs_rel"]) == 0.2 and lines[1]["run"] == "runs/adfa"
    data = json.loads(to_json(ROWS))
    assert data["caps"] == ["40", "60"] and data["rows"] == ROWS
    write_table(ROWS, tmp_path / "table.md")
    assert (tmp_path / "table.md").read_text() == to_markdown(ROWS)
    with pytest.raises(UserError, match="unknown table format '.txt'"):
        write_table(ROWS, tmp_path / "table.txt")


def test_rows_from_evaluations_tabulate_the_better_method_in_bold():
    gt = np.array([[[2.0, 4.0, 8.0, 16.0]]], dtype=np.float32)
    exact, noisy = gt / 2, gt * np.array([1.0, 1.0, 1.0, 1.5], dtype=np.float32)
    rows = [result_row(name, evaluate_depths(gt, pred, get_protocol("monodepth2"), [40]), run=f"runs/{name}")
            for name, pred in (("noisy", noisy), ("exact", exact))]
    assert rows[1]["run"] == "runs/exact" and rows[1]["protocol"] == "monodepth2"
    table = to_markdown(rows)
    assert "| exact | **0.0000** | **0.0000** | **0.000** | **0.000** | **1.000** |" in table
    assert "| noisy | 0.1250 |" in table  # ratio 1: only the 16 m pixel is off, by 8 m (abs_rel 0.5 / 4)
    assert [line.split(",")[-1] for line in to_csv(rows).splitlines()] == ["run", "runs/noisy", "runs/exact"]


def test_gt_file_is_read_and_checked(tmp_path):
    good = tmp_path / "gt.npz"
    np.savez(good, depth=np.ones((2, 4, 8), np.float32), timestamps=np.array([5, 6]))
    gt = load_gt_depths(good)
    assert gt.depth.shape == (2, 4, 8) and gt.timestamps.dtype == np.int64
    cases = {
        "no timestamps array": dict(depth=np.ones((2, 4, 8), np.float32)),
        "timestamps must be 2 integers": dict(depth=np.ones((2, 4, 8), np.float32), timestamps=np.arange(3)),
        "N x H x W float": dict(depth=np.ones((4, 8), np.float32), timestamps=np.arange(4)),
        "empty": dict(depth=np.ones((0, 4, 8), np.float32), timestamps=np.arange(0)),
        "not a readable": dict(depth=np.array([{"a": 1}], dtype=object), timestamps=np.arange(1)),
    }
    for message, arrays in cases.items():
        path = tmp_path / "bad.npz"
        np.savez(path, **arrays)
        with pytest.raises(UserError, match=f"bad.npz: .*{message}"):
            load_gt_depths(path)
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(UserError, match="junk.npz: not a readable"):
        load_gt_depths(tmp_path / "junk.npz")
    with pytest.raises(UserError, match="missing.npz: ground-truth file not found"):
        load_gt_depths(tmp_path / "missing.npz")


def test_predictions_are_memory_mapped_and_checked(tmp_path):
    np.save(tmp_path / "pred.npy", np.ones((3, 2, 4), np.float32))
    pred = load_pred_depths(tmp_path / "pred.npy")
    assert isinstance(pred, np.memmap) and pred.shape == (3, 2, 4)
    np.save(tmp_path / "flat.npy", np.ones((3, 8), np.float32))
    with pytest.raises(UserError, match="flat.npy: predictions must be an N x h x w float array"):
        load_pred_depths(tmp_path / "flat.npy")
    np.save(tmp_path / "ints.npy", np.ones((3, 2, 4), np.int32))
    with pytest.raises(UserError, match="ints.npy"):
        load_pred_depths(tmp_path / "ints.npy")
