"""Fault suite, damaged files and wrong kinds: a checkpoint or index whose bytes changed, an index whose files
disagree, and a run of the wrong kind given to a descriptor method are clear errors naming the file or flag."""

import warnings

import numpy as np
import pytest
import torch
from vpr_fixtures import write_index_folder

from adfa.core.errors import UserError
from adfa.core.fileio import file_sha256, load_checkpoint, read_json, save_checkpoint, write_json
from adfa.core.runs import RunDir
from adfa.inference.manifest import verify_manifest, write_manifest
from adfa.inference.predictor import load_predictor
from vpr_night.extractors import Context, load_extractor
from vpr_night.faiss_index import IndexParams, build_index, save_index
from vpr_night.index_folder import open_method_index
from vpr_night.methods import method_conf
from vpr_night.store import compute_cached, load_descriptors

PATTERN = torch.full((64,), 1234.5)


def _flip_tensor_bytes(path):
    """Overwrite bytes of the tensor PATTERN inside the file, keeping its size."""
    data = bytearray(path.read_bytes())
    at = data.find(PATTERN.numpy().tobytes())
    assert at >= 0
    data[at:at + 4] = np.float32(-1.0).tobytes()
    path.write_bytes(bytes(data))


def test_a_checkpoint_with_overwritten_tensor_bytes_is_refused(tmp_path):
    path = tmp_path / "step.pt"
    save_checkpoint(path, "day-depth", {"net": {"w": PATTERN.clone()}, "optimizer": {"state": {0: {"step": 3}}}},
                    {"step": 3})
    state, meta = load_checkpoint(path, "day-depth")
    assert torch.equal(state["net"]["w"], PATTERN) and meta == {"step": 3}
    size = path.stat().st_size
    _flip_tensor_bytes(path)
    assert path.stat().st_size == size
    with pytest.raises(UserError, match="step.pt: damaged checkpoint"):
        load_checkpoint(path, "day-depth")


def test_a_checkpoint_of_a_version_without_digests_still_loads(tmp_path):
    torch.save({"kind": "day-depth", "meta_json": "{}", "state": {"w": PATTERN}}, tmp_path / "old.pt")
    assert torch.equal(load_checkpoint(tmp_path / "old.pt", "day-depth")[0]["w"], PATTERN)



def test_a_file_that_would_run_code_is_refused_without_advice_to_load_it_unsafely(tmp_path):
    torch.save({"state": {"w": PATTERN}, "hook": print}, tmp_path / "crafted.pt")   # a pickled function
    with pytest.raises(UserError, match="crafted.pt: not a readable checkpoint .not a file of tensors that loads "
                                        "without running code") as refused:
        load_checkpoint(tmp_path / "crafted.pt", "day-depth")
    assert "weights_only" not in str(refused.value)

@pytest.mark.parametrize("mmap", [False, True])
def test_a_descriptor_cache_with_overwritten_bytes_is_refused(tmp_path, mmap):
    descriptors = np.arange(24, dtype=np.float32).reshape(6, 4)
    compute_cached(tmp_path, {"model": {}}, 6, lambda start: iter([descriptors[start:]]), {}, log=lambda _: None)
    assert np.array_equal(load_descriptors(tmp_path, mmap=mmap)[0], descriptors)
    path = tmp_path / "descriptors.npy"
    data = bytearray(path.read_bytes())
    data[-4:] = np.float32(-1.0).tobytes()  # same size, same header: only the digest tells
    path.write_bytes(bytes(data))
    with pytest.raises(UserError, match="descriptors.npy: damaged descriptors .*sha256 recorded in descriptors.json"):
        load_descriptors(tmp_path, mmap=mmap)
    calls = []
    with pytest.raises(UserError, match="damaged descriptors"):  # the cache is not silently reused either
        compute_cached(tmp_path, {"model": {}}, 6, lambda start: calls.append(start) or iter([]), {},
                       log=lambda _: None)
    assert calls == []


def test_a_descriptor_cache_of_a_version_without_digests_still_loads(tmp_path):
    descriptors = np.ones((3, 2), dtype=np.float32)
    compute_cached(tmp_path, {"model": {}}, 3, lambda start: iter([descriptors[start:]]), {}, log=lambda _: None)
    info = read_json(tmp_path / "descriptors.json")
    del info["sha256"]
    write_json(tmp_path / "descriptors.json", info)
    assert np.array_equal(load_descriptors(tmp_path)[0], descriptors)

@pytest.fixture
def index_folder(tmp_path):
    folder, _, _ = write_index_folder(tmp_path / "index")
    assert open_method_index(folder)[0].ntotal == 12
    return folder


def test_an_index_without_its_frames_table_is_named(index_folder):
    (index_folder / "frames.csv").unlink()
    with pytest.raises(UserError, match="frames.csv: missing .index.json refers to it"):
        open_method_index(index_folder)


def test_an_index_whose_frames_table_is_not_numeric_is_named(index_folder):
    (index_folder / "frames.csv").write_text("timestamp,northing,easting\n1,2.0,0\n2,north,0\n")
    with pytest.raises(UserError, match="frames.csv: line 3: northing must be a finite number"):
        open_method_index(index_folder)


def test_a_damaged_index_file_is_named(index_folder):
    path = index_folder / "index.faiss"
    data = bytearray(path.read_bytes())
    data[-5] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(UserError, match="index.faiss: damaged"):
        open_method_index(index_folder)


def test_an_index_of_another_dimension_than_index_json_is_named(index_folder):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        other, _ = build_index(np.zeros((12, 8), dtype=np.float32), IndexParams())
    save_index(other, index_folder / "index.faiss")
    info = read_json(index_folder / "index.json")
    write_json(index_folder / "index.json", {**info, "index_sha256": file_sha256(index_folder / "index.faiss")})
    with pytest.raises(UserError, match="holds 8-dimensional vectors, but index.json says 16"):
        open_method_index(index_folder)



@pytest.mark.parametrize(("edit", "message"), [
    (lambda info: {**info, "format": 2}, "index.json: format 2, written by a newer vpr-night .this one reads format 1"),
    (lambda info: {**info, "format": "2b"}, "index.json: format '2b', written by a newer vpr-night"),
    (lambda info: {k: v for k, v in info.items() if k not in ("ivf", "rerank")}, "index.json: lacks ivf, rerank"),
    (lambda info: [info], "index.json: not a JSON object"),
])
def test_an_index_json_of_a_newer_format_or_lacking_fields_is_named(index_folder, edit, message):
    info = read_json(index_folder / "index.json")
    assert info["format"] == 1
    write_json(index_folder / "index.json", edit(info))
    with pytest.raises(UserError, match=f"{message}.*; (upgrade vpr-night, or )?rerun `vpr-night index`"):
        open_method_index(index_folder)


def test_a_descriptor_cache_of_a_newer_format_is_named_and_not_reused(index_folder):
    info = read_json(index_folder / "descriptors.json")
    write_json(index_folder / "descriptors.json", {**info, "format": 7})
    with pytest.raises(UserError, match="descriptors.json: format 7, written by a newer vpr-night"):
        load_descriptors(index_folder)
    write_json(index_folder / "descriptors.json", [info])   # not a record at all: the cache is made again
    calls = []
    compute_cached(index_folder, {"model": {}}, 12, lambda start: calls.append(start) or iter([np.ones((12, 2))]),
                   {}, log=lambda _: None)
    assert calls == [0] and load_descriptors(index_folder)[0].shape == (12, 2)


def test_shipped_weights_missing_a_file_are_named(tmp_path):
    from adfa.core.config import config_to_dict
    from adfa.train_day.config import PROFILES

    day = RunDir(tmp_path / "weights" / "md2-day")
    day.start("day-depth", {}, config_to_dict(PROFILES["tiny"]), 0, False, preprocessing=None, profile="tiny")
    save_checkpoint(day.checkpoint_path(3), "day-depth", {"day_encoder": {"w": PATTERN}}, {"step": 3})
    write_manifest(tmp_path / "weights", ["md2-day"], {"command": "test"})
    assert set(verify_manifest(tmp_path / "weights")["files"]) == {"md2-day/run.json",
                                                                   "md2-day/checkpoints/step-00000003.pt"}
    day.checkpoint_path(3).unlink()
    with pytest.raises(UserError, match="step-00000003.pt: listed in .*manifest.json but missing"):
        verify_manifest(tmp_path / "weights")
    with pytest.raises(UserError, match="step-00000003.pt: listed in .*manifest.json but missing"):
        load_predictor(day.path)  # a folder a manifest lists loads only as shipped (manifest.verify_weights)
    (tmp_path / "weights" / "manifest.json").unlink()
    with pytest.raises(UserError, match="md2-day: the day-depth run has no checkpoint"):
        load_predictor(day.path)


@pytest.fixture
def runs(tmp_path):
    for kind in ("day-depth", "night-encoder"):
        run = RunDir(tmp_path / kind)
        run.start(kind, {"day_model": str(tmp_path / "night-encoder")}, {}, 0, False, preprocessing=None,
                  profile="tiny")
    return tmp_path


@pytest.mark.parametrize(("method", "ctx", "message"), [
    ("md2-c5", {"day_model": "night-encoder"},
     "--day-model .*night-encoder: holds a 'night-encoder' run; a 'day-depth' run"),
    ("ours-c5-fn", {"night_model": "day-depth"},
     "--night-model .*day-depth: holds a 'day-depth' run; a 'night-encoder' run .adfa train-night. is needed"),
    ("ours-c5", {"night_model": "night-encoder"},   # its day_model points at a night run
     "the day model of --night-model .*: .*night-encoder: holds a 'night-encoder' run"),
])
def test_a_run_of_the_wrong_kind_is_refused_by_the_descriptor_methods(runs, method, ctx, message):
    with pytest.raises(UserError, match=message):
        load_extractor(method_conf(method), Context(**{k: runs / v for k, v in ctx.items()}))


@pytest.mark.parametrize("content", ["[]", '{"kind": "day-depth"}', '{"kind": "day-depth", "config": []}',
                                     '{"kind": 5, "config": {}}'])
def test_a_run_json_without_a_kind_and_config_is_named(tmp_path, content):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "run.json").write_text(content)
    RunDir(tmp_path / "run").log({"step": 1})  # a run that started (a run.json of one that did not is replaced)
    for use in (load_predictor,
                lambda run: RunDir(run).start("day-depth", {}, {}, 0, True, preprocessing=None, profile="tiny")):
        with pytest.raises(UserError, match="run.json: not a run record .a JSON object with the run's \"kind\""):
            use(tmp_path / "run")
