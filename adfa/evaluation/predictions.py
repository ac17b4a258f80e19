"""What `adfa eval-depth` scores against a GT file: a run's predictions of its traverse, saved predictions, the
median-depth prior or the GT at a lower resolution. Each gives the GT to score against (cut to the predictions'
crop, and to the frames a traverse kept), the predicted depths, a description and the table row's default name."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from adfa.data.bad_input import FrameOptions, Problems


@dataclasses.dataclass
class Predictions:
    """Predicted depths (frames x h x w) of the frames of `gt`; `problems` those of the traverse read, if any."""

    gt: Any
    depth: np.ndarray
    what: str
    name: str
    problems: Problems | None = None


def of_model(gt, model: str, traverse: str, protocol, profile: str | None, batch_size: int, device: str,
             frames: FrameOptions) -> Predictions:
    """The depth run `model` on the GT frames of `traverse` (of the run's profile unless `profile`); with
    `frames.skip_bad`, the GT frames the traverse leaves out are not evaluated."""
    from adfa.evaluation.gt_crop import gt_for_crop
    from adfa.inference.predict import input_crop, load_model, open_traverse, predict_traverse, run_profile

    predictor = load_model(model, device)
    gt = gt_for_crop(gt, input_crop(predictor), protocol, model)
    opened = open_traverse(traverse, profile or run_profile(model), **frames.keywords())
    if frames.skip_bad:
        keep = np.isin(gt.timestamps, opened.timestamps)
        gt = dataclasses.replace(gt, depth=gt.depth[keep], timestamps=gt.timestamps[keep])
    depth = predict_traverse(predictor, opened, gt.timestamps, batch_size)
    return Predictions(gt, depth, f"{model} on {traverse} vs {gt.path}", Path(model).name, opened.problems)


def of_prior(gt, prior: str) -> Predictions:
    """Every frame predicted as the per-pixel median depth of the GT file `prior`."""
    from adfa.evaluation.depth_files import load_gt_depths
    from adfa.evaluation.prior import median_depth_prior

    median = median_depth_prior(load_gt_depths(prior).depth, prior)
    return Predictions(gt, np.broadcast_to(median, (len(gt.depth), *median.shape)),
                       f"the median prior of {prior} vs {gt.path}", f"median prior ({Path(prior).stem})")


def of_reduced_gt(gt, size: tuple[int, int]) -> Predictions:
    """The GT itself reduced to `size` (H, W): the resolution floor."""
    from adfa.evaluation.resolution import reduced_ground_truth

    return Predictions(gt, reduced_ground_truth(gt.depth, tuple(size)), f"{gt.path} reduced to {size[0]}x{size[1]}",
                       f"ground truth at {size[0]}x{size[1]}")


def of_saved(gt, pred_depths: str, protocol) -> Predictions:
    """Saved predictions: an .npy in the GT file's order or an `adfa predict` folder."""
    from adfa.evaluation.depth_files import load_pred_depths
    from adfa.evaluation.gt_crop import gt_for_crop
    from adfa.inference.predict import folder_crop

    gt = gt_for_crop(gt, folder_crop(Path(pred_depths)), protocol, pred_depths)
    return Predictions(gt, load_pred_depths(pred_depths, gt.timestamps), f"{pred_depths} vs {gt.path}",
                       Path(pred_depths).name)
