"""End to end on a rendered tiny night town: reader, depth export, simulated laser GT against rendered depth."""

import numpy as np
import pytest

from adfa.data import Traverse, read_split
from adfa.data.bad_input import Problems
from adfa.data.ground_truth import export_gt
from adfa.data.timestamps import read_timestamps


@pytest.fixture(scope="module")
def town(tmp_path_factory):
    from adfa.town import load_scene, make_town
    from adfa.town.lidar import simulate_traverse

    out = make_town(tmp_path_factory.mktemp("town") / "tiny", profile="tiny", seed=0, progress=False)
    folder = out / "night-train"
    stamps, chunks = read_timestamps(folder / "stereo.timestamps", Problems(False))
    simulate_traverse(load_scene(out, "night-train"), folder, stamps, chunks, progress=False)
    return out


def test_town_traverse_reads(town):
    trav = Traverse(town / "night-test")
    assert trav.skipped == [] and len(trav) == 24
    assert trav.load_image(0).shape == (64, 128, 3)
    assert np.allclose(trav.intrinsics(), trav.info["K"])
    # INS (about 1 m of GPS bias) and VO agree on the motion between frames to centimetres.
    ins, vo = trav.poses("ins"), trav.poses("vo")
    step_ins = np.linalg.norm(np.diff(ins[:, :3, 3], axis=0), axis=1)
    step_vo = np.linalg.norm(np.diff(vo[:, :3, 3], axis=0), axis=1)
    assert np.allclose(step_ins, step_vo, atol=0.03) and step_vo.max() > 0.3
    split = read_split(town / "splits" / "night-test.txt")
    assert set(split) <= set(trav.timestamps)


def test_depth_export_of_the_town_split(town, tmp_path):
    trav = Traverse(town / "night-test")
    split = read_split(town / "splits" / "night-test.txt")
    export_gt(trav, tmp_path / "gt.npz", stamps=split, progress=False)
    data = np.load(tmp_path / "gt.npz", allow_pickle=False)
    assert data["depth"].shape == (len(split), 64, 128) and list(data["timestamps"]) == list(split)
    assert np.array_equal(data["depth"][0], trav.depth(int(trav.index([split[0]])[0])))


def _static_pixels(town, trav, frames, depth):
    """Pixels where no oncoming car is in front of the rendered surface (the check is on static scenes)."""
    from adfa.town import geometry as geo
    from adfa.town import load_scene

    scene = load_scene(town, trav.name)
    h, w = depth.shape[1:]
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    rays = np.linalg.solve(trav.intrinsics(), np.stack([u.ravel(), v.ravel(), np.ones(h * w)]))
    static = np.ones(depth.shape, dtype=bool)
    for j, i in enumerate(frames):
        pose = scene.camera_pose(trav.timestamps[i])
        dirs = (pose[:3, :3] @ rays).T
        moving = geo.Geometry(scene.moving_solids(int(trav.timestamps[i])))
        dist = moving.raycast(np.repeat(pose[None, :3, 3], h * w, 0), dirs / np.linalg.norm(dirs, axis=1)[:, None])
        z = (dist / np.linalg.norm(rays, axis=0)).reshape(h, w)
        static[j] = ~(np.isfinite(z) & (z <= depth[j] * 1.01 + 0.05))
    return static


def test_laser_gt_agrees_with_rendered_depth(town, tmp_path):
    """At the tiny profile's 64x128 the far road spans several per cent of depth per pixel, so the share within
    2% is lower than at the demo size (docs: 128x256 numbers); thin poles and lamps leak the background, as
    RobotCar's laser GT does."""
    trav = Traverse(town / "night-train")
    frames = np.arange(len(trav) // 2)  # frames with at least half the drive ahead for the laser to sweep
    depth = np.stack([trav.depth(i) for i in frames])
    static = _static_pixels(town, trav, frames, depth)
    shares = {}
    for poses in ("vo", "ins"):
        summary = export_gt(trav, tmp_path / f"{poses}.npz", stamps=trav.timestamps[frames], source="lidar",
                            poses=poses, pixel_rule="centre", progress=False)
        gt = np.load(tmp_path / f"{poses}.npz")["depth"]
        covered = (gt > 0) & (depth > 0) & static
        rel = np.abs(gt[covered] - depth[covered]) / depth[covered]
        shares[poses] = (rel < 0.02).mean(), (rel < 0.05).mean(), summary["coverage_mean"]
    for within2, within5, coverage in shares.values():
        assert within2 >= 0.8 and within5 >= 0.9 and 0.2 <= coverage <= 0.9
    assert abs(shares["vo"][0] - shares["ins"][0]) < 0.02  # the GPS bias cancels over the +-10 s window


def test_make_town_lidar_flag_calls_add_lidar(town, monkeypatch):
    import adfa.town.lidar
    from adfa.cli import main

    calls = []
    monkeypatch.setattr(adfa.town.lidar, "add_lidar", lambda out, progress=True: calls.append(out))
    assert main(["make-town", "--profile", "tiny", "--out", str(town), "--lidar"]) == 0
    assert calls == [town]
