"""faiss indices: presets and factory strings, the PCA stage, re-ranking, search parameters, exact search and the
resumable sharded build, on tiny generated descriptors."""

import json
import os
import signal
import subprocess
import sys
import warnings
from pathlib import Path

import faiss
import numpy as np
import pytest

import vpr_night.shards as shards
from adfa.core.errors import UserError
from adfa.core.threads import faiss_threads, torch_threads
from vpr_night.exact import exact_search
from vpr_night.faiss_index import (
    IndexParams,
    build_index,
    read_index,
    save_index,
    search,
    set_search_params,
    train_index,
)
from vpr_night.index_spec import resolve


def _clustered(n=400, d=256, seed=0):
    """Unit references and queries near them (well separated: each query's nearest reference is its own)."""
    rng = np.random.default_rng(seed)
    base = rng.normal(size=(n, d)).astype(np.float32)
    base /= np.linalg.norm(base, axis=1, keepdims=True)
    queries = base + 0.2 / np.sqrt(d) * rng.normal(size=base.shape).astype(np.float32)
    return base, queries


def _quiet_build(descriptors, kind, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return build_index(descriptors, IndexParams(kind=kind, **kw))


@pytest.mark.parametrize("kind, per_descriptor", [
    ("exact", 4 * 256), ("PCA64,Flat", 4 * 64), ("PCAW64,Flat", 4 * 64), ("IVF{nlist},PQ32", 32 + 8),
    ("OPQ8_32,IVF{nlist}_HNSW16,PQ8", 8 + 8), ("city", 56 + 8), ("compact", 64)])
def test_indices_find_the_perturbed_reference(kind, per_descriptor, tmp_path):
    base, queries = _clustered()
    index, info = _quiet_build(base.astype(np.float16), kind)
    save_index(index, tmp_path / "i.faiss")
    index = read_index(tmp_path / "i.faiss", info["ivf"])      # memory-mapped
    dist, idx = search(index, queries, 3, rerank=info["rerank"], store=base)
    exact_dist, exact_idx = exact_search(base, queries, 3)
    assert idx.shape == (400, 3) and (idx >= 0).all()
    assert (idx[:, 0] == exact_idx[:, 0]).mean() > 0.95 and (exact_idx[:, 0] == np.arange(400)).all()
    assert np.all(np.diff(dist, axis=1) >= -1e-5)
    assert info["memory_bytes"]["per_descriptor"] == per_descriptor
    if kind in ("exact", "city"):   # exact distances: the flat index, or re-ranked from the float store
        assert dist[:, 0] == pytest.approx(exact_dist[:, 0], rel=1e-3)


def test_reranking_restores_the_exact_order_of_a_coarse_index():
    base, queries = _clustered(n=300, d=64, seed=1)
    index, _ = _quiet_build(base, "PQ2x2")               # 4-bit codes: a poor first ranking
    _, coarse = search(index, queries, 1)
    dist, idx = search(index, queries, 5, rerank=100, store=base)
    exact_idx = exact_search(base, queries, 5)[1]
    assert (coarse[:, 0] == exact_idx[:, 0]).mean() < 0.9
    assert (idx[:, 0] == exact_idx[:, 0]).mean() > 0.98
    assert dist == pytest.approx(np.linalg.norm(queries[:, None] - base[idx], axis=2), rel=1e-4)  # exact
    with pytest.raises(UserError, match=r"holds \(299, 64\) descriptors, the index 300 x 64"):
        search(index, queries, 5, rerank=10, store=base[:-1])
    with pytest.raises(UserError, match="re-ranking needs the references' descriptors"):
        search(index, queries, 5, rerank=10)


def test_bad_queries_and_k_are_clear_errors():
    base, queries = _clustered(n=5, d=16)
    index, _ = build_index(base, IndexParams())
    with pytest.warns(UserWarning, match="--top-k 20 exceeds the 5 references"):
        dist, idx = search(index, queries, 20)
    assert idx.shape == (5, 5) and sorted(idx[0]) == [0, 1, 2, 3, 4]
    with pytest.raises(UserError, match="--top-k must be at least 1"):
        search(index, queries, 0)
    with pytest.raises(UserError, match=r"queries of shape \(5, 8\) for an index of dimension 16"):
        search(index, queries[:, :8], 1)
    with pytest.raises(UserError, match="queries of dimension 8 for references of dimension 16"):
        exact_search(base, queries[:, :8], 1)
    with pytest.raises(UserError, match="index.faiss: index not found"):
        read_index("/nonexistent/index.faiss", ivf=False)


def test_search_parameters_are_set_per_query_and_refused_where_meaningless():
    base, _ = _clustered(n=2000, d=32)
    index, res = train_index(base, IndexParams(kind="IVF32_HNSW8,Flat", nprobe=4, ef_search=40))
    ivf = faiss.extract_index_ivf(index)
    assert (ivf.nprobe, faiss.downcast_index(ivf.quantizer).hnsw.efSearch) == (4, 40)
    set_search_params(index, nprobe=1000, ef_search=7)
    assert (ivf.nprobe, faiss.downcast_index(ivf.quantizer).hnsw.efSearch) == (32, 7)   # nprobe <= nlist
    flat, _ = build_index(base, IndexParams())
    with pytest.raises(UserError, match="--nprobe 8: the index has no inverted lists"):
        set_search_params(flat, nprobe=8)
    with pytest.raises(UserError, match="--ef-search 8: the index has no HNSW graph"):
        set_search_params(flat, ef_search=8)


def test_settings_are_clamped_to_small_databases_and_bad_strings_refused():
    with pytest.warns(UserWarning) as caught:
        res = resolve(IndexParams(kind="ivfpq"), n=100, dim=65536)
    assert {str(w.message).split(":")[0] for w in caught} == {"PQ bits", "IVF lists"}
    assert res.factory == "IVF2,PQ64x6np" and res.ivf and res.n_train == 100
    with pytest.warns(UserWarning, match="PCA components: 50 instead of 256"):
        res = resolve(IndexParams(kind="PCAW256,Flat"), n=50, dim=1000)
    assert (res.pca_dim, res.whiten, res.factory_full) == (50, True, "PCAW50,Flat")
    with pytest.warns(UserWarning, match="PQ sub-quantisers: 50 instead of 64"):
        assert resolve(IndexParams(kind="PQ64", max_train=10_000), n=10_000, dim=1000).factory == "PQ50x8np"
    big = IndexParams(kind="PCA1024,Flat", max_train=10**6)
    assert resolve(big, 10**6, 65536).n_train_pca == 4096                      # 1 GiB of training vectors
    assert resolve(IndexParams(kind="PCA64,IVF{nlist},PQ8", max_train=10**6), 10**6, 4096).n_train_pca == 1024
    assert resolve(IndexParams(kind="IVF{nlist},PQ8"), 10**6, 64).n_train == 160_000   # max_train: 4000 lists
    with pytest.warns(UserWarning, match="IVF lists: 2564 instead of 4000"):
        resolve(IndexParams(kind="IVF{nlist},PQ8", max_train=100_000), 10**6, 64)
    with pytest.raises(UserError, match="'Bogus12': not a preset .*nor a faiss factory string of the components"):
        IndexParams(kind="Bogus12")
    with pytest.raises(UserError, match="only flat-code and IVF indices can be built in shards"):
        IndexParams(kind="HNSW8")
    with pytest.raises(UserError, match="nothing after the PCA stage"):
        IndexParams(kind="PCA12")
    with pytest.raises(UserError, match="not a preset .* nor a faiss factory string"):
        IndexParams(kind="IVF8,,Flat")


KILLED_BUILD = """
import os, signal, sys, warnings
from pathlib import Path
import faiss
import numpy as np
import vpr_night.shards as shards
from vpr_night.faiss_index import IndexParams

warnings.simplefilter("ignore")
added, add_rows = [], shards.add_rows

def killed_after_two(index, descriptors, start, stop):
    if len(added) == 2:
        os.kill(os.getpid(), signal.SIGKILL)      # no cleanup, no finally: a real kill
    added.append(start)
    add_rows(index, descriptors, start, stop)

shards.add_rows = killed_after_two
faiss.omp_set_num_threads(int(sys.argv[4]))      # a process of its own: nothing to restore
base = np.load(sys.argv[1])
shards.build_sharded(Path(sys.argv[2]), base, IndexParams(kind=sys.argv[3]), "key", shard_rows=300)
"""


THREAD_KINDS = ["PCA16,OPQ4,IVF{nlist}_HNSW8,PQ4", "PCA16,PQ4", "OPQ4,PQ4", "PCAW16,IVF8,Flat"]


@pytest.mark.parametrize("kind", THREAD_KINDS)
def test_builds_are_byte_identical_at_any_thread_count(kind):
    base, _ = _clustered(n=1000, d=32)
    built = []
    for threads in (1, 2, 3):
        with faiss_threads(threads), torch_threads(threads):
            index, info = _quiet_build(base, kind)
            assert faiss.omp_get_max_threads() == threads    # the build left the caller's setting as it was
        built.append(faiss.serialize_index(index).tobytes())
    assert built[0] == built[1] == built[2]
    assert info["build_env"] == {"faiss": faiss.__version__, "numpy": np.__version__, "threads": 1}


@pytest.mark.parametrize("kind, killed_threads, threads", [
    ("PCA16,OPQ4,IVF{nlist}_HNSW8,PQ4", 1, 2), ("PCA16,PQ4", 2, 1), ("OPQ4,PQ4", 1, 2)])
def test_a_killed_sharded_build_resumes_and_equals_an_uninterrupted_one(kind, killed_threads, threads, tmp_path,
                                                                       monkeypatch):
    base, queries = _clustered(n=1000, d=32)
    np.save(tmp_path / "base.npy", base)
    params = IndexParams(kind=kind)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parents[1]),
                                                        os.environ.get("PYTHONPATH", "")])}
    killed = subprocess.run([sys.executable, "-c", KILLED_BUILD, str(tmp_path / "base.npy"),
                             str(tmp_path / "resumed.faiss"), kind, str(killed_threads)], env=env,
                            capture_output=True)
    assert killed.returncode == -signal.SIGKILL, killed.stderr.decode()
    assert not (tmp_path / "resumed.faiss").exists() and (tmp_path / "resumed.faiss.build").is_dir()
    added, add_rows = [], shards.add_rows

    def counted(index, descriptors, start, stop):
        added.append(start)
        add_rows(index, descriptors, start, stop)

    logs = []
    with warnings.catch_warnings(), faiss_threads(threads):
        warnings.simplefilter("ignore")
        shards.build_sharded(tmp_path / "whole.faiss", base, params, "key", shard_rows=300)
        monkeypatch.setattr(shards, "add_rows", counted)
        monkeypatch.setattr(shards, "train_index", None)     # resuming must not train again
        _, info = shards.build_sharded(tmp_path / "resumed.faiss", base, params, "key", shard_rows=300,
                                       log=logs.append)
    assert added == [600, 900] and "resuming the index build after 2 finished shard(s)" in logs[0]
    assert (tmp_path / "resumed.faiss").read_bytes() == (tmp_path / "whole.faiss").read_bytes()
    assert not (tmp_path / "resumed.faiss.build").exists() and info["ntotal"] == 1000
    index = read_index(tmp_path / "resumed.faiss", info["ivf"])
    assert (search(index, queries, 1)[1][:, 0] == np.arange(1000)).mean() > 0.9


def _interrupted_build(tmp_path, monkeypatch):
    """The references of a PCA8,Flat build into tmp_path/i.faiss interrupted after its first shard."""
    base, _ = _clustered(n=100, d=16)
    monkeypatch.setattr(shards, "save_index", lambda index, path: (_ for _ in ()).throw(KeyboardInterrupt)
                        if "shard-00001" in str(path) else save_index(index, path))
    with pytest.raises(KeyboardInterrupt):
        shards.build_sharded(tmp_path / "i.faiss", base, IndexParams(kind="PCA8,Flat"), "key", shard_rows=40)
    monkeypatch.setattr(shards, "save_index", save_index)
    return base


def test_a_build_of_other_settings_starts_over(tmp_path, monkeypatch):
    base = _interrupted_build(tmp_path, monkeypatch)
    logs = []
    _, info = shards.build_sharded(tmp_path / "i.faiss", base, IndexParams(kind="PCA4,Flat"), "key",
                                   shard_rows=40, log=logs.append)
    assert logs == [] and info["pca_dim"] == 4
    with pytest.raises(UserError, match="--shard-size must be at least 1"):
        shards.build_sharded(tmp_path / "j.faiss", base, IndexParams(), "key", shard_rows=0)


def test_a_build_interrupted_under_other_library_versions_starts_over_and_says_so(tmp_path, monkeypatch):
    base = _interrupted_build(tmp_path, monkeypatch)
    state_path = tmp_path / "i.faiss.build" / "state.json"
    state = json.loads(state_path.read_text())
    state_path.write_text(json.dumps({**state, "build_env": {**state["build_env"], "faiss": "0.0"}}))
    logs = []
    _, info = shards.build_sharded(tmp_path / "i.faiss", base, IndexParams(kind="PCA8,Flat"), "key",
                                   shard_rows=40, log=logs.append)
    assert len(logs) == 1 and "starting the index build over" in logs[0] and "faiss 0.0" in logs[0]
    assert f"faiss {faiss.__version__}" in logs[0] and info["build_env"]["faiss"] == faiss.__version__
