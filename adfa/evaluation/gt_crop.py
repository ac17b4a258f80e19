"""Ground truth cut to the frames a model saw: the crop of its preprocessing (`adfa.core.preprocessing`).

A model trained on a crop predicts that crop only, so its depth is scored against GT of the same crop: GT of whole
frames is cut to it here, GT exported with that crop (`adfa export-gt --crop`) is taken as it is, and GT of another
crop, or a protocol that scores another crop than the model's, is refused.
"""

from __future__ import annotations

import dataclasses

from adfa.core.errors import UserError
from adfa.data.images import crop_box
from adfa.evaluation.depth_files import GroundTruth
from adfa.evaluation.protocols import Protocol


def _frames(crop: str | None) -> str:
    return "whole frames" if crop is None else f"the {crop!r} crop"


def gt_for_crop(gt: GroundTruth, crop: str | None, protocol: Protocol, model: str) -> GroundTruth:
    """`gt` covering what `model` (a run, or predictions, named in errors) predicts: `crop` of each frame."""
    if crop is not None and protocol.raw_crop not in (None, crop):
        raise UserError(f"{model}: sees {_frames(crop)}, but the {protocol.name} protocol scores "
                        f"{_frames(protocol.raw_crop)}; evaluate it with a protocol without a crop (monodepth2, adfa) "
                        f"or one of its own crop")
    if gt.crop == crop:
        return gt
    if gt.crop is not None:
        again = f"--crop {crop}" if crop else "without --crop"
        raise UserError(f"{gt.path}: ground truth of {_frames(gt.crop)}, but {model} predicts {_frames(crop)}; "
                        f"export the GT again with `adfa export-gt {again}`")
    top, bottom, left, right = crop_box(crop, *gt.depth.shape[1:], f"{gt.path} (the GT {model} is scored on)")
    return dataclasses.replace(gt, depth=gt.depth[:, top:bottom, left:right], crop=crop)
