"""The paper's depth tables from run folders: each row is one run's night-test depth under one protocol and
the caps (Table 1: seven metrics at 40 and 60 m; Table 2: the stage ablation at 40 m), written as Markdown,
CSV and JSON (`adfa.evaluation.report`), each row naming its run."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from adfa.core.errors import UserError
from adfa.core.paths import portable_record
from adfa.core.run_kinds import DAY_DEPTH, NIGHT_ENCODER
from adfa.core.runs import RunDir

GT_FILE = "gt_depths.npz"

#: Table 1's rows: id (the `adfa compare` option naming its run) -> (display name, the run kind it must be, a
#: night-encoder run's objective), in the paper's row order (with the trivial adaptation of `adfa adabn` after the
#: day model), then the night town's two references: the paired features and the ceiling (the md2_day run on the
#: test traverse's day twin). Tables key rows by these ids.
TABLE1_ROWS = {"md2_day": ("Monodepth2 (Day)", DAY_DEPTH, None),
               "adabn": ("Monodepth2 (Day) + AdaBN", DAY_DEPTH, None),
               "md2_night": ("Monodepth2 (Night)", DAY_DEPTH, None),
               "cyclegan": ("CycleGAN", "cyclegan", None),
               "adfa_other": ("ADFA (other town)", NIGHT_ENCODER, "adversarial"),
               "adfa": ("ADFA", NIGHT_ENCODER, "adversarial"),
               "paired": ("Paired features (reference)", NIGHT_ENCODER, "paired"),
               "ceiling": ("Monodepth2 (Day) on the day twin (ceiling)", DAY_DEPTH, None)}
REFERENCE_ROWS = ("paired", "ceiling")   # they bound the methods and do not compete in the table


def row_id(row: dict[str, Any]) -> str | None:
    """A Table 1 row's id: its "id", or for a table written before rows carried one, the id of its name."""
    if "id" in row:
        return row["id"]
    return next((key for key, (name, _, _) in TABLE1_ROWS.items() if name == row.get("name")), None)


@dataclass
class TestSet:
    traverse: Any  # adfa.data.Traverse
    gt: Any  # adfa.evaluation.depth_files.GroundTruth, of the crop its rows' models see (`cut`)

    def cut(self, crop: str | None, protocol: Any, model: str) -> TestSet:
        """The test set with its GT cut to `crop`, the crop `model` sees (`adfa.evaluation.gt_crop`)."""
        from adfa.evaluation.gt_crop import gt_for_crop

        return TestSet(self.traverse, gt_for_crop(self.gt, crop, protocol, model))


@dataclass
class RowResult:
    row: dict[str, Any]  # the report row: name, run, kind, results, counts, ...
    evaluation: Any  # adfa.evaluation.evaluate.Evaluation (per-frame metrics and scale ratios)
    depths: np.ndarray  # (N, h, w) predicted depths in the GT's frame order
    predictor: Any


def open_test_set(test: str, profile: str, gt_depths: str | Path | None, out_dir: Path) -> TestSet:
    """The test traverse and its GT: `gt_depths` (from `adfa export-gt`) or, where the traverse has depth/
    (the night town), exported to `out_dir`/gt_depths.npz (again if that file holds other frames)."""
    from adfa.data import Traverse, resolve_traverse
    from adfa.data.ground_truth import export_gt
    from adfa.evaluation.depth_files import load_gt_depths

    traverse = Traverse(resolve_traverse(test, profile))
    if gt_depths is not None:
        return TestSet(traverse, load_gt_depths(gt_depths))
    if not (traverse.path / "depth").is_dir():
        raise UserError(f"{traverse.path}: no depth/ folder; pass --gt-depths from `adfa export-gt`")
    path = out_dir / GT_FILE
    if path.exists():
        gt = load_gt_depths(path)
        if np.array_equal(gt.timestamps, traverse.timestamps):
            return TestSet(traverse, gt)
        print(f"{path}: holds the GT of other frames; exporting {traverse.path} again")
    export_gt(traverse, path, source="depth")
    return TestSet(traverse, load_gt_depths(path))


def open_day_twin(name: str, profile: str):
    """A night traverse's day twin (`adfa make-town --day-twins`), refused if the folder is not one."""
    from adfa.data import Traverse, resolve_traverse

    traverse = Traverse(resolve_traverse(name, profile))
    if not (traverse.info or {}).get("day_twin_of"):
        raise UserError(f"{traverse.path}: not a day twin (its traverse.json names no day_twin_of); render the "
                        "twins with `adfa make-town --day-twins` and pass e.g. night-test-by-day")
    return traverse


def evaluate_run(name: str, run_dir: str | Path, test: TestSet, protocol: Any, caps: list[float],
                 batch_size: int = 8, device: str = "cpu", predictor: Any = None) -> RowResult:
    """Predict the GT frames of the test traverse with the run's depth predictor
    (`adfa.inference.predictor.load_predictor`, unless the caller holds it already as `predictor`), cut to its crop,
    and score them."""
    from adfa.evaluation.evaluate import evaluate_depths
    from adfa.evaluation.report import result_row
    from adfa.inference.predict import input_crop, predict_traverse
    from adfa.inference.predictor import load_predictor

    run = RunDir(run_dir)
    info = run.info()
    latest = run.require_checkpoint()
    if predictor is None:
        predictor = load_predictor(run.path, device)
    test = test.cut(input_crop(predictor), protocol, f"{name} ({run.path})")
    depths = predict_traverse(predictor, test.traverse, test.gt.timestamps, batch_size)
    evaluation = evaluate_depths(test.gt.depth, depths, protocol, caps, test.gt.timestamps,
                                 f"{name} ({run.path}) vs {test.gt.path}")
    row = result_row(name, evaluation, run=str(run.path), kind=info["kind"], checkpoint=latest.name,
                     traverse=str(test.traverse.path), gt_depths=str(test.gt.path))
    return RowResult(row, evaluation, depths, predictor)


def write_tables(rows: list[dict[str, Any]], out_dir: Path, stem: str, sections: Sequence[str] = (),
                 fields: Mapping[str, Any] | None = None) -> list[Path]:
    """<stem>.md (the tables, then the Markdown `sections`, then the run of each row), <stem>.csv and <stem>.json
    (with `fields` beside its caps and rows) in `out_dir`."""
    from adfa.core.fileio import write_text
    from adfa.evaluation.report import to_json, to_markdown, write_table

    rows = [portable_record(r, out_dir) for r in rows]
    runs = "\n".join(f"- {r['name']}: `{r['run']}` ({r['kind']}, {r['checkpoint']})" for r in rows)
    extra = "".join(f"{section}\n" for section in sections if section)
    paths = [out_dir / f"{stem}{suffix}" for suffix in (".md", ".csv", ".json")]
    write_text(paths[0], f"{to_markdown(rows)}\n{extra}Runs:\n\n{runs}\n")
    write_table(rows, paths[1])
    write_text(paths[2], to_json(rows, fields=fields))
    return paths
