"""Recall against GPS radius (the paper's Fig. 5) and recall@N at a fixed radius (every VPR benchmark).

recall(r) = |{q : ||p_q - p_ref(top-1 of q)|| <= r}| / |Q|, the share of queries whose best-ranked
reference lies within r metres of the query's GPS position (Sec. 4, "recall rate ... for the localization
radius varying between 0 to 100 meters"). recall@N at 25 m: the share of queries with at least one of
their N best-ranked references within 25 m (gmberton/VPR-methods-evaluation, `--recall_values 1 5 10 20`).
"""

from __future__ import annotations

import numpy as np

RECALL_VALUES = (1, 5, 10, 20)
POSITIVE_RADIUS_M = 25.0


def recall_curve(top1_error_m: np.ndarray, max_radius_m: float = 100.0, step_m: float = 1.0) -> tuple[
        np.ndarray, np.ndarray]:
    """(radii, recall) for radii 0, step, ..., max_radius: share of `top1_error_m` (one per query) <= r."""
    errors = np.asarray(top1_error_m, dtype=np.float64)
    if errors.ndim != 1 or errors.size == 0:
        raise ValueError("need a non-empty 1-D array of top-1 GPS errors")
    radii = np.arange(0.0, max_radius_m + step_m / 2, step_m)
    ordered = np.sort(errors)
    recall = np.searchsorted(ordered, radii, side="right") / errors.size
    return radii, recall


def hits_at_n(errors_m: np.ndarray, n_values: tuple[int, ...] = RECALL_VALUES,
              radius_m: float = POSITIVE_RADIUS_M) -> dict[int, np.ndarray]:
    """Per query, whether one of its N best-ranked references lies within `radius_m`, for each N.
    `errors_m`: queries x ranks, the GPS error of each ranked reference (NaN where a query has fewer ranks).
    N beyond the available ranks uses all of them: the caller decides whether that is valid."""
    errors = np.asarray(errors_m, dtype=np.float64)
    if errors.ndim != 2 or errors.shape[0] == 0:
        raise ValueError("need a (queries, ranks) array of GPS errors")
    hit = np.nan_to_num(errors, nan=np.inf) <= radius_m
    first_hit = np.where(hit.any(axis=1), hit.argmax(axis=1) + 1, np.iinfo(np.int64).max)
    return {n: first_hit <= n for n in n_values}


def recall_at_n(errors_m: np.ndarray, n_values: tuple[int, ...] = RECALL_VALUES,
                radius_m: float = POSITIVE_RADIUS_M) -> dict[int, float]:
    """recall@N: the share of queries that `hits_at_n` counts, for each N."""
    return {n: float(np.mean(hits)) for n, hits in hits_at_n(errors_m, n_values, radius_m).items()}


def top1_recall(query_positions: np.ndarray, ref_positions: np.ndarray, neighbours: np.ndarray,
                radius_m: float = POSITIVE_RADIUS_M) -> float:
    """recall@1 at `radius_m` of ranked `neighbours` (queries x k indices into `ref_positions`; a reference at a
    NaN position, such as a distractor from another town, is never within range)."""
    errors = np.linalg.norm(ref_positions[neighbours[:, :1]] - query_positions[:, None], axis=2)
    return recall_at_n(errors, (1,), radius_m)[1]


def hubness(top1_refs: np.ndarray, hubs: int = 5) -> dict[str, float | int]:
    """How much retrieval collapses onto "hub" references: the share of queries (percent) whose top-1 is one of
    the `hubs` most-returned references, and how many distinct references are ever returned first."""
    _, counts = np.unique(np.asarray(top1_refs), return_counts=True)
    share = np.sort(counts)[::-1][:hubs].sum() / len(top1_refs)
    return {f"top{hubs}_hub_share": round(100 * float(share), 2), "distinct_top1": int(len(counts))}
