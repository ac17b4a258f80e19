"""The evaluation protocols of the night-depth papers, which differ in masks, clipping order, crop and cap.

Every protocol scales each image by its median ratio (scaling.py) and averages the metrics over images;
they differ in which pixels count and when predictions are clamped (facts/night-depth.md):

monodepth2  Monodepth2's evaluate_depth.py with MAX_DEPTH = cap: pixels 1e-3 < gt < cap, median scaling,
            then predictions clamped to [1e-3, cap]; disparity resized bilinearly.
adfa        the ADFA authors' evaluation (zxcqlf/RobotCar_DepthGT_Generate, eval_oxford.py): predictions
            clamped to [1e-3, cap] BEFORE median scaling and not clamped again; pixels 1e-3 < gt < cap;
            frames with at most one such pixel skipped; frame 1418757429014730 excluded.
adds        ADDS (Liu et al. 2021): the scale from all pixels gt > 0, predictions clamped to [1e-3, 80],
            and only then the cap selects the evaluated pixels (gt <= cap); raw 960x1280 RobotCar GT
            cropped to rows 160:800.
rnw         RNW (Wang et al. 2021): raw 960x1280 RobotCar GT centre-cropped to 640x1152 (rows 160:800,
            cols 64:1216), predictions resized nearest, pixels 1e-5 < gt < cap, median scaling, then
            clamped to [1e-5, cap].

A crop (a preset of `adfa.data.images.CROPS`) applies only to GT at the raw RobotCar resolution; GT of any other
size (the night town's, or RobotCar GT exported at the network's field of view) is taken to cover the image the
network saw. A model trained on a crop is scored on that crop, and not under a protocol of another one
(`adfa.evaluation.gt_crop`).
"""

from __future__ import annotations

import dataclasses
import math

from adfa.core.errors import UserError
from adfa.data.images import CROPS


@dataclasses.dataclass(frozen=True)
class Protocol:
    """One way of turning a predicted and a ground-truth depth map into metrics, at a cap of c metres.

    gt_min, scale_max: the scale pixels are gt_min < gt < scale_max (None: the cap c).
    pred_min, clamp_max: predictions are clamped to [pred_min, clamp_max] (None: the cap c).
    clamp_before_scaling: clamp, then scale (and never clamp again); otherwise scale, then clamp.
    cap_after_scaling: the evaluated pixels are the scale pixels with gt <= c (else all scale pixels).
    resize: how predictions reach the GT size (resize.RESIZE_MODES).
    raw_crop: the crop (adfa.data.images.CROPS) the protocol scores: cut from GT of the raw RobotCar size
              before anything else, and the crop a model's inputs must have been cut to, if any.
    min_points: frames with fewer scale pixels are skipped (and counted); at least 1.
    exclude_timestamps: frames the reference code leaves out.
    """

    name: str
    source: str
    gt_min: float
    pred_min: float
    scale_max: float | None = None
    clamp_max: float | None = None
    clamp_before_scaling: bool = False
    cap_after_scaling: bool = False
    resize: str = "bilinear-disparity"
    raw_crop: str | None = None
    min_points: int = 1
    exclude_timestamps: tuple[int, ...] = ()

    def scale_upper(self, cap: float) -> float:
        return cap if self.scale_max is None else self.scale_max

    def clamp_upper(self, cap: float) -> float:
        return cap if self.clamp_max is None else self.clamp_max

    def describe(self, cap: float) -> str:
        """One line saying what the protocol does at cap `cap`."""
        order = "clamp then scale" if self.clamp_before_scaling else "scale then clamp"
        scale_px = f"{self.gt_min:g} < gt < {self.scale_upper(cap):g}"
        evaluated = f"; evaluated gt <= {cap:g}" if self.cap_after_scaling else ""
        box = CROPS.get(self.raw_crop)
        crop = f"; raw RobotCar GT cropped to rows {box[0]}:{box[1]}, cols {box[2]}:{box[3]}" if box else ""
        return (f"{self.name}: scale pixels {scale_px}; {order}, clamp [{self.pred_min:g}, "
                f"{self.clamp_upper(cap):g}]{evaluated}; resize {self.resize}{crop}")


PROTOCOLS: dict[str, Protocol] = {
    p.name: p
    for p in (
        Protocol("monodepth2", "Monodepth2 evaluate_depth.py (Godard et al. 2019), MAX_DEPTH = cap",
                 gt_min=1e-3, pred_min=1e-3),
        Protocol("adfa", "ADFA authors' eval_oxford.py (zxcqlf/RobotCar_DepthGT_Generate)",
                 gt_min=1e-3, pred_min=1e-3, clamp_before_scaling=True, min_points=2,
                 exclude_timestamps=(1418757429014730,)),
        # ADDS derives from Monodepth2's evaluation: its disparity is resized bilinearly the same way.
        Protocol("adds", "ADDS (Liu et al., ICCV 2021) evaluation", gt_min=0.0, pred_min=1e-3,
                 scale_max=math.inf, clamp_max=80.0, cap_after_scaling=True, raw_crop="hood"),
        Protocol("rnw", "RNW (Wang et al., ICCV 2021) evaluation", gt_min=1e-5, pred_min=1e-5,
                 resize="nearest", raw_crop="centre"),
    )
}


def get_protocol(name: str) -> Protocol:
    if name not in PROTOCOLS:
        raise UserError(f"unknown protocol {name!r}; choose one of {', '.join(PROTOCOLS)}")
    return PROTOCOLS[name]
