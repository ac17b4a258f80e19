"""What `adfa compare` adds to the Table 1 rows: the runs checked against their rows, the bound the day twin
sets, and the figures (Fig. 4)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from adfa.evaluation.figures import abs_rel_map, failure_figure, qualitative_figure, spread_indices, zoom_box
from adfa.evaluation.tables import RowResult, TestSet

BOUND_CAP = "40"
FAILURE_ROW = "adfa"  # whose worst frames failure_cases.png shows, where it is a row
COMPARED_ROWS = ("md2_day", "adabn", "md2_night", "cyclegan", "adfa_other", "adfa", "paired")  # the rows runs give


def check_rows(runs: Mapping[str, str | Path], day_twin: str | None) -> dict[str, str | Path]:
    """The runs by row id in the table's order, each checked to be the kind (and objective) its row needs."""
    from adfa.core.errors import UserError
    from adfa.core.runs import RunDir
    from adfa.evaluation.tables import TABLE1_ROWS

    unknown = sorted(set(runs) - set(COMPARED_ROWS))
    if unknown:
        raise UserError(f"no Table 1 row {', '.join(unknown)}; the rows are {', '.join(COMPARED_ROWS)}")
    chosen = {row: runs[row] for row in COMPARED_ROWS if runs.get(row)}
    if not chosen:
        raise UserError("name at least one run: --md2-day, --adabn, --md2-night, --cyclegan, --adfa-other, --adfa, "
                        "--paired")
    if day_twin and "md2_day" not in chosen:
        raise UserError("--day-twin evaluates the --md2-day run on the day twin: pass --md2-day too")
    for row, run_dir in chosen.items():
        name, kind, wanted = TABLE1_ROWS[row]
        info = RunDir(run_dir).info()
        if info["kind"] != kind:
            raise UserError(f"{run_dir}: the {name} row needs a {kind!r} run, this is a {info['kind']!r} run")
        if (row == "adabn") != ("adabn" in info):
            raise UserError(f"{run_dir}: the {name} row needs " + ("a run of `adfa adabn`, this is a day model" if
                            row == "adabn" else "a day model, this is a run of `adfa adabn`: pass it as --adabn"))
        objective = info["config"].get("objective", "adversarial") if wanted else None
        if objective != wanted:
            raise UserError(f"{run_dir}: the {name} row needs a train-night run with --objective {wanted}, "
                            f"this one is {objective}")
    return chosen


def common_crop(runs: Mapping[str, str | Path]) -> str | None:
    """The one crop the runs see; runs of different crops are refused."""
    from adfa.core.errors import UserError
    from adfa.core.runs import RunDir

    crops = {run_dir: RunDir(run_dir).crop() for run_dir in runs.values()}
    if len(set(crops.values())) > 1:
        seen = ", ".join(f"{run}: {crop or 'none'}" for run, crop in crops.items())
        raise UserError(f"the rows' runs see different crops ({seen}); compare models trained on one crop")
    return next(iter(crops.values()))


def ceiling_bounds(day_row: dict[str, Any] | None, ceiling_row: dict[str, Any] | None,
                   cap: str = BOUND_CAP) -> dict[str, Any]:
    """{cap, bounds}: where the day-twin row (the day model on the night frames' day twins) is present, the
    lowest share of the day model's (Monodepth2 (Day)'s) Abs Rel at `cap` metres that an adaptation of F_n
    alone can reach: G_d stays the day decoder, so at best F_n(I_n) gives what F_d gives on the same frames by
    day."""
    day, ceiling = (None if row is None else row["results"].get(cap) for row in (day_row, ceiling_row))
    bounds = []
    if day is not None and ceiling is not None:
        bounds.append(f"the day twin gives Abs Rel {ceiling['abs_rel']:.4f}: no adaptation of the night encoder "
                      f"alone goes below {ceiling['abs_rel'] / day['abs_rel']:.3f} x Monodepth2 (Day) here")
    return {"cap": cap, "bounds": bounds}


def _to_uint8(images, size: tuple[int, int]) -> list[np.ndarray]:
    """(B, 3, h, w) tensor in [0, 1] -> RGB uint8 images resized to `size` (H, W)."""
    import cv2

    arrays = (np.clip(images.permute(0, 2, 3, 1).cpu().numpy(), 0, 1) * 255).round().astype(np.uint8)
    return [cv2.resize(a, size[::-1], interpolation=cv2.INTER_LINEAR) for a in arrays]


def _inputs(test: TestSet, frames: list[int], size: tuple[int, int]) -> list[np.ndarray]:
    indices = test.traverse.index(test.gt.timestamps[frames])
    return [test.traverse.load_image(int(i), size=size, crop=test.gt.crop) for i in indices]


def _depths(result: RowResult, frames: list[int], size: tuple[int, int]) -> list[np.ndarray]:
    from adfa.inference.resize import resize_depth

    return [resize_depth(result.depths[i], size) for i in frames]


ZOOMED_CLASSES = ("car", "pole")  # the zoomed row of Fig. 4 shows where these are largest (adfa.evaluation.by_class)


def object_frame(test: TestSet) -> tuple[int, np.ndarray] | None:
    """(frame, mask) of the test frame with the most pixels of ZOOMED_CLASSES that have ground truth within
    the per-class table's cap, and those pixels at the ground truth's size; None where the traverse has no
    semantic labels or no such pixel."""
    from adfa.evaluation.by_class import CLASS_CAP, class_ids

    ids = class_ids(test.traverse)
    if ids is None:
        return None
    wanted = [i for name in ZOOMED_CLASSES for i in ids[name]]
    best, best_mask = None, None
    for i, frame in enumerate(test.traverse.index(test.gt.timestamps)):
        gt = test.gt.depth[i]
        labels = test.traverse.semantic(int(frame), size=gt.shape, crop=test.gt.crop)
        mask = np.isin(labels, wanted) & np.isfinite(gt) & (gt > 0) & (gt <= float(CLASS_CAP))
        if mask.any() and (best_mask is None or mask.sum() > best_mask.sum()):
            best, best_mask = i, mask
    return None if best is None else (best, best_mask)


def comparison_figures(results: list[RowResult], test: TestSet, out_dir: Path, figure_frames: int,
                       failure_frames: int, failure: RowResult | None = None) -> list[Path]:
    """fig4_qualitative.png (every row's depth; CycleGAN's translated image before its depth) and
    failure_cases.png (the `failure` row's worst frames by Abs Rel at the first cap, else the last row's).
    Every panel is drawn at the ground truth's size."""
    import torch

    from adfa.inference.predict import images_to_batch

    written = []
    n = len(test.gt.timestamps)
    shown = tuple(test.gt.depth.shape[1:])
    if figure_frames > 0:
        frames = spread_indices(n, figure_frames)
        titles = [str(test.gt.timestamps[i]) for i in frames]
        objects, zoom = object_frame(test), None
        if objects is not None:   # a last row, zoomed where cars and poles are largest
            frames.append(objects[0])
            titles.append(f"{test.gt.timestamps[objects[0]]}\nzoomed: {', '.join(ZOOMED_CLASSES)}")
            zoom = zoom_box(objects[1])
        images = _inputs(test, frames, shown)
        columns: dict[str, list[np.ndarray]] = {}
        for r in results:
            if hasattr(r.predictor, "translate"):
                with torch.no_grad():
                    batch = images_to_batch(_inputs(test, frames, tuple(r.predictor.input_size)))
                    columns[f"{r.row['name']} image"] = _to_uint8(r.predictor.translate(batch), shown)
            columns[r.row["name"]] = _depths(r, frames, shown)
        written.append(qualitative_figure(images, columns, [test.gt.depth[i] for i in frames], titles,
                                          out_dir / "fig4_qualitative.png", zoom))
    if failure_frames > 0:
        target = failure or results[-1]
        cap_result = next(iter(target.evaluation.caps.values()))
        abs_rel = cap_result.per_frame["abs_rel"]
        scored = np.flatnonzero(np.isfinite(abs_rel))
        worst = scored[np.argsort(-abs_rel[scored], kind="stable")][:failure_frames].tolist()
        errors = [abs_rel_map(test.gt.depth[i], target.depths[i], cap_result.ratios[i], cap_result.cap)
                  for i in worst]
        titles = [f"{test.gt.timestamps[i]}\nAbs Rel {abs_rel[i]:.3f}" for i in worst]
        written.append(failure_figure(_inputs(test, worst, shown), _depths(target, worst, shown),
                                      [test.gt.depth[i] for i in worst], errors, titles,
                                      out_dir / "failure_cases.png", target.row["name"]))
    return written
