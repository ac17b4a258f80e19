"""Per-frame image statistics and their per-traverse summary (town.json)."""

from __future__ import annotations

import numpy as np

LUMA = np.array([0.2126, 0.7152, 0.0722], np.float32)
SATURATION_SHARE = 0.001   # a frame "has saturated spots" above this share of saturated pixels
DARK_LEVEL = 0.2           # noise-free sRGB luma below which a pixel counts as dark


def frame_stats(rgb: np.ndarray, clean: np.ndarray) -> dict:
    """Mean luma, share of saturated pixels, and the noise (written minus noise-free) in dark pixels."""
    img = rgb.reshape(-1, 3).astype(np.float32) * np.float32(1 / 255)
    clean = clean.reshape(-1, 3)
    dark = (clean @ LUMA) < DARK_LEVEL
    resid = ((img - clean) * dark[:, None]).astype(np.float64).ravel()  # masked (cheaper than indexing)
    top = np.maximum(np.maximum(rgb[..., 0], rgb[..., 1]), rgb[..., 2])
    return {"mean_luminance": float((img @ LUMA).mean()),
            "saturated_share": float(np.count_nonzero(top == 255) / top.size),
            "dark_pixels": int(np.count_nonzero(dark)),
            "dark_sq_sum": float(np.vdot(resid, resid)),  # vdot: no BLAS thread start-up
            "dark_sum": float(resid.sum())}


def summarise(stats: list[dict], route_length_m: float, static_frames: int, night: bool) -> dict:
    n_dark = sum(s["dark_pixels"] for s in stats) * 3
    mean = sum(s["dark_sum"] for s in stats) / max(n_dark, 1)
    var = sum(s["dark_sq_sum"] for s in stats) / max(n_dark, 1) - mean**2
    sat = np.array([s["saturated_share"] for s in stats])
    return {
        "time_of_day": "night" if night else "day",
        "frames": len(stats),
        "route_length_m": round(route_length_m, 1),
        "static_frames": static_frames,
        "mean_luminance": round(float(np.mean([s["mean_luminance"] for s in stats])), 4),
        "saturated_share": round(float(sat.mean()), 5),
        "frames_with_saturation": round(float((sat >= SATURATION_SHARE).mean()), 3),
        "dark_noise_std": round(float(np.sqrt(max(var, 0.0))), 5),
        "mean_exposure_s": round(float(np.mean([s["exposure_s"] for s in stats])), 5),
        "mean_gain": round(float(np.mean([s["gain"] for s in stats])), 3),
    }
