"""Prediction: batching and order, traverse timestamps, the per-image outputs, resume, colour map."""

import argparse
import json

import cv2
import numpy as np
import pytest
import torch
from depth_fixtures import write_image_traverse

import adfa.inference.predict as p
from adfa.commands import predict as predict_cmd
from adfa.core.errors import UserError


class FakePredictor:
    """Stands in for adfa.inference.predictor's predictor: depth = 1 + 9 * mean brightness, at input_size."""

    input_size = (4, 8)

    def __init__(self):
        self.batches = []

    def predict_depth(self, images):
        assert images.dtype == torch.float32 and images.shape[1:] == (3, *self.input_size)
        assert 0.0 <= float(images.min()) and float(images.max()) <= 1.0
        self.batches.append(len(images))
        return 1 + 9 * images.mean(dim=1, keepdim=True)


@pytest.fixture
def grey_traverse(tmp_path):
    """Frames 100, 200, 300 of 8 x 16 pixels, flat grey of value 50 * i for frame i."""
    return write_image_traverse(tmp_path / "night-test", {
        100 * (i + 1): np.full((8, 16, 3), 50 * i, dtype=np.uint8) for i in range(3)})


def expected_depth(i):
    return 1 + 9 * (50 * i / 255)


def test_predict_traverse_follows_the_timestamps_order_in_batches(grey_traverse):
    predictor = FakePredictor()
    depths = p.predict_traverse(predictor, grey_traverse, timestamps=[300, 100], batch_size=1, progress=False)
    assert depths.shape == (2, 4, 8) and depths.dtype == np.float32
    np.testing.assert_allclose(depths[:, 0, 0], [expected_depth(2), expected_depth(0)], rtol=1e-6)
    everything = p.predict_traverse(predictor, grey_traverse, batch_size=2, progress=False)
    np.testing.assert_allclose(everything[:, 0, 0], [expected_depth(i) for i in range(3)], rtol=1e-6)
    assert predictor.batches == [1, 1, 2, 1]
    with pytest.raises(UserError, match="night-test: timestamp 150 is not a frame"):
        p.predict_traverse(predictor, grey_traverse, timestamps=[100, 150], progress=False)
    with pytest.raises(UserError, match="batch-size"):
        p.predict_traverse(predictor, grey_traverse, batch_size=0, progress=False)


def test_images_to_batch_is_channels_first_in_unit_range():
    image = np.zeros((2, 3, 3), np.uint8)
    image[..., 0] = 255  # red
    image[1, 2, 2] = 51
    batch = p.images_to_batch([image, np.full((2, 3, 3), 255, np.uint8)])
    assert batch.shape == (2, 3, 2, 3) and batch.dtype == torch.float32
    assert batch[0, 0].min() == 1.0 and batch[0, 1].max() == 0.0 and batch[0, 2, 1, 2] == pytest.approx(0.2)
    assert batch[1].min() == 1.0
    with pytest.raises(UserError, match="H x W x 3 uint8"):
        p.images_to_batch([np.zeros((2, 3), np.uint8)])
    with pytest.raises(UserError, match="float32"):
        p.images_to_batch([np.zeros((2, 3, 3), np.float32)])


def test_colour_map_shows_near_as_bright():
    depth = np.array([[1.0, 2.0, 10.0, np.nan]], dtype=np.float32)
    rgb = p.colorize_depth(depth)
    assert rgb.shape == (1, 4, 3) and rgb.dtype == np.uint8
    brightness = rgb.astype(int).sum(axis=2)[0]
    assert brightness[0] > brightness[1] > brightness[2]
    assert brightness[3] == brightness[2]  # invalid pixels drawn as the farthest


def _args(**values):
    defaults = dict(batch_size=2, device="cpu", profile=None, overwrite=False, images=None, gps=None, traverse=None,
                    wait=False, skip_bad=False, resize_odd_frames=False, camera_models=None)
    return argparse.Namespace(**{**defaults, **values})


def test_predict_command_writes_depth_and_png_per_image_and_resumes(tmp_path, monkeypatch, capsys):
    predictor = FakePredictor()
    monkeypatch.setattr(p, "load_model", lambda run, device: predictor)
    images = tmp_path / "images"
    images.mkdir()
    cv2.imwrite(str(images / "a.png"), np.full((8, 16, 3), 255, np.uint8))  # white: depth 10
    cv2.imwrite(str(images / "b.jpg"), np.zeros((6, 10, 3), np.uint8))  # black: depth 1
    (images / "notes.txt").write_text("not an image")
    out = tmp_path / "out"
    predict_cmd.run(_args(model=str(tmp_path / "run"), images=str(images), out=str(out)))
    a, b = np.load(out / "a.npy"), np.load(out / "b.npy")
    assert a.shape == (8, 16) and b.shape == (6, 10) and a.dtype == np.float32  # each image's own size
    np.testing.assert_allclose(a, 10.0, rtol=1e-5)
    np.testing.assert_allclose(b, 1.0, rtol=1e-5)
    assert cv2.imread(str(out / "a.png")).shape == (8, 16, 3)
    manifest = json.loads((out / "predict.json").read_text())
    assert manifest["source"] == "../images" and manifest["model"] == "../run"   # relative to --out
    assert manifest["input_size"] == [4, 8]
    assert "2 images predicted, 0 already" in capsys.readouterr().out

    (out / "b.png").unlink()  # as if stopped before b was finished
    a_file = (out / "a.npy").stat().st_ino
    predict_cmd.run(_args(model=str(tmp_path / "run"), images=str(images), out=str(out)))
    assert "1 images predicted, 1 already" in capsys.readouterr().out
    assert predictor.batches[-1] == 2 and (out / "a.npy").stat().st_ino == a_file  # b in a's batch, a kept
    with pytest.raises(UserError, match="holds predictions of another model"):
        predict_cmd.run(_args(model=str(tmp_path / "other"), images=str(images), out=str(out)))
    predict_cmd.run(_args(model=str(tmp_path / "other"), images=str(images), out=str(out), overwrite=True))
    assert "2 images predicted" in capsys.readouterr().out


def test_predict_command_on_a_traverse_names_files_by_timestamp(tmp_path, monkeypatch, grey_traverse):
    monkeypatch.setattr(p, "load_model", lambda run, device: FakePredictor())
    out = tmp_path / "out"
    predict_cmd.run(_args(model="run", traverse=str(grey_traverse.path), out=str(out), profile="tiny"))
    assert sorted(f.name for f in out.glob("*.npy")) == ["100.npy", "200.npy", "300.npy"]
    depth = np.load(out / "300.npy")
    assert depth.shape == (8, 16)  # the traverse's image size, not the network's
    np.testing.assert_allclose(depth, expected_depth(2), rtol=1e-5)



def test_predict_on_a_traverse_skips_an_undecodable_image_with_skip_bad(tmp_path, monkeypatch, grey_traverse, capsys):
    monkeypatch.setattr(p, "load_model", lambda run, device: FakePredictor())
    corrupt = grey_traverse.path / "stereo" / "left" / "200.png"
    data = bytearray(corrupt.read_bytes())
    data[40:60] = b"\x00" * 20  # signature and IEND intact: only decoding finds it
    corrupt.write_bytes(bytes(data))
    out = tmp_path / "out"
    with pytest.raises(UserError, match="200.png: corrupt PNG .could not be decoded. .pass --skip-bad"):
        predict_cmd.run(_args(model="run", traverse=str(grey_traverse.path), out=str(out), profile="tiny"))
    predict_cmd.run(_args(model="run", traverse=str(grey_traverse.path), out=str(out), profile="tiny", skip_bad=True))
    assert sorted(f.name for f in out.glob("*.npy")) == ["100.npy", "300.npy"]
    assert capsys.readouterr().out.rstrip().endswith("skipped 1 frame: 1 undecodable PNG")

def test_predict_refuses_bad_folders(tmp_path, monkeypatch):
    monkeypatch.setattr(p, "load_model", lambda run, device: FakePredictor())
    with pytest.raises(UserError, match="no images"):
        predict_cmd.run(_args(model="run", images=str(tmp_path), out=str(tmp_path / "o")))
    (tmp_path / "notes.txt").write_text("a file")
    with pytest.raises(UserError, match="notes.txt: not a folder"):
        predict_cmd.run(_args(model="run", images=str(tmp_path / "notes.txt"), out=str(tmp_path / "o")))
    (tmp_path / "notes.txt").unlink()
    (tmp_path / "x.png").write_bytes(b"garbage")
    with pytest.raises(UserError, match="x.png: not a readable image"):
        predict_cmd.run(_args(model="run", images=str(tmp_path), out=str(tmp_path / "o")))
    (tmp_path / "x.png").unlink()
    cv2.imwrite(str(tmp_path / "x.png"), np.zeros((4, 4, 3), np.uint8))
    cv2.imwrite(str(tmp_path / "x.jpg"), np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(UserError, match="same output name: x"):
        predict_cmd.run(_args(model="run", images=str(tmp_path), out=str(tmp_path / "o")))
