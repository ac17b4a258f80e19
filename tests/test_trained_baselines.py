"""Baselines trained for their own task (issue 13): Obj-C5 on object crops, Sem-C5 on semantic maps, NetVLAD
with positives across day traverses; each logs a held-out score and writes weights that --weights loads."""

import argparse

import numpy as np
import pytest
import torch

from adfa.core.errors import UserError
from adfa.core.runs import RunDir
from adfa.town.classes import SEMANTIC_CLASSES
from baselines.vpr.netvlad_train import NetVLADTrainConfig
from baselines.vpr.obj_c5 import resnet50_encoder
from baselines.vpr.obj_c5_train import OBJECT_CLASSES, Crops, ObjectCropsConfig, balanced_batch, frame_crops
from baselines.vpr.refinenet import resnet101_encoder
from baselines.vpr.sem_c5_train import NUM_CLASSES, Segmenter
from baselines.vpr.triplets import mine_triplets
from vpr_night.commands import train_baseline

pytestmark = pytest.mark.usefixtures("one_thread")


def parse(*argv):
    parser = argparse.ArgumentParser()
    train_baseline.configure(parser)
    return parser.parse_args([str(a) for a in argv])


def test_frame_crops_cut_each_large_region_with_its_class():
    labels = np.full((40, 80), SEMANTIC_CLASSES["road"], np.uint8)
    labels[5:25, 10:30] = SEMANTIC_CLASSES["car"]        # 400 px
    labels[30:32, 60:62] = SEMANTIC_CLASSES["pole"]      # 4 px: too small
    labels[2:12, 50:70] = SEMANTIC_CLASSES["building"]   # 200 px
    image = np.zeros((40, 80, 3), np.uint8)
    image[labels == SEMANTIC_CLASSES["car"]] = 200
    crops = frame_crops(image, labels, ObjectCropsConfig(crop_size=16, min_area=48))
    assert [OBJECT_CLASSES[c] for _, c in crops] == ["car", "building"]  # largest first, no road, no pole
    car = crops[0][0]
    assert car.shape == (16, 16, 3) and car[4:12, 4:12].mean() > 150  # the car fills the crop's centre


def test_balanced_batches_draw_classes_uniformly_and_repeat_per_step():
    labels = np.array([0] * 90 + [1] * 9 + [2])
    crops = Crops(np.random.default_rng(0).integers(0, 255, (100, 8, 8, 3), dtype=np.uint8), labels)
    drawn = np.concatenate([balanced_batch(crops, step, 30, 0)[1].numpy() for step in range(20)])
    assert all(150 < (drawn == c).sum() < 250 for c in range(3))  # 600 draws, a third each
    a, b = balanced_batch(crops, 7, 8, 0), balanced_batch(crops, 7, 8, 0)
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])
    assert not torch.equal(balanced_batch(crops, 8, 8, 0)[0], a[0])


def test_segmenter_predicts_every_class_at_the_input_size():
    logits = Segmenter(width=8)(torch.rand(2, 3, 64, 96))
    assert logits.shape == (2, NUM_CLASSES, 64, 96)


def test_netvlad_positives_come_from_the_other_traverse():
    positions = np.array([[0.0, 0], [1, 0], [0.5, 0], [100, 0], [200, 0], [300, 0]])
    groups = np.array([0, 0, 1, 1, 1, 0])
    vlads = np.eye(6, dtype=np.float32)  # every pair equally far: all negatives violate the margin
    cfg = NetVLADTrainConfig(n_neg=2, neg_pool=10, margin=10.0)
    triplets = mine_triplets(positions, vlads, cfg, np.random.default_rng(0), groups)
    assert {q: p for q, p, _ in triplets} == {0: 2, 1: 2, 2: 0}  # 2's two positives tie: the first wins
    assert all(groups[q] != groups[p] for q, p, _ in triplets)
    alone = mine_triplets(positions, vlads, cfg, np.random.default_rng(0))  # one traverse: any other frame
    assert {q for q, _, _ in alone} == {0, 1, 2}


@pytest.mark.parametrize("method, load, metric", [("obj-c5", resnet50_encoder, "val_class_accuracy"),
                                                  ("sem-c5", resnet101_encoder, "val_miou")])
def test_trained_weights_load_with_weights_flag(tiny_town, tmp_path, capsys, method, load, metric):
    out = tmp_path / method
    argv = ("--method", method, "--traverse", tiny_town / "day-train", tiny_town / "day-train-2",
            "--val-traverse", tiny_town / "day-test", "--profile", "tiny", "--out", out)
    train_baseline.run(parse(*argv))
    path = out / "encoder.pth"
    assert f"--weights {method}={path}" in capsys.readouterr().out
    val = [r for r in RunDir(out).read_log() if metric in r]
    assert [r["step"] for r in val] == [0, 2, 3] and all(0 <= r[metric] <= 1 for r in val)
    trained, source = load(path)
    assert source.endswith("encoder.pth")
    torch.manual_seed(0)
    untrained, _ = load(None)
    assert any(not torch.equal(v, untrained.state_dict()[k]) for k, v in trained.state_dict().items())
    before = path.stat().st_mtime_ns
    with pytest.raises(UserError, match="already holds a run; pass --resume"):
        train_baseline.run(parse(*argv))
    train_baseline.run(parse(*argv, "--resume"))  # finished: reused, not retrained
    assert path.stat().st_mtime_ns == before


def test_netvlad_logs_held_out_recall(tiny_town, tmp_path):
    out = tmp_path / "nv"
    train_baseline.run(parse("--method", "nv", "--traverse", tiny_town / "day-train", tiny_town / "day-train-2",
                             "--val-traverse", tiny_town / "day-test", "--val-database", tiny_town / "day-ref",
                             "--profile", "tiny", "--out", out))
    val = [r for r in RunDir(out).read_log() if "val_r1" in r]
    assert [r["epoch"] for r in val] == [0, 1] and all(0 <= r["val_r1"] <= 1 for r in val)
    assert (out / "netvlad_wpca.pth.tar").exists()


def test_mining_distances_are_the_squared_euclidean_ones_in_blocks(monkeypatch):
    import baselines.vpr.triplets as nt

    rng = np.random.default_rng(3)
    vlads = rng.normal(size=(50, 16)).astype(np.float32)
    brute = ((vlads[:7, None] - vlads[None]) ** 2).sum(-1)
    assert np.allclose(nt.squared_distances(vlads[:7], vlads), brute, atol=1e-4)
    positions = np.stack([np.arange(50.0) * 3, np.zeros(50)], 1)
    cfg = NetVLADTrainConfig(n_neg=2, neg_pool=10)
    whole = mine_triplets(positions, vlads, cfg, np.random.default_rng(0))
    monkeypatch.setattr(nt, "MINING_BLOCK", 3)  # many blocks: the same triplets
    blocked = mine_triplets(positions, vlads, cfg, np.random.default_rng(0))
    assert whole and [(q, p, n.tolist()) for q, p, n in whole] == [(q, p, n.tolist()) for q, p, n in blocked]
