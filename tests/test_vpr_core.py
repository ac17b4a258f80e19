"""Place recognition core: recall definitions, the matches table, faiss indices and the descriptor cache."""

import warnings

import numpy as np
import pytest

from adfa.cli_tools import UserError
from vpr_night.index import IndexParams, build_index, load_index, memory_bytes, resolve, save_index, search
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


def _clustered(n=400, d=256, seed=0):
    rng = np.random.default_rng(seed)
    base = rng.normal(size=(n, d)).astype(np.float32)
    base /= np.linalg.norm(base, axis=1, keepdims=True)
    queries = base + 0.2 / np.sqrt(d) * rng.normal(size=base.shape).astype(np.float32)
    return base, queries


@pytest.mark.parametrize("kind", ["flat", "pca-flat", "ivfpq"])
def test_indices_find_the_perturbed_reference(kind, tmp_path):
    base, queries = _clustered()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        index, info = build_index(base.astype(np.float16), IndexParams(kind=kind, pca_dim=64, pq_m=32))
    save_index(index, tmp_path / "i.faiss")
    index = load_index(tmp_path / "i.faiss")
    dist, idx = search(index, queries, 3)
    assert idx.shape == (400, 3) and (idx >= 0).all()
    assert (idx[:, 0] == np.arange(400)).mean() > 0.95
    assert np.all(np.diff(dist, axis=1) >= -1e-5)
    if kind == "flat":
        exact = np.linalg.norm(queries - base.astype(np.float16).astype(np.float32), axis=1)
        assert dist[:, 0] == pytest.approx(exact, rel=1e-3)
    assert info["memory_bytes"]["per_descriptor"] == {"flat": 4 * 256, "pca-flat": 4 * 64, "ivfpq": 32 + 8}[kind]


def test_top_k_beyond_database_is_clamped_with_warning():
    base, queries = _clustered(n=5, d=16)
    index, _ = build_index(base)
    with pytest.warns(UserWarning, match="--top-k 20 exceeds the 5 references"):
        dist, idx = search(index, queries, 20)
    assert idx.shape == (5, 5) and sorted(idx[0]) == [0, 1, 2, 3, 4]


def test_compressed_settings_are_clamped_to_small_databases():
    with pytest.warns(UserWarning, match="6-bit codes"):
        res = resolve(IndexParams(kind="ivfpq", pq_m=64), n=100, dim=65536)
    assert res.pq_bits == 6 and res.nlist == 2 and 65536 % res.pq_m == 0
    assert memory_bytes(res, 1000)["per_descriptor"] == 48 + 8
    with pytest.warns(UserWarning, match="pca-flat: 50 components"):
        assert resolve(IndexParams(kind="pca-flat"), n=50, dim=1000).pca_dim == 50
    with pytest.raises(UserError, match="unknown index 'hnsw'"):
        resolve(IndexParams(kind="hnsw"), 10, 10)
    with pytest.raises(UserError, match="index.faiss: index not found"):
        load_index("/nonexistent/index.faiss")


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
    with pytest.raises(UserError, match=r"descriptors.npy: holds \(3, 2\), but descriptors.json says 6 x 2"):
        load_descriptors(tmp_path)
