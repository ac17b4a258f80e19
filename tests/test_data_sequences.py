"""Training sequences, augmentation, splits and GPS sampling."""

import colorsys

import numpy as np
import pytest
import torch
from data_fixtures import Path2D, frame_colour, write_traverse

from adfa.core.errors import UserError
from adfa.data import (
    ImageDataset,
    Traverse,
    TripletDataset,
    read_split,
    resolve_traverse,
    sample_by_distance,
    write_split,
)
from adfa.data.augment import ColorJitter, adjust_contrast, adjust_hue, adjust_saturation, grey

pytestmark = pytest.mark.usefixtures("one_thread")


def test_split_roundtrip_and_junk(tmp_path):
    path = tmp_path / "split.txt"
    write_split(path, np.array([1418757354774717, 1418757456636016]))
    assert path.read_text() == "1418757354774717\n1418757456636016\n"
    stamps = read_split(path)
    assert stamps.dtype == np.int64 and list(stamps) == [1418757354774717, 1418757456636016]
    path.write_text("1418757354774717\n\n1418757354774718 \n14187573547x\n")
    with pytest.raises(UserError, match=r"split.txt: line 4: expected one timestamp in microseconds, got '1418757"):
        read_split(path)
    path.write_text("5\n6\n5\n")
    with pytest.raises(UserError, match="line 3: timestamp 5 repeats line 1"):
        read_split(path)
    path.write_text("\n")
    with pytest.raises(UserError, match="holds no timestamps"):
        read_split(path)
    with pytest.raises(UserError, match="split file not found"):
        read_split(tmp_path / "none.txt")


def test_sample_by_distance():
    # 1 m steps, then a stop with 0.3 m jitter, then 1 m steps again.
    moving = np.stack([np.arange(10.0), np.zeros(10)], axis=1)
    jitter = np.array([[9.0 + 0.3 * (i % 2), 0.0] for i in range(20)])
    later = np.stack([np.arange(10.0, 16.0), np.zeros(6)], axis=1)
    positions = np.concatenate([moving, jitter, later])
    kept = sample_by_distance(positions, spacing_m=2.0)
    assert list(kept) == [0, 2, 4, 6, 8, 30, 32, 34]  # the stop adds nothing
    steps = np.linalg.norm(np.diff(positions[kept], axis=0), axis=1)
    assert np.all(steps >= 2.0)
    assert list(sample_by_distance(positions, 2.0, first_n=5)) == [0, 2, 4]
    positions[2] = np.nan
    assert list(sample_by_distance(positions, 2.0, first_n=6)) == [0, 3, 5]


def test_triplets_drop_static_frames(tmp_path):
    # 8 m/s at 10 Hz (0.8 m per frame), standing still from 0.55 s to 1.25 s.
    folder, stamps, _, _ = write_traverse(tmp_path / "t", n=20, path=Path2D(speed=8.0, stop=(0.55, 1.25)))
    data = TripletDataset([folder], size=(12, 16), augment=False)
    centres = [data.traverses[0].timestamps[i] for _, i in data.samples]
    moving = [s for i, s in enumerate(stamps[1:-1], start=1) if not 6 <= i <= 12]
    assert centres == moving and data.dropped_static == 20 - 2 - len(moving)
    loose = TripletDataset([folder], size=(12, 16), augment=False, static_threshold_m=0.0)
    assert len(loose) == 18
    split = TripletDataset([folder], size=(12, 16), augment=False, timestamps=stamps[14:17])
    assert [i for _, i in split.samples] == [14, 15, 16]


def test_triplet_sample_layout(tmp_path):
    folder, stamps, _, _ = write_traverse(tmp_path / "t", n=6, size=(24, 32))
    data = TripletDataset(folder, size=(12, 16), augment=False)
    sample = data[0]  # centre frame 1
    assert set(sample) == {"color", "color_aug", "K", "inv_K", "timestamp"}
    assert sample["color"].shape == (3, 3, 12, 16) and sample["color"].dtype == torch.float32
    for slot, frame in enumerate((1, 0, 2)):  # frame ids (0, -1, 1)
        assert torch.allclose(sample["color"][slot, :, -1, -1], torch.tensor(frame_colour(frame) / 255.0).float())
    assert int(sample["timestamp"]) == stamps[1] and sample["timestamp"].dtype == torch.int64
    k = Traverse(folder).intrinsics((12, 16))
    assert torch.allclose(sample["K"][:3, :3], torch.tensor(k).float())
    assert torch.allclose(sample["K"] @ sample["inv_K"], torch.eye(4), atol=1e-5)
    assert torch.equal(sample["color_aug"], sample["color"])
    wide = TripletDataset(folder, size=(12, 16), frame_ids=(0, -2, 2), augment=False)
    assert [i for _, i in wide.samples] == [2, 3]


def test_augmentation_flips_with_cx_and_jitters_all_frames_alike(tmp_path):
    folder, _, _, _ = write_traverse(tmp_path / "t", n=4, size=(24, 32))
    data = TripletDataset(folder, size=(12, 16), augment=True)
    plain = TripletDataset(folder, size=(12, 16), augment=False)[0]
    torch.manual_seed(0)
    flips = jitters = 0
    for _ in range(40):
        sample = data[0]
        flipped = not torch.equal(sample["color"], plain["color"])
        if flipped:
            flips += 1
            assert torch.equal(sample["color"], plain["color"].flip(-1))
            assert sample["K"][0, 2] == pytest.approx(16 - 1 - float(plain["K"][0, 2]))
        else:
            assert torch.equal(sample["K"], plain["K"])
        if not torch.equal(sample["color_aug"], sample["color"]):
            jitters += 1
    assert 10 <= flips <= 30 and 10 <= jitters <= 30  # each with probability 0.5


def test_color_jitter_is_one_draw_for_every_frame():
    torch.manual_seed(1)
    frames = torch.rand(3, 3, 8, 8)
    jitter = ColorJitter()
    together = jitter(frames)
    apart = torch.stack([jitter(f) for f in frames])
    assert torch.allclose(together, apart, atol=1e-6)
    assert 0.8 <= jitter.factors[0] <= 1.2 and -0.1 <= jitter.factors[3] <= 0.1
    assert sorted(jitter.order) == [0, 1, 2, 3]


def test_colour_adjustments_match_their_definitions():
    torch.manual_seed(2)
    image = torch.rand(3, 5, 7)
    for shift in (0.07, -0.1, 0.5):
        out = adjust_hue(image, shift)
        for y, x in ((0, 0), (2, 3), (4, 6)):
            h, s, v = colorsys.rgb_to_hsv(*image[:, y, x].tolist())
            expected = colorsys.hsv_to_rgb((h + shift) % 1.0, s, v)
            assert np.allclose(out[:, y, x].numpy(), expected, atol=1e-5)
    assert torch.allclose(adjust_hue(image, 0.0), image, atol=1e-6)
    red = torch.zeros(3, 1, 1)
    red[0] = 1.0
    assert torch.allclose(adjust_hue(red, 1 / 3).flatten(), torch.tensor([0.0, 1.0, 0.0]), atol=1e-6)
    assert torch.allclose(adjust_saturation(image, 0.0), grey(image).expand(3, -1, -1))
    mean = grey(image).mean()
    assert torch.allclose(adjust_contrast(image, 0.0), mean.expand(3, 5, 7))


def test_image_dataset(tmp_path):
    folder, stamps, _, _ = write_traverse(tmp_path / "t", n=5, size=(24, 32))
    other, _, _, _ = write_traverse(tmp_path / "u", n=3, size=(24, 32))
    data = ImageDataset([folder, other], size=(12, 16))
    assert len(data) == 8
    item = data[2]
    assert set(item) == {"color", "timestamp"} and item["color"].shape == (3, 12, 16)
    assert int(item["timestamp"]) == stamps[2]
    assert len(ImageDataset(folder, (12, 16), timestamps=stamps[:2])) == 2


def test_resolve_traverse(tmp_path, monkeypatch):
    folder, _, _, _ = write_traverse(tmp_path / "t", n=2)
    assert resolve_traverse(folder) == folder
    with pytest.raises(UserError, match="no such traverse folder, and not a night-town traverse"):
        resolve_traverse(tmp_path / "missing")
    monkeypatch.setenv("VPR_NIGHT_DATA", str(tmp_path / "data"))
    town = tmp_path / "data" / "town-tiny"
    write_traverse(town / "night-test", n=2)
    write_traverse(town / "night-query", n=2)
    assert resolve_traverse("night-test", profile="tiny") == town / "night-test"
    assert resolve_traverse("night", profile="tiny") == town / "night-query"   # the VPR alias


@pytest.mark.parametrize("source", ["vo", "ins"])
def test_known_poses_follow_the_traverse_and_mirror_with_the_flip(tmp_path, source):
    # 8 m/s at 10 Hz, turning left at 0.04 rad/s: 0.8 m forward and -0.004 rad of yaw per frame
    folder, stamps, _, _ = write_traverse(tmp_path / "t", n=6, size=(24, 32))
    plain = TripletDataset(folder, size=(12, 16), augment=False, pose_source=source)
    sample = plain[1]
    to_prev, to_next = sample["poses"].double().numpy()
    assert sample["poses"].shape == (2, 4, 4) and sample["poses"].dtype == torch.float32
    np.testing.assert_allclose(to_next[:3, 3], [0.0, 0.0, -0.8], atol=0.02)  # points come closer
    np.testing.assert_allclose(to_prev[:3, 3], [0.0, 0.0, 0.8], atol=0.02)
    assert to_next[0, 2] == pytest.approx(np.sin(0.004), abs=1e-4)  # after the left turn, ahead lies to the right
    flipping = TripletDataset(folder, size=(12, 16), augment=True, pose_source=source)
    mirror = np.diag([-1.0, 1, 1, 1])
    torch.manual_seed(0)
    seen = set()
    for _ in range(12):
        s = flipping[1]
        flipped = not torch.equal(s["color"], sample["color"])
        seen.add(flipped)
        want = mirror @ sample["poses"].double().numpy() @ mirror if flipped else sample["poses"].numpy()
        np.testing.assert_allclose(s["poses"].numpy(), want, atol=1e-6)
    assert seen == {True, False}
    assert "poses" not in TripletDataset(folder, size=(12, 16), augment=False)[1]
