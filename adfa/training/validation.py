"""Held-out depth error during training: does more training still help?

Every `every` steps a trainer scores its current networks on the GT frames of a held-out traverse (train-day on
day-val, train-night on night-val: the town's validation streets, which no test frame drives) with the Monodepth2
protocol at one cap (per-image median scaling), and logs `val_abs_rel`, `val_rmse` and `val_a1` with the step and
the number of samples seen. The images are read once, cut to the model's crop and resized to the network's input
size, and the GT is cut to the same crop; the networks are put in eval mode for the pass and every submodule's mode
is restored after it (F_n keeps BatchNorm in eval mode while it trains, adfa.train_night.config).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from adfa.core.errors import UserError
from adfa.data.frame_sampling import spread_indices
from adfa.evaluation.protocols import PROTOCOLS

VAL_KEYS = {"abs_rel": "val_abs_rel", "rmse": "val_rmse", "a1": "val_a1"}
PROTOCOL = PROTOCOLS["monodepth2"]


@dataclasses.dataclass(frozen=True)
class ValidationSpec:
    """What to validate on: a traverse (night-town name or folder), its GT file and how often."""

    traverse: str
    gt_depths: str
    every: int
    max_frames: int = 500
    cap: float = 40.0

    def check(self) -> ValidationSpec:
        if self.every < 1 or self.max_frames < 1 or not self.cap > 0:
            raise UserError(f"validation every {self.every} steps on {self.max_frames} frames at {self.cap} m: "
                            "all three must be positive")
        if not Path(self.gt_depths).is_file():
            raise UserError(f"{self.gt_depths}: ground-truth file for validation not found (adfa export-gt)")
        return self


class HeldOutDepth:
    """The held-out frames of a ValidationSpec, cut to `crop` (the model's) and loaded at `size` (H, W), and
    their scoring."""

    def __init__(self, spec: ValidationSpec, profile: str, size: tuple[int, int], crop: str | None = None):
        from adfa.evaluation.depth_files import load_gt_depths
        from adfa.evaluation.gt_crop import gt_for_crop
        from adfa.inference.predict import open_traverse

        self.spec = spec.check()
        gt = gt_for_crop(load_gt_depths(spec.gt_depths), crop, PROTOCOL, f"the model validated on {spec.traverse}")
        keep = spread_indices(len(gt.timestamps), spec.max_frames)
        self.gt, self.timestamps = gt.depth[keep], gt.timestamps[keep]
        traverse = open_traverse(spec.traverse, profile)
        indices = traverse.index(self.timestamps)
        self.images = np.stack([traverse.load_image(i, size=tuple(size), crop=crop) for i in indices])

    @property
    def name(self) -> str:
        return Path(self.spec.traverse).name

    def score(self, encoder: nn.Module, decoder: nn.Module, disparity: str, depth_unit_m: float,
              device: str | torch.device = "cpu", batch_size: int = 16) -> dict[str, float]:
        """{val_abs_rel, val_rmse, val_a1} of G(E(I)) on the held-out frames; modes restored afterwards."""
        from adfa.evaluation.evaluate import cap_key, evaluate_depths
        from adfa.inference.depth_predictor import DepthPredictor
        from adfa.inference.predict import predict_batch

        modes = [(m, m.training) for net in (encoder, decoder) for m in net.modules()]
        try:
            predictor = DepthPredictor(encoder, decoder, self.images.shape[1:3], disparity, device, depth_unit_m)
            pred = np.concatenate([predict_batch(predictor, self.images[i:i + batch_size])
                                   for i in range(0, len(self.images), batch_size)])
        finally:
            for module, training in modes:
                module.training = training
        evaluation = evaluate_depths(self.gt, pred, PROTOCOL, [self.spec.cap], self.timestamps,
                                     f"validation on {self.spec.traverse} vs {self.spec.gt_depths}")
        metrics = evaluation.caps[cap_key(self.spec.cap)].metrics
        return {key: metrics[name] for name, key in VAL_KEYS.items()}

    def record(self, step: int, samples: int, metrics: dict[str, float]) -> dict:
        """The log record of one validation: step, samples seen, the traverse and the metrics."""
        return {"step": step, "samples": samples, "val_traverse": self.name, **metrics}


@dataclasses.dataclass
class FrozenDecoderValidation:
    """The held-out error of an encoder in training read through a frozen decoder: G_d(F_n(I)) in train-night."""

    held_out: HeldOutDepth
    predictor: Any  # the frozen day model's DepthPredictor (G_d, its disparity range and unit)

    @property
    def every(self) -> int:
        return self.held_out.spec.every

    def record(self, encoder: nn.Module, step: int, samples: int) -> dict:
        p = self.predictor
        return self.held_out.record(step, samples, self.held_out.score(encoder, p.decoder, p.disparity,
                                                                       p.depth_unit_m, p.device))


def add_validation_arguments(parser, example: str) -> None:
    """The trainers' --val-* flags; validation is off unless --val-gt is given."""
    from adfa.core.cli import positive_int

    parser.add_argument("--val-traverse", metavar="NAME", default=example,
                        help="held-out traverse scored during training (needs --val-gt)")
    parser.add_argument("--val-gt", metavar="NPZ", help="its GT (adfa export-gt): turns held-out validation on")
    parser.add_argument("--val-every", type=positive_int, default=500, metavar="STEPS",
                        help="steps between validations")
    parser.add_argument("--val-frames", type=positive_int, default=ValidationSpec.max_frames, metavar="N",
                        help="at most this many GT frames, spread over the split")


def validation_spec(args) -> ValidationSpec | None:
    """The held-out validation the --val-* flags ask for, or None without --val-gt."""
    return ValidationSpec(args.val_traverse, args.val_gt, args.val_every, args.val_frames) if args.val_gt else None


def held_out(spec: ValidationSpec | None, profile: str, size: tuple[int, int], crop: str | None
             ) -> HeldOutDepth | None:
    """The HeldOutDepth of `spec`, cut to `crop` and loaded at `size`; None without a spec."""
    return None if spec is None else HeldOutDepth(spec, profile, size, crop)


def validation_from_args(args, profile: str, size: tuple[int, int], crop: str | None) -> HeldOutDepth | None:
    """The HeldOutDepth the --val-* flags ask for, cut to `crop` and loaded at `size`, or None without --val-gt."""
    return held_out(validation_spec(args), profile, size, crop)
