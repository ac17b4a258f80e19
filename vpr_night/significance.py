"""How far a recall can be trusted: bootstrap intervals over the queries, paired differences between
methods (`adfa.evaluation.bootstrap`, shared with Table 1's depth intervals), and the recall of random
retrieval.

A recall measured on Q queries is a share of Q trials: at Q = 160 and 17% its 95% interval spans about
+-6 points. Two methods queried with the same queries are compared by resampling the queries once for both
(a paired bootstrap), which cancels the difficulty the queries share. Random retrieval ranks a reference
drawn uniformly first, so its recall(r) is the mean over queries of the share of references within r
metres: on a short route it is far from zero, and a method near it has learnt nothing about the places.
The paper reports no intervals (Fig. 5); these are ours.
"""

from __future__ import annotations

import numpy as np

# the generic bootstrap lives with the depth evaluation, which intervals Table 1 the same way
from adfa.evaluation.bootstrap import BOOTSTRAP_SAMPLES, bootstrap_interval, paired_difference

__all__ = ["BOOTSTRAP_SAMPLES", "bootstrap_interval", "paired_difference", "percent", "points", "verdict",
           "chance_recall"]


def percent(share, interval=None) -> str:
    """A share as a percentage, "17.5", with its interval where given, "17.5 [11.9, 23.8]"; "-" for None."""
    if share is None:
        return "-"
    return f"{100 * share:.1f}" + (f" [{100 * interval[0]:.1f}, {100 * interval[1]:.1f}]" if interval else "")


def points(difference: dict, unit: str = "") -> str:
    """A `paired_difference` in percentage points with its interval: "-0.6 [-7.5, +6.2]", or with `unit`
    "-0.6 points [-7.5, +6.2]"."""
    low, high = difference["interval"]
    return f"{100 * difference['difference']:+.1f}{' ' + unit if unit else ''} [{100 * low:+.1f}, {100 * high:+.1f}]"


def verdict(difference: dict) -> str:
    """A few words for a `paired_difference`: separated, no difference at all, or within the noise."""
    if difference["separated"]:
        return "separated"
    if difference["interval"] == [0.0, 0.0]:
        return "the same queries recalled"
    return "within the noise of the queries"


def chance_recall(query_positions, ref_positions, radii) -> np.ndarray:
    """recall(r) of random retrieval: the mean over queries of the share of references within r metres.
    A k-d tree finds only the references within the largest radius, so a million references cost no more
    memory than their neighbourhoods."""
    from sklearn.neighbors import KDTree

    queries, refs = np.asarray(query_positions, np.float64), np.asarray(ref_positions, np.float64)
    radii = np.asarray(radii, np.float64)
    if len(queries) == 0 or len(refs) == 0:
        raise ValueError("need at least one query and one reference position")
    _, distances = KDTree(refs).query_radius(queries, r=float(radii.max()), return_distance=True, sort_results=True)
    within = np.stack([np.searchsorted(near, radii, side="right") for near in distances])
    return within.mean(axis=0) / len(refs)
