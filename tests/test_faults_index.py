"""Fault suite, indices: a bad `--index` is refused naming the part that is wrong before anything is described
or built, and a refused, failed or killed build leaves the working index as it was."""

import re
import warnings

import numpy as np
import pytest
import torch
from kill_fixtures import output_files
from vpr_fixtures import write_index_folder, write_street

import vpr_night.index_folder as index_folder
import vpr_night.shards as shards
from adfa.core.errors import UserError
from vpr_night.cli import main
from vpr_night.faiss_index import build_index
from vpr_night.index_folder import build_method_index, open_method_index
from vpr_night.index_spec import IndexParams

COMMON = ["--profile", "tiny", "--size", "64", "64", "--method", "obj-c5"]


@pytest.mark.parametrize(("kind", "message"), [
    ("PQ0", "in 'PQ0', the PQ sub-quantisers must be at least 1, not 0"),
    ("OPQ0,PQ8", "in 'OPQ0', the OPQ sub-quantisers must be at least 1"),
    ("OPQ4_0,PQ4", "in 'OPQ4_0', the OPQ output dimensions must be at least 1"),
    ("PCA0,Flat", "in 'PCA0', the PCA components must be at least 1"),
    ("PCAW-3,Flat", "in 'PCAW-3', the PCA components must be at least 1, not -3"),
    ("IVF2,PQ8x0", "in 'PQ8x0', the PQ bits must be from 1 to 16, not 0"),
    ("PQ8x17", "in 'PQ8x17', the PQ bits must be from 1 to 16"),
    ("IVF0,Flat", "in 'IVF0', the IVF lists must be at least 1"),
    ("IVF8_HNSW0,PQ4", "in 'IVF8_HNSW0', the HNSW links must be at least 2"),   # faiss aborts the process
    ("IVF8_HNSW1,Flat", "in 'IVF8_HNSW1', the HNSW links must be at least 2"),  # faiss segfaults
    ("RR0,Flat", "in 'RR0', the random rotation dimensions must be at least 1"),
    ("Bogus12", "not a preset .exact, flat, .*nor a faiss factory string"),
    ("PCA16,LSH", "'LSH' is not a component vpr-night builds"),
    ("IVF8(PQ4),Flat", "'IVF8.PQ4.' is not a component"),
    ("PCA16,pq8", "'pq8' is not a component"),
    ("HNSW32", "'HNSW32' cannot be built in shards"),
    ("IVF8,Flat,Refine(Flat)", "'Refine.Flat.' cannot be built in shards"),
    ("Flat,PQ8", "'Flat' is the encoding and comes last, but 'PQ8' follows it"),
    ("PQ8,IVF4", "'PQ8' is the encoding and comes last"),
    ("IVF4,OPQ4,PQ4", "'OPQ4' comes after 'IVF4': transforms go before the inverted lists"),
    ("IVF4,IVF8,Flat", "'IVF8': a second inverted-list stage"),
    ("OPQ4,PCA16,Flat", "'PCA16': a PCA stage comes first only"),
    ("OPQ8", "'OPQ8' needs an encoding after it"),
    ("IVF{nlist}", "'IVF.nlist.' needs an encoding after it"),
    ("PCA8", "nothing after the PCA stage"),
    ("IVF8,,Flat", "not a preset .* nor a faiss factory string .an empty part"),
    ("", "not a preset"),
])
def test_a_bad_factory_string_is_refused_naming_the_part(kind, message):
    with pytest.raises(UserError, match=f"^--index {re.escape(repr(kind))}: .*{message}"):
        IndexParams(kind=kind)


@pytest.mark.parametrize(("field", "flag"), [("max_train", "--max-train"), ("nprobe", "--nprobe"),
                                             ("ef_search", "--ef-search")])
def test_bad_index_numbers_are_refused_by_flag(field, flag):
    with pytest.raises(UserError, match=f"{flag} must be a positive integer, got 0"):
        IndexParams(**{field: 0})


@pytest.mark.parametrize(("kind", "n", "message"), [
    ("OPQ4,PQ4", 20, "'OPQ4' needs at least 32 training descriptors .its input dimension., there are 20"),
    ("OPQ4,IVF2,Flat", 31, "'OPQ4' needs at least 32 training descriptors"),   # faiss corrupts memory
    ("PQ4", 1, "'PQ4' needs at least 2 training descriptors, there are 1"),
])
def test_a_stage_too_few_references_can_train_is_refused(kind, n, message):
    base = np.random.default_rng(0).normal(size=(n, 32)).astype(np.float32)
    with pytest.raises(UserError, match=message):
        build_index(base, IndexParams(kind=kind))


@pytest.mark.parametrize(("kind", "factory", "lowered"), [
    ("OPQ8_64,PQ8", "OPQ8_32,PQ8x6np", "OPQ output dimensions: 32 instead of 64"),
    ("RR64,PQ5", "RR32,PQ4x6np", "random rotation dimensions: 32 instead of 64"),
    ("IVF400,SQ8", "IVF1,SQ8", "IVF lists: 1 instead of 400"),
    ("L2norm,IVF1_HNSW,Flat", "L2norm,IVF1_HNSW,Flat", None),
])
def test_numbers_the_data_cannot_support_are_lowered_with_a_warning(kind, factory, lowered):
    base = np.random.default_rng(0).normal(size=(64, 32)).astype(np.float32)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _, info = build_index(base, IndexParams(kind=kind))
    assert info["factory"] == factory
    assert lowered is None or any(lowered in str(w.message) for w in caught)


@pytest.fixture(scope="module")
def street(tmp_path_factory):
    return write_street(tmp_path_factory.mktemp("street"))


def test_a_refused_index_or_query_command_leaves_the_outputs_as_they_were(street, tmp_path, capsys):
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        work = ["--workdir", str(tmp_path)]
        assert main(["index", "--traverse", str(street / "day"), *COMMON, *work]) == 0
        before = output_files(tmp_path)
        for kind in ("PQ0", "IVF2,PQ8x0", "PCA16,LSH", "OPQ4,PQ4"):   # the last refused after describing
            capsys.readouterr()
            assert main(["index", "--traverse", str(street / "day"), *COMMON, *work, "--index", kind]) == 2
            err = capsys.readouterr().err
            assert err.startswith(f"vpr-night index: error: --index {kind!r}") and err.count("\n") == 1, err
            assert output_files(tmp_path) == before
        # a second method without an index: refused before the first one's queries and matches are written
        assert main(["query", "--traverse", str(street / "night"), *COMMON, "sem-c5", *work]) == 2
        assert "sem-c5/index/index.json: file not found" in capsys.readouterr().err
        assert output_files(tmp_path) == before
        assert main(["query", "--traverse", str(street / "night"), *COMMON, *work]) == 0
    finally:
        torch.set_num_threads(threads)


@pytest.fixture
def flat_index(tmp_path):
    return write_index_folder(tmp_path / "index")


def test_a_build_that_fails_midway_leaves_the_old_index_usable(flat_index, monkeypatch):
    folder, descriptors, meta = flat_index
    before = output_files(folder)
    monkeypatch.setattr(shards, "add_rows", lambda *a: (_ for _ in ()).throw(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        build_method_index(folder, descriptors, meta, IndexParams(kind="PCA8,Flat"))
    assert {k: v for k, v in output_files(folder).items() if ".build/" not in k} == before
    assert open_method_index(folder).info["kind"] == "flat"


def test_a_kill_between_the_index_and_its_record_is_rebuilt_not_reused(flat_index, monkeypatch):
    folder, descriptors, meta = flat_index
    monkeypatch.setattr(index_folder, "write_json", lambda *a: (_ for _ in ()).throw(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        build_method_index(folder, descriptors, meta, IndexParams(kind="PCA8,Flat"))
    with pytest.raises(UserError, match="index.faiss: damaged"):   # the new file, the old record: named
        open_method_index(folder)
    monkeypatch.undo()
    info = build_method_index(folder, descriptors, meta, IndexParams())   # the old settings: built again
    assert info["kind"] == "flat" and open_method_index(folder).index.ntotal == 12
