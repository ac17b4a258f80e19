"""Descriptor methods: the registry, cached extraction, and NetVLAD trained the NetVLAD way."""

import dataclasses
import json

import numpy as np
import pytest
import torch
from vpr_fixtures import synthetic_frames

from adfa.core.errors import UserError
from adfa.core.runs import RunDir
from baselines.vpr.netvlad import load_patchnetvlad
from baselines.vpr.netvlad_train import PROFILES, train_netvlad
from baselines.vpr.triplets import mine_triplets, triplet_loss
from vpr_night.describe import describe_frames
from vpr_night.extractors import Context, load_extractor
from vpr_night.methods import confs, method_conf

pytestmark = pytest.mark.usefixtures("one_thread")


def test_registry_names_every_paper_method():
    assert {"ours-c5", "ours-c5-fn", "md2-c5", "nv", "nv-c5", "obj-c5", "sem-c5"} <= set(confs)
    assert method_conf("md2-c5")["night"] == "day" and method_conf("ours-c5")["night"] == "night"
    with pytest.raises(UserError, match="unknown method 'sift'.*ours-c5"):
        method_conf("sift")


def test_obj_c5_descriptors_are_cached_and_reproducible(tmp_path):
    frames = synthetic_frames(5)
    ctx = Context(size=(64, 64))
    extractor = load_extractor(method_conf("obj-c5"), ctx)
    assert extractor.weights.startswith("random init (seed 0)")
    logs = []
    descs, meta = describe_frames(frames, extractor, "day", tmp_path / "obj", (64, 64), 2, log=logs.append)
    assert descs.shape == (5, 2048 * 2 * 2) and np.allclose(np.linalg.norm(descs, axis=1), 1, atol=1e-5)
    assert meta["weights"] == extractor.weights and meta["domain"] == "day"
    again = load_extractor(method_conf("obj-c5"), ctx)              # same seeded random network -> cache hit
    mtime = (tmp_path / "obj" / "descriptors.npy").stat().st_mtime_ns
    descs2, _ = describe_frames(frames, again, "day", tmp_path / "obj", (64, 64), 2, log=logs.append)
    assert (tmp_path / "obj" / "descriptors.npy").stat().st_mtime_ns == mtime and np.array_equal(descs, descs2)
    _, meta = describe_frames(frames, again, "day", tmp_path / "obj", (64, 96), 2, dtype="float16", log=logs.append)
    assert "stale (preprocessing changed)" in logs[-1] and meta["dtype"] == "float16"
    assert (tmp_path / "obj" / "frames.csv").read_text().splitlines()[0] == "timestamp,northing,easting"


def test_mining_respects_gps_radii():
    positions = np.stack([np.arange(0, 100, 2.0), np.zeros(50)], axis=1)
    rng = np.random.default_rng(0)
    vlads = rng.normal(size=(50, 16))
    vlads /= np.linalg.norm(vlads, axis=1, keepdims=True)
    cfg = PROFILES["tiny"]
    triplets = mine_triplets(positions, vlads, cfg, rng)
    assert len(triplets) > 40
    for q, p, negs in triplets:
        assert p != q and abs(positions[p, 0] - positions[q, 0]) <= 10
        assert len(negs) == cfg.n_neg and (np.abs(positions[negs, 0] - positions[q, 0]) > 25).all()


def test_triplet_loss_is_zero_beyond_the_margin():
    q, p = torch.zeros(1, 4), torch.tensor([[0.1, 0, 0, 0]])
    far, near = torch.tensor([[[1.0, 0, 0, 0]]]), torch.tensor([[[0.2, 0, 0, 0]]])
    assert triplet_loss(q, p, far, margin=0.1).item() == 0
    assert triplet_loss(q, p, near, margin=0.1).item() == pytest.approx(0.01 + 0.1 - 0.04)


def test_netvlad_trains_on_a_day_traverse_resumes_and_saves_a_patchnetvlad_checkpoint(tmp_path, monkeypatch):
    frames = synthetic_frames(24, spacing_m=3.0)
    cfg = dataclasses.replace(PROFILES["tiny"], epochs=2)
    real_save = RunDir.save

    def save_then_stop(self, step, state, keep, meta=None):
        real_save(self, step, state, keep, meta)
        if step == 1:
            raise KeyboardInterrupt

    monkeypatch.setattr(RunDir, "save", save_then_stop)
    logs = []
    with pytest.raises(KeyboardInterrupt):
        train_netvlad(frames, tmp_path / "netvlad-train", (32, 64), cfg, "tiny", log=logs.append)
    assert any("k-means" in m for m in logs)
    monkeypatch.setattr(RunDir, "save", real_save)
    with pytest.raises(UserError, match="pass --resume"):
        train_netvlad(frames, tmp_path / "netvlad-train", (32, 64), cfg, "tiny", log=logs.append)
    path = train_netvlad(frames, tmp_path / "netvlad-train", (32, 64), cfg, "tiny", log=logs.append, resume=True)
    assert path.name == "netvlad_wpca.pth.tar" and "netvlad: resuming after epoch 1" in " ".join(logs)
    model = load_patchnetvlad(path)
    assert model.pool.centroids.shape == (8, 512)
    assert model.WPCA[0].out_channels == 23                     # rank of 24 training VLADs
    epochs = [json.loads(line)["epoch"] for line in (tmp_path / "netvlad-train" / "log.jsonl").open()]
    assert epochs == [1, 2]
    logs.clear()
    assert train_netvlad(frames, tmp_path / "netvlad-train", (32, 64), cfg, "tiny", log=logs.append,
                         resume=True) == path
    assert logs == []                                            # reused, not retrained
    monkeypatch.setitem(PROFILES, "tiny", cfg)
    ctx = Context(size=(32, 64), workdir=tmp_path, profile="tiny", train_frames=lambda: [frames])
    nv = load_extractor(method_conf("nv"), ctx)
    assert nv.weights == "trained here on memory:street for 34 samples"   # the training tuples of 2 epochs
    images = torch.from_numpy(next(frames.batches((32, 64), 3)))
    assert nv(images, "night").shape == (3, 23)
    assert load_extractor(method_conf("nv-c5"), ctx)(images, "day").shape == (3, 512 * 2 * 4)
