"""Evaluate predicted depth maps against ground truth under one protocol and several caps.

Per frame: the protocol's crop of raw RobotCar GT; the prediction resized to the GT's size, whatever its
aspect ratio (the network sees the whole image resized to its input size, so its output covers the GT's
field of view); invalid pixels masked (non-finite GT; non-finite or non-positive predictions; both
counted); then per cap the protocol's pixel mask, clamping and median scaling (protocols.py) and the
metrics (metrics.py). The table values are means over the frames that had ground truth; frames without
enough valid GT pixels are skipped and counted, never averaged in as zeros (the ADFA GT repository's bug:
its skipped frames kept 0 and the mean was over all 500).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from adfa.core.errors import UserError
from adfa.data.images import CROPS, RAW_ROBOTCAR_SIZE
from adfa.evaluation.metrics import METRIC_NAMES, compute_errors
from adfa.evaluation.protocols import Protocol
from adfa.evaluation.scaling import median_ratio, ratio_stats
from adfa.inference.resize import resize_depth


def cap_key(cap: float) -> str:
    """The JSON key of a cap in metres: 40.0 -> "40", 12.5 -> "12.5"."""
    return f"{cap:g}"


@dataclasses.dataclass
class CapResult:
    """The results at one cap; per-frame arrays hold NaN where a frame was not evaluated."""

    cap: float
    per_frame: dict[str, np.ndarray]
    ratios: np.ndarray
    pixels: np.ndarray
    bad_prediction: np.ndarray  # frames skipped although their GT sufficed: too few valid predicted pixels

    @property
    def evaluated(self) -> np.ndarray:
        return np.isfinite(self.ratios)

    @property
    def metrics(self) -> dict[str, float]:
        """Means over the evaluated frames: the numbers of the paper's Table 1."""
        ok = self.evaluated
        return {name: float(values[ok].mean()) for name, values in self.per_frame.items()}


@dataclasses.dataclass
class Evaluation:
    protocol: Protocol
    caps: dict[str, CapResult]
    timestamps: np.ndarray | None
    excluded: np.ndarray
    gt_nonfinite_pixels: int
    gt_negative_pixels: int
    pred_invalid_pixels: int
    gt_cropped: bool

    @property
    def frames(self) -> int:
        return len(self.excluded)

    def frame_ids(self, mask: np.ndarray) -> list[int]:
        """Timestamps (or indices where there are none) of the frames selected by `mask`."""
        ids = self.timestamps if self.timestamps is not None else np.arange(self.frames)
        return [int(i) for i in ids[mask]]

    def to_dict(self) -> dict:
        """JSON form: protocol, results keyed by cap then metric, counts and scaling-ratio statistics."""
        per_cap = {}
        for key, res in self.caps.items():
            skipped = ~res.evaluated & ~self.excluded
            no_gt = skipped & ~res.bad_prediction
            per_cap[key] = {"evaluated": int(res.evaluated.sum()), "skipped_no_gt": int(no_gt.sum()),
                            "skipped_bad_predictions": int(res.bad_prediction.sum()),
                            "skipped_frames": self.frame_ids(skipped), "pixels": int(res.pixels.sum())}
        return {
            "protocol": self.protocol.name,
            "protocol_source": self.protocol.source,
            "protocol_details": {key: self.protocol.describe(res.cap) for key, res in self.caps.items()},
            "results": {key: res.metrics for key, res in self.caps.items()},
            "scale_ratios": {key: ratio_stats(res.ratios) for key, res in self.caps.items()},
            "counts": {"frames": self.frames, "excluded": int(self.excluded.sum()),
                       "excluded_frames": self.frame_ids(self.excluded),
                       "gt_nonfinite_pixels": self.gt_nonfinite_pixels,
                       "gt_negative_pixels": self.gt_negative_pixels,
                       "pred_invalid_pixels": self.pred_invalid_pixels, "gt_cropped": self.gt_cropped,
                       "per_cap": per_cap},
        }


def scored_pixels(gt: np.ndarray, pred: np.ndarray, protocol: Protocol, cap: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float] | None:
    """(mask, gt, scaled prediction, scale ratio) of one frame at cap `cap`: the (H, W) mask of its evaluated
    pixels, their GT and their prediction after the protocol's median scaling and clamping (1-D, float64, in
    the mask's order); None if it has too little GT.

    `gt` and `pred` have the same shape; NaN marks invalid pixels of either.
    """
    valid = np.isfinite(gt) & np.isfinite(pred)
    mask = valid & (gt > protocol.gt_min) & (gt < protocol.scale_upper(cap))
    if mask.sum() < protocol.min_points:
        return None
    g = gt[mask].astype(np.float64)
    p = pred[mask].astype(np.float64)
    lo, hi = protocol.pred_min, protocol.clamp_upper(cap)
    if protocol.clamp_before_scaling:
        p = np.clip(p, lo, hi)
    ratio = median_ratio(g, p)
    p = p * ratio
    if not protocol.clamp_before_scaling:
        p = np.clip(p, lo, hi)
    if protocol.cap_after_scaling:
        keep = g <= cap
        if not keep.any():
            return None
        mask[mask] = keep
        g, p = g[keep], p[keep]
    return mask, g, p, ratio


def score_frame(gt: np.ndarray, pred: np.ndarray, protocol: Protocol, cap: float
                ) -> tuple[dict[str, float], float, int] | None:
    """Metrics, scale ratio and pixel count of one frame at cap `cap` (`scored_pixels`); None if it has too
    little GT."""
    scored = scored_pixels(gt, pred, protocol, cap)
    if scored is None:
        return None
    _, g, p, ratio = scored
    return compute_errors(g, p), ratio, int(g.size)


def crop_window(size: tuple[int, int], protocol: Protocol) -> tuple[slice, slice] | None:
    """The protocol's crop of raw-resolution RobotCar GT of `size` (H, W); None for other sizes."""
    if protocol.raw_crop is None or tuple(size) != RAW_ROBOTCAR_SIZE:
        return None
    r0, r1, c0, c1 = CROPS[protocol.raw_crop]
    return slice(r0, r1), slice(c0, c1)


def in_window(frame: np.ndarray, window: tuple[slice, slice] | None) -> np.ndarray:
    """A GT-sized frame (depth, labels) cut to the protocol's `crop_window`, where it has one."""
    return frame[window] if window else frame


def frame_prediction(raw_pred: np.ndarray, size: tuple[int, int], protocol: Protocol) -> np.ndarray:
    """A predicted depth map resized to the GT's `size` the protocol's way, NaN where it is not finite and
    positive (scored as missing)."""
    pred = resize_depth(np.asarray(raw_pred), size, protocol.resize)
    return np.where(np.isfinite(pred) & (pred > 0), pred, np.float32(np.nan))


def _refuse_invalid(gt: np.ndarray, pred: np.ndarray, frame: str) -> None:
    """`--strict`: a frame's non-finite or negative GT, or non-finite or non-positive predictions, refused."""
    with np.errstate(invalid="ignore"):
        gt_bad = int((~np.isfinite(gt)).sum() + (gt < 0).sum())
        pred_bad = int((~(np.isfinite(pred) & (pred > 0))).sum())
    if gt_bad:
        raise UserError(f"{frame}: {gt_bad} non-finite or negative ground-truth pixels (--strict refuses them)")
    if pred_bad:
        raise UserError(f"{frame}: {pred_bad} non-finite or non-positive predicted depths (--strict refuses them)")


def evaluate_depths(gt_depths: np.ndarray, pred_depths: np.ndarray, protocol: Protocol, caps: Sequence[float],
                    timestamps: np.ndarray | None = None, what: str = "evaluation",
                    progress: bool = False, strict: bool = False) -> Evaluation:
    """Evaluate (N, h, w) predicted depths against (N, H, W) GT depths (0 = no GT) in the same order.

    `timestamps` (N,) lets the protocol exclude its listed frames and names skipped frames in the JSON;
    `what` names the inputs in error messages. Invalid pixels (non-finite or negative GT, non-finite or
    non-positive predictions) are counted and scored as missing; with `strict` the first frame holding any
    is refused instead.
    """
    from tqdm import tqdm

    n = len(gt_depths)
    if n == 0:
        raise UserError(f"{what}: the split is empty (no ground-truth frames)")
    if len(pred_depths) != n:
        raise UserError(f"{what}: {len(pred_depths)} predictions for {n} ground-truth frames")
    if gt_depths.ndim != 3 or pred_depths.ndim != 3:
        raise UserError(f"{what}: need N x H x W arrays, got GT {gt_depths.shape} and predictions "
                        f"{pred_depths.shape}")
    if not caps or min(caps) <= 0:
        raise UserError(f"{what}: caps (--max-depth) must be positive metres, got {list(caps)}")
    if timestamps is not None and len(timestamps) != n:
        raise UserError(f"{what}: {len(timestamps)} timestamps for {n} ground-truth frames")
    excluded = (np.isin(timestamps, protocol.exclude_timestamps) if timestamps is not None
                else np.zeros(n, dtype=bool))
    results = {cap_key(c): CapResult(float(c), {m: np.full(n, np.nan) for m in METRIC_NAMES},
                                     np.full(n, np.nan), np.zeros(n, dtype=np.int64), np.zeros(n, dtype=bool))
               for c in caps}
    window = crop_window(gt_depths.shape[1:], protocol)
    gt_bad = gt_negative = pred_bad = 0
    for i in tqdm(range(n), desc="evaluate", unit="frame", disable=not progress):
        if excluded[i]:
            continue
        gt = np.asarray(in_window(gt_depths[i], window), dtype=np.float32)
        raw_pred = np.asarray(pred_depths[i])
        if strict:
            _refuse_invalid(gt, raw_pred, f"{what}: frame {i if timestamps is None else int(timestamps[i])}")
        pred = frame_prediction(raw_pred, gt.shape, protocol)
        gt_bad += int((~np.isfinite(gt)).sum())
        with np.errstate(invalid="ignore"):
            gt_negative += int((gt < 0).sum())
        pred_bad += int(np.isnan(pred).sum())
        for res in results.values():
            scored = score_frame(gt, pred, protocol, res.cap)
            if scored is None:
                res.bad_prediction[i] = score_frame(gt, np.ones_like(gt), protocol, res.cap) is not None
                continue
            errors, res.ratios[i], res.pixels[i] = scored
            for name, value in errors.items():
                res.per_frame[name][i] = value
    for key, res in results.items():
        if not res.evaluated.any() and res.bad_prediction.any():
            raise UserError(f"{what}: no frame has enough valid predicted depth under the {key} m cap: "
                            f"{int(res.bad_prediction.sum())} frames with ground truth have too few finite, "
                            f"positive predictions ({pred_bad} invalid predicted pixels in all)")
        if not res.evaluated.any():
            raise UserError(f"{what}: no frame has valid ground truth under the {key} m cap "
                            f"({protocol.describe(res.cap)})")
    return Evaluation(protocol, results, None if timestamps is None else np.asarray(timestamps), excluded,
                      gt_bad, gt_negative, pred_bad, window is not None)
