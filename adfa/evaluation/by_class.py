"""Abs Rel per semantic class of the test traverse: whether an adaptation recovers objects (cars, poles) or only
the ground plane, which dominates Table 1's average over every pixel.

Where the test traverse has semantic labels (the night town's semantic/, its ids in traverse.json's
`semantic_classes`; RobotCar has none, and then there is no table) each row's frames are scored as Table 1 scores
them at one cap (the protocol's pixels, median scaling over the whole frame, clamping: `evaluate.scored_pixels`),
and the Abs Rel of a class is the mean over frames of each frame's mean over its evaluated pixels of that class,
as Table 1 averages frames; frames without such pixels do not count, and a class without any pixel is None.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from adfa.data.layout import SEMANTIC
from adfa.evaluation.evaluate import crop_window, frame_prediction, in_window, scored_pixels
from adfa.evaluation.metrics import compute_errors
from adfa.evaluation.tables import RowResult, TestSet

# the classes reported -> the town's classes they hold (adfa.town.classes): poles with the signs they carry
CLASS_GROUPS = {"road": ("road",), "sidewalk": ("sidewalk",), "building": ("building",), "car": ("car",),
                "pole": ("pole", "traffic-sign"), "vegetation": ("vegetation",)}
CLASS_CAP = "40"


def class_ids(traverse: Any) -> dict[str, list[int]] | None:
    """Each reported class's label ids in `traverse` (an `adfa.data.Traverse`), from its traverse.json; None where
    it has no semantic/ folder or no `semantic_classes`."""
    names = (traverse.info or {}).get("semantic_classes")
    if not names or not (traverse.path / SEMANTIC).is_dir():
        return None
    return {group: [int(names[n]) for n in members if n in names] for group, members in CLASS_GROUPS.items()}


def class_abs_rel(result: RowResult, gt_depth: np.ndarray, labels: np.ndarray, ids: Mapping[str, list[int]],
                  cap: str = CLASS_CAP) -> dict[str, float | None]:
    """{class: Abs Rel} of one row at `cap` over its evaluated frames: `gt_depth` and `labels` (N, H, W) in the
    row's frame order, the labels at the GT's size and crop."""
    scored_cap = result.evaluation.caps[cap]
    protocol = result.evaluation.protocol
    window = crop_window(gt_depth.shape[1:], protocol)
    per_frame: dict[str, list[float]] = {group: [] for group in ids}
    for i in np.flatnonzero(scored_cap.evaluated):
        gt = np.asarray(in_window(gt_depth[i], window), dtype=np.float32)
        scored = scored_pixels(gt, frame_prediction(result.depths[i], gt.shape, protocol), protocol, scored_cap.cap)
        if scored is None:
            continue
        mask, g, p, _ = scored
        pixel_labels = in_window(labels[i], window)[mask]
        for group, members in ids.items():
            pick = np.isin(pixel_labels, members)
            if pick.any():
                per_frame[group].append(compute_errors(g[pick], p[pick])["abs_rel"])
    return {group: float(np.mean(values)) if values else None for group, values in per_frame.items()}


def class_table(results: Mapping[str, RowResult], test: TestSet, cap: str = CLASS_CAP
                ) -> dict[str, dict[str, float | None]] | None:
    """{row name: {class: Abs Rel}} of every row on `test`'s labels (the ceiling row, scored on the day twin of
    the same frames, shares them); None where the test traverse has no semantic labels."""
    ids = class_ids(test.traverse)
    if ids is None:
        return None
    size = tuple(test.gt.depth.shape[1:])
    labels = np.stack([test.traverse.semantic(int(i), size=size, crop=test.gt.crop)
                       for i in test.traverse.index(test.gt.timestamps)])
    return {r.row["name"]: class_abs_rel(r, test.gt.depth, labels, ids, cap) for r in results.values()}


def classes_markdown(table: Mapping[str, Mapping[str, float | None]], cap: str = CLASS_CAP) -> str:
    """The per-class table as Markdown ("—" for a class without pixels)."""
    lines = [f"**Abs Rel by semantic class (max depth {cap} m; pole includes traffic signs)**", "",
             "| Method | " + " | ".join(CLASS_GROUPS) + " |", "|---|" + "---:|" * len(CLASS_GROUPS)]
    for name, values in table.items():
        cells = ["—" if values[c] is None else f"{values[c]:.4f}" for c in CLASS_GROUPS]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
