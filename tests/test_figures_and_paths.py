"""Figures and records that say what they show: the recall figure's legend beside the curves, not on them nor off
the canvas; labels that say what the weights are; no machine folder in any written file or in the docs."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from adfa.core.runs import RunDir, weights_source
from adfa.evaluation.evaluate import evaluate_depths
from adfa.evaluation.protocols import get_protocol
from adfa.evaluation.report import result_row
from adfa.evaluation.tables import write_tables
from vpr_night.cli import main as vpr_main
from vpr_night.matches import matches_table
from vpr_night.plots import recall_figure

pytestmark = pytest.mark.usefixtures("one_thread")

ROOT = Path(__file__).resolve().parents[1]
MACHINE_PATH = re.compile(r"(?<![\w.~-])/(tmp|root|home|work)/")
WEIGHTS = {"MD2-C5": "F_d trained here on day-train + day-train-2 for 32,000 samples",
           "Ours-C5": "F_d trained here on day-train + day-train-2 for 32,000 samples, F_n trained here on "
                      "day-train + night-train for 64,000 samples",
           "NV": "trained here on day-train + day-train-2 for 9,610 samples", "Sem-C5": "file rf_lw101.pth",
           "Obj-C5": "trained here on day-train + day-train-2 for 96,000 samples",
           "Obj-C5 (untrained)": "random init (seed 0)", "NV-C5": "Patch-NetVLAD file netvlad_wpca.pth.tar",
           "Sem-C5 (untrained)": "random init (seed 0)"}


def test_the_recall_legend_lies_beside_the_axes_inside_the_canvas_and_readable_at_800_px():
    radii = np.arange(0.0, 101.0)
    curves = {name: (radii, np.clip(radii / (100 + 10 * i), 0, 1), weights, np.stack([radii / 120, radii / 100]))
              for i, (name, weights) in enumerate(WEIGHTS.items())}
    fig = recall_figure(curves, chance=(radii, radii / 150, "day-ref"))
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legend, ax = fig.legends[0], fig.axes[0]
    box, axes_box = legend.get_window_extent(renderer), ax.get_window_extent(renderer)
    assert not box.overlaps(axes_box)
    canvas = fig.bbox
    assert canvas.x0 <= box.x0 and box.x1 <= canvas.x1 and canvas.y0 <= box.y0 and box.y1 <= canvas.y1
    tight = fig.get_tightbbox(renderer)            # every artist, in inches
    assert tight.x0 >= 0 and tight.y0 >= 0 and tight.x1 <= fig.get_figwidth() and tight.y1 <= fig.get_figheight()
    texts = legend.get_texts()
    assert [t.get_text().split(":")[0] for t in texts] == [*WEIGHTS, "random retrieval (day-ref)"]
    dpi = 120                                      # plot_recall_curves's
    shown = 800 / (fig.get_figwidth() * dpi)       # the README's width over the PNG's
    assert min(t.get_fontsize() for t in texts) * dpi / 72 * shown >= 11   # pixels per line of text at 800 px


def test_every_recall_line_differs_from_the_others_past_the_colour_cycle():
    radii = np.arange(0.0, 101.0)
    curves = {f"method-{i}": (radii, np.clip(radii / (100 + 5 * i), 0, 1), "random init", None) for i in range(23)}
    fig = recall_figure(curves)
    looks = [(line.get_color(), line.get_linestyle()) for line in fig.axes[0].get_lines()[:len(curves)]]
    assert len(set(looks)) == len(curves)


def _written(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.is_file()]


def test_no_written_record_or_figure_names_the_machine_folder(tmp_path, monkeypatch):
    """run.json, recall-curve's files and Table 1's writer, under a tmp path given absolute everywhere."""
    monkeypatch.setenv("VPR_NIGHT_DATA", str(tmp_path / "data"))
    run = RunDir(tmp_path / "work" / "runs" / "adfa")
    run.start("night-encoder", {"day_model": str(tmp_path / "work" / "runs" / "md2-day"),
                                "day": str(tmp_path / "data" / "town-tiny" / "day-train"),
                                "night": str(tmp_path / "elsewhere" / "night-train")},
              {"batch_size": 8}, 0, False, preprocessing=None, profile="tiny")
    run.log({"step": 10, "samples": 80})
    rng = np.random.default_rng(0)
    table = matches_table(np.arange(6), rng.uniform(0, 40, (6, 2)), np.arange(9), rng.uniform(0, 40, (9, 2)),
                          rng.integers(0, 9, (6, 3)), rng.uniform(0, 1, (6, 3)))
    matches = tmp_path / "work" / "vpr" / "ours-c5" / "matches.csv"
    matches.parent.mkdir(parents=True)
    table.to_csv(matches, index=False)
    matches.with_suffix(".json").write_text(json.dumps({"weights": f"F_n {weights_source(run.path)}",
                                                        "label": "Ours-C5"}))
    assert vpr_main(["recall-curve", "--workdir", str(tmp_path / "work" / "vpr"), "--out", str(tmp_path / "curve"),
                     "--bootstrap", "100"]) == 0
    assert json.loads((tmp_path / "curve" / "recall_curve.json").read_text())["methods"]["ours-c5"]["matches"] == \
        "../work/vpr/ours-c5/matches.csv"
    gt = rng.uniform(2, 30, (2, 32, 64))
    evaluation = evaluate_depths(gt, gt * rng.uniform(0.8, 1.2, gt.shape), get_protocol("monodepth2"), [40.0],
                                 np.arange(2), "a test row")
    row = result_row("ADFA", evaluation, run=str(run.path), kind="night-encoder", checkpoint="step-00000010.pt",
                     traverse=str(tmp_path / "data" / "town-tiny" / "night-test"), gt_depths=str(tmp_path / "gt.npz"))
    depth = tmp_path / "work" / "depth"
    depth.mkdir()
    write_tables([row], depth, "table1")
    written = _written(tmp_path / "curve") + _written(depth) + [run.info_path]
    assert {p.suffix for p in written} >= {".json", ".md", ".csv", ".png"}
    for path in written:
        assert str(tmp_path).encode() not in path.read_bytes(), path
    assert "- ADFA: `../runs/adfa`" in (tmp_path / "work" / "depth" / "table1.md").read_text()


def test_no_doc_names_a_machine_folder():
    """docs/ and the README name no folder of the machine that wrote them: commands name paths relative to the
    working directory, or through $VPR_NIGHT_DATA."""
    found = [f"{path.relative_to(ROOT)}:{n}: {line.strip()}"
             for path in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
             for n, line in enumerate(path.read_text().splitlines(), 1) if MACHINE_PATH.search(line)]
    assert found == []
