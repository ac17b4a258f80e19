"""Sequence matching (SeqSLAM): planted trajectories in synthetic difference matrices, the candidate search
against the exhaustive one, the short-history rule, time order, bad input, and `vpr-night query --sequence` with
`recall-curve` end to end on the generated street."""

import json

import numpy as np
import pandas as pd
import pytest
from vpr_fixtures import write_street

from adfa.core.errors import UserError
from vpr_night.cli import main
from vpr_night.matches import COLUMNS
from vpr_night.sequence import SequenceParams, normalise_columns, sequence_scores, single_image_name
from vpr_night.sequence_search import candidate_count, search_sequences

pytestmark = pytest.mark.usefixtures("one_thread")
COMMON = ["--profile", "tiny", "--size", "64", "64", "--method", "obj-c5"]


def _planted(velocity: float, rows: int = 60, refs: int = 240, seed: int = 0):
    """Uniform differences in [1, 2] with a diagonal of 0.5 along round(20 + velocity t)."""
    dist = np.random.default_rng(seed).uniform(1, 2, size=(rows, refs))
    line = np.round(20 + velocity * np.arange(rows)).astype(int)
    dist[np.arange(rows), line] = 0.5
    return dist, line


@pytest.mark.parametrize("v_range, velocity", [((0.8, 1.2), 0.8), ((0.8, 1.2), 1.0), ((0.8, 1.2), 1.2),
                                               ((1.6, 2.4), 2.0)])
def test_a_planted_diagonal_is_found_at_each_velocity_of_the_range(v_range, velocity):
    params = SequenceParams(11, *v_range)
    dist, line = _planted(velocity)
    dist[30, 200] = 0.0                                   # the best single frame of query 30, far off the route
    assert dist[30].argmin() == 200
    top = sequence_scores(dist, params).argmin(axis=1)
    full = slice(params.length - 1, None)                 # queries with a whole sequence behind them
    assert top[30] == line[30]
    # whole-reference moves floor(j m / (L - 1)) follow a rounded line within one reference, exactly when whole
    assert np.abs(top[full] - line[full]).max() <= (0 if velocity == int(velocity) else 1)
    assert np.mean(top[full] == line[full]) > 0.5


def test_the_velocities_are_the_whole_moves_within_the_range():
    assert SequenceParams(10).moves() == [8, 9, 10]       # 0.8-1.2 over 9 steps, OpenSeqSLAM's enumeration
    assert SequenceParams(11).moves() == [8, 9, 10, 11, 12]
    assert SequenceParams(3, 1.1, 1.2).moves() == [2]     # no whole move inside: the nearest the middle
    assert SequenceParams(1).offsets().tolist() == [[0]]
    assert SequenceParams(4, 1.0, 1.0).offsets().tolist() == [[0, 1, 2, 3]]


def test_a_query_with_a_short_history_is_scored_over_the_frames_it_has():
    dist = np.random.default_rng(1).uniform(1, 2, size=(6, 30))
    params = SequenceParams(4, 1.0, 1.0)
    dhat = normalise_columns(dist, 0, 0, 30, 30, params.half_window)
    scores = sequence_scores(dist, params)
    np.testing.assert_allclose(scores[0], dhat[0], rtol=1e-6)         # one frame: its own normalised row
    r = np.arange(30)
    two = (dhat[1, r] + dhat[0, np.maximum(r - 1, 0)]) / 2            # two frames, the first clipped to ref 0
    np.testing.assert_allclose(scores[1], two, rtol=1e-5, atol=1e-6)
    four = sum(dhat[5 - j, np.maximum(r - j, 0)] for j in range(4)) / 4
    np.testing.assert_allclose(scores[5], four, rtol=1e-5, atol=1e-6)  # a whole sequence: L frames, no more


def test_the_contrast_normalisation_is_seqslams_window_z_score():
    dist = np.random.default_rng(2).uniform(1, 2, size=(3, 40))
    dhat = normalise_columns(dist, 0, 0, 40, 40, 5)
    for r in (0, 3, 20, 39):                                            # clipped at both ends of the database
        window = dist[:, max(0, r - 5):r + 6]
        expected = (dist[:, r] - window.mean(axis=1)) / window.std(axis=1, ddof=1)
        np.testing.assert_allclose(dhat[:, r], expected, rtol=1e-5)


def _route(refs: int = 300, queries: int = 40, dim: int = 16, seed: int = 3):
    rng = np.random.default_rng(seed)
    store = rng.normal(size=(refs, dim)).astype(np.float32)
    query = store[100:100 + queries] + 0.9 * rng.normal(size=(queries, dim)).astype(np.float32)
    return store, query


def test_the_candidate_search_is_the_exhaustive_one_when_k_is_the_database_size():
    store, queries = _route()
    params = SequenceParams(5)
    stamps_r, stamps_q = np.arange(len(store)) * 7, np.arange(len(queries)) * 3
    dist, near = search_sequences(store, stamps_r, queries, stamps_q, params, 10)
    every = np.tile(np.arange(len(store)), (len(queries), 1))
    dist_c, near_c = search_sequences(store, stamps_r, queries, stamps_q, params, 10, every)
    np.testing.assert_array_equal(near_c, near)
    np.testing.assert_allclose(dist_c, dist, rtol=1e-4)
    assert (dist >= 0).all() and (np.diff(dist, axis=1) >= 0).all()
    assert np.mean(near[:, 0] == np.arange(100, 140)) > 0.9


def test_frames_are_put_in_time_order_and_repeated_timestamps_refused():
    store, queries = _route()
    params = SequenceParams(5)
    stamps_r, stamps_q = np.arange(len(store)), np.arange(len(queries))
    dist, near = search_sequences(store, stamps_r, queries, stamps_q, params, 5)
    rng = np.random.default_rng(0)
    pr, pq = rng.permutation(len(store)), rng.permutation(len(queries))
    dist_s, near_s = search_sequences(store[pr], stamps_r[pr], queries[pq], stamps_q[pq], params, 5)
    np.testing.assert_array_equal(pr[near_s], near[pq])                 # the same matches, in the shuffled rows
    np.testing.assert_allclose(dist_s, dist[pq], rtol=1e-5)
    stamps_q[7] = stamps_q[6]
    with pytest.raises(UserError, match="the queries: timestamp 6 appears twice"):
        search_sequences(store, stamps_r, queries, stamps_q, params, 5)


def test_bad_settings_are_refused_and_candidates_clamped_to_the_database():
    with pytest.raises(UserError, match="--sequence 0: a sequence holds at least 1 query frame"):
        SequenceParams(0).validate()
    with pytest.raises(UserError, match="--sequence-velocity 1.5 1.2: need 0 < VMIN <= VMAX"):
        SequenceParams(5, 1.5, 1.2).validate()
    with pytest.raises(UserError, match="--sequence-window 1: the contrast window needs at least 2"):
        SequenceParams(5, window=1).validate()
    with pytest.warns(UserWarning, match="--sequence-candidates 50 exceeds the 30 references in the index; using 30"):
        assert candidate_count(50, 30, 20) == 30
    with pytest.raises(UserError, match="--sequence-candidates 5: fewer than the 20 references ranked"):
        candidate_count(5, 30, 20)
    assert candidate_count(None, 30, 20) == 0 and candidate_count(None, 10 ** 6, 20) == 50
    assert single_image_name("ours-c5+seq10") == "ours-c5" and single_image_name("ours-c5") is None


@pytest.fixture(scope="module")
def street(tmp_path_factory):
    return write_street(tmp_path_factory.mktemp("street"))


def test_query_sequence_writes_seq_matches_and_recall_curve_pairs_them(street, tmp_path, capsys):
    work = ["--workdir", str(tmp_path)]
    assert main(["index", "--traverse", str(street / "day"), *COMMON, *work]) == 0
    capsys.readouterr()
    # the night pass is sampled every 4 m, the day every 2 m: 2 references per query frame by default
    assert main(["query", "--traverse", str(street / "night"), *COMMON, *work, "--sequence", "3",
                 "--sequence-candidates", "25"]) == 0
    out, err = capsys.readouterr()
    assert "--sequence-candidates 25 exceeds the 20 references in the index; using 20" in err
    assert "obj-c5+seq3: 8 queries x 20 references" in out and "velocity 1.60-2.40 (moves 4)" in out
    assert "candidates 20; exhaustive: " in out and "lost 0.0 points" in out       # K = N loses nothing
    table = pd.read_csv(tmp_path / "obj-c5+seq3" / "matches.csv")
    assert list(table.columns) == list(COLUMNS) and len(table) == 8 * 20       # every query, first ones too
    assert table.groupby("query_timestamp")["rank"].apply(list).map(lambda r: r == list(range(1, 21))).all()
    record = json.loads((tmp_path / "obj-c5+seq3" / "matches.json").read_text())
    assert record["method"] == "obj-c5+seq3" and record["single_image"] == "obj-c5"
    assert record["sequence"]["length"] == 3 and record["sequence"]["window"] == 10
    assert main(["recall-curve", *work, "--out", str(tmp_path / "curve"), "--bootstrap", "200"]) == 0
    printed = capsys.readouterr().out
    assert "obj-c5+seq3 - obj-c5: R@1 at 25 m " in printed
    summary = json.loads((tmp_path / "curve" / "recall_curve.json").read_text())["methods"]
    assert list(summary) == ["obj-c5", "obj-c5+seq3"]
    versus = summary["obj-c5+seq3"]["versus_single_image"]
    assert versus["baseline"] == "obj-c5" and len(versus["interval"]) == 2
    assert set(pd.read_csv(tmp_path / "curve" / "recall_curve.csv")["method"]) == {"obj-c5", "obj-c5+seq3"}


def test_query_sequence_flags_are_checked_before_anything_is_written(street, tmp_path, capsys):
    work = ["--workdir", str(tmp_path)]
    night = ["query", "--traverse", str(street / "night"), *COMMON, *work]
    assert main(["index", "--traverse", str(street / "day"), *COMMON, *work]) == 0
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_:
        main([*night, "--sequence", "0"])
    assert exit_.value.code == 2 and "--sequence: expected an integer >= 1, got '0'" in capsys.readouterr().err
    assert main([*night, "--sequence-candidates", "5"]) == 2
    assert "--sequence-candidates needs --sequence L" in capsys.readouterr().err
    assert main([*night, "--sequence", "3", "--sequence-velocity", "2", "1"]) == 2
    assert "--sequence-velocity 2 1: need 0 < VMIN <= VMAX" in capsys.readouterr().err
    assert not (tmp_path / "obj-c5" / "query").exists()                        # refused before describing
    assert main([*night, "--sequence", "3", "--sequence-candidates", "5"]) == 2
    assert "--sequence-candidates 5: fewer than the 20 references ranked per query" in capsys.readouterr().err
    assert not (tmp_path / "obj-c5" / "matches.csv").exists() and not (tmp_path / "obj-c5+seq3").exists()


def test_the_recall_figure_draws_every_single_image_row_and_the_best_sequence_row():
    from vpr_night.recall_summary import figure_rows

    r1 = {"ours-c5": 0.2, "md2-c5": 0.1, "ours-c5+seq10": 0.3, "md2-c5+center+seq10": 0.35, "nv+seq10": 0.05}
    assert figure_rows(r1) == ["ours-c5", "md2-c5", "md2-c5+center+seq10"]
    assert figure_rows({"nv": 0.1}) == ["nv"]
