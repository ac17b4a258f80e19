"""Percentile bootstrap intervals (Efron & Tibshirani 1993) of a mean over samples, and the paired bootstrap of a
difference between two methods scored on the same samples.

The samples are whatever a claim averages over: place recognition's queries (`vpr_night.significance`), Table 1's
frames (`adfa.evaluation.intervals`). Resampling the samples once for both methods (the paired bootstrap) cancels
the difficulty they share. One seed gives the same draws to every call of the same sample count, so rows scored on
the same frames are resampled alike.
"""

from __future__ import annotations

import numpy as np

BOOTSTRAP_SAMPLES = 2000
LEVEL = 0.95


def _resampled_means(values: np.ndarray, samples: int, seed: int) -> np.ndarray:
    """(samples, ...) means of `values` (n, ...) over `samples` bootstrap draws of its n rows, as multinomial
    weights so that memory grows with samples x n only."""
    n = values.shape[0]
    weights = np.random.default_rng(seed).multinomial(n, np.full(n, 1.0 / n), size=samples)
    return weights @ values.reshape(n, -1).astype(np.float64) / n


def _interval(draws: np.ndarray, level: float) -> np.ndarray:
    tail = 100 * (1 - level) / 2
    return np.percentile(draws, [tail, 100 - tail], axis=0)


def bootstrap_interval(values, samples: int = BOOTSTRAP_SAMPLES, level: float = LEVEL,
                       seed: int = 0) -> np.ndarray:
    """The percentile bootstrap interval (2, ...) of the mean of `values` (n, ...: a query's hit, a frame's Abs
    Rel), resampling its rows; with a 2-D `values` (n x radii) one interval per column."""
    values = np.asarray(values)
    if values.ndim == 0 or values.shape[0] == 0:
        raise ValueError("need at least one sample")
    return _interval(_resampled_means(values, samples, seed), level).reshape((2,) + values.shape[1:])


def paired_difference(values_a, values_b, samples: int = BOOTSTRAP_SAMPLES, level: float = LEVEL,
                      seed: int = 0) -> dict:
    """mean(a) - mean(b) over the same samples with its paired bootstrap interval; `separated` when the
    interval excludes 0 (the ordering holds beyond the noise of the sample)."""
    a, b = np.asarray(values_a, dtype=np.float64), np.asarray(values_b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1 or a.size == 0:
        raise ValueError(f"need two equal, non-empty 1-D vectors, got shapes {a.shape} and {b.shape}")
    low, high = _interval(_resampled_means(a - b, samples, seed)[:, 0], level)
    return {"difference": float(a.mean() - b.mean()), "interval": [float(low), float(high)],
            "separated": bool(low > 0 or high < 0), "level": level, "samples": samples}
