"""Intervals for recalls: the bootstrap over queries, paired differences and random retrieval."""

import numpy as np
import pytest

from vpr_night.significance import bootstrap_interval, chance_recall, paired_difference, verdict


def _hits(queries: int, share: float) -> np.ndarray:
    hits = np.zeros(queries)
    hits[: round(share * queries)] = 1
    return np.random.default_rng(1).permutation(hits)


def test_bootstrap_interval_brackets_the_recall_and_narrows_with_more_queries():
    few, many = _hits(50, 0.2), _hits(5000, 0.2)
    low, high = bootstrap_interval(few)
    assert low < 0.2 < high and high - low > 0.15          # 10 hits of 50: about +-11 points
    wide_low, wide_high = bootstrap_interval(many)
    assert wide_low < 0.2 < wide_high
    assert (wide_high - wide_low) < (high - low) / 5        # 1/sqrt(queries): ten times narrower
    assert np.array_equal(bootstrap_interval(few, seed=3), bootstrap_interval(few, seed=3))
    # one interval per column: a certain column has no spread
    columns = np.stack([few, np.ones(50)], axis=1)
    intervals = bootstrap_interval(columns)
    assert intervals.shape == (2, 2) and intervals[:, 1].tolist() == [1.0, 1.0]
    assert intervals[:, 0] == pytest.approx([low, high])
    with pytest.raises(ValueError, match="at least one sample"):
        bootstrap_interval(np.zeros(0))


def test_paired_difference_separates_a_consistent_gain_that_an_unpaired_view_hides():
    base = _hits(400, 0.3)
    same = paired_difference(base, base)
    assert same["difference"] == 0 and same["interval"] == [0, 0] and not same["separated"]
    assert verdict(same) == "the same queries recalled"
    better = base.copy()
    better[np.flatnonzero(base == 0)[:6]] = 1                # six more queries found, none lost
    found = paired_difference(better, base)
    assert found["difference"] == pytest.approx(6 / 400) and found["separated"]
    assert found["interval"][0] > 0 and verdict(found) == "separated"
    # the two unpaired intervals overlap: only pairing the queries shows the gain
    assert bootstrap_interval(better)[0] < bootstrap_interval(base)[1]
    noisy = base.copy()
    noisy[np.flatnonzero(base == 1)[:20]] = 0                # 20 lost, 20 others found: no gain
    noisy[np.flatnonzero(base == 0)[:20]] = 1
    mixed = paired_difference(noisy, base)
    assert mixed["difference"] == 0 and not mixed["separated"] and mixed["interval"][0] < 0 < mixed["interval"][1]
    assert verdict(mixed) == "within the noise of the queries"
    with pytest.raises(ValueError, match="equal, non-empty"):
        paired_difference(base, base[:10])


def test_chance_recall_is_the_share_of_references_within_each_radius():
    refs = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [30.0, 0.0]])
    queries = np.array([[0.0, 0.0], [30.0, 0.0]])
    chance = chance_recall(queries, refs, [0.0, 5.0, 15.0, 100.0])
    # each query: 1 reference at 0 m, 2 within 15 m, all 4 within 100 m
    assert chance.tolist() == pytest.approx([0.25, 0.25, 0.5, 1.0])
    assert chance_recall(np.array([[15.0, 0.0]]), refs, [4.0, 5.0]).tolist() == [0.0, 0.5]
