"""Place recognition core: recall definitions, the matches table and the descriptor cache (indices:
test_vpr_index.py)."""


import numpy as np
import pytest

from adfa.core.errors import UserError
from adfa.core.fileio import read_json, write_json
from vpr_night.matches import COLUMNS, error_matrix, matches_table, read_matches
from vpr_night.recall import recall_at_n, recall_curve
from vpr_night.store import compute_cached, load_descriptors


def test_recall_curve_counts_queries_within_each_radius():
    radii, recall = recall_curve(np.array([0.0, 2.5, 30.0, 150.0]), max_radius_m=100)
    assert radii[0] == 0 and radii[-1] == 100 and len(radii) == 101
    assert recall[0] == 0.25          # the exact match counts at r = 0
    assert recall[2] == 0.25 and recall[3] == 0.5
    assert recall[30] == 0.75 and recall[100] == 0.75   # 150 m is never within range
    assert np.all(np.diff(recall) >= 0)


def test_recall_at_n_uses_any_of_the_first_n_ranks():
    errors = np.array([[30.0, 10.0, 50.0],    # first hit at rank 2
                       [5.0, 90.0, 90.0],     # rank 1
                       [40.0, 60.0, np.nan]])  # never (and one rank missing)
    r = recall_at_n(errors, (1, 2, 3), radius_m=25)
    assert r == {1: pytest.approx(1 / 3), 2: pytest.approx(2 / 3), 3: pytest.approx(2 / 3)}


def test_matches_table_roundtrip_and_errors(tmp_path):
    q_pos = np.array([[0.0, 0.0], [100.0, 0.0]])
    r_pos = np.array([[3.0, 4.0], [100.0, 30.0], [0.0, 1.0]])
    table = matches_table(np.array([10, 20]), q_pos, np.array([1, 2, 3]), r_pos,
                          neighbours=np.array([[0, 2], [1, 0]]), distances=np.array([[0.1, 0.2], [0.3, 0.4]]))
    assert list(table.columns) == list(COLUMNS)
    assert table["gps_error_m"].tolist() == pytest.approx([5.0, 1.0, 30.0, np.hypot(97, 4)])
    assert table["rank"].tolist() == [1, 2, 1, 2] and table["ref_timestamp"].tolist() == [1, 3, 2, 1]
    path = tmp_path / "m.csv"
    table.to_csv(path, index=False)
    errors = error_matrix(read_matches(path))
    assert errors.shape == (2, 2) and errors[1, 0] == pytest.approx(30.0)
    table.drop(columns=["gps_error_m"]).to_csv(path, index=False)
    with pytest.raises(UserError, match="m.csv: missing column.*gps_error_m"):
        read_matches(path)


def test_descriptor_cache_reuses_recomputes_and_resumes(tmp_path):
    data = np.arange(12, dtype=np.float32).reshape(6, 2)
    calls = []

    def batches(start, stop_after=None):
        for i in range(start, 6, 2):
            if stop_after is not None and i >= stop_after:
                raise KeyboardInterrupt
            calls.append(i)
            yield data[i:i + 2]

    parts = {"model": "a", "images": "x"}
    with pytest.raises(KeyboardInterrupt):
        compute_cached(tmp_path, parts, 6, lambda s: batches(s, stop_after=4), {}, log=lambda m: None)
    logs = []
    out, meta = compute_cached(tmp_path, parts, 6, batches, {"method": "m"}, log=logs.append)
    assert calls == [0, 2, 4] and "resuming descriptor extraction at 4/6" in logs[0]
    assert np.array_equal(out, data) and meta["dim"] == 2 and meta["method"] == "m"
    calls.clear()
    compute_cached(tmp_path, parts, 6, batches, {}, log=logs.append)
    assert calls == []
    out, meta = compute_cached(tmp_path, {"model": "b", "images": "x"}, 6, batches, {}, dtype="float16",
                               log=logs.append)
    assert calls == [0, 2, 4] and out.dtype == np.float16 and "stale (model changed)" in logs[-1]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["descriptors.json", "descriptors.npy"]
    np.save(tmp_path / "descriptors.npy", data[:3])
    with pytest.raises(UserError, match="descriptors.npy: damaged descriptors"):
        load_descriptors(tmp_path)
    info = read_json(tmp_path / "descriptors.json")
    del info["sha256"]  # a cache of a version without digests: the shape check still names the file
    write_json(tmp_path / "descriptors.json", info)
    with pytest.raises(UserError, match=r"descriptors.npy: holds \(3, 2\), but descriptors.json says 6 x 2"):
        load_descriptors(tmp_path)
