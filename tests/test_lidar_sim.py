"""The simulated LMS-151 front laser: beams, timing, file format, geometry, resume and add_lidar."""

import numpy as np
import pytest
from data_fixtures import T0, BoxScene, Path2D, write_traverse

from adfa.core.errors import UserError
from adfa.data.bad_input import Problems
from adfa.data.laser import read_scan
from adfa.data.timestamps import read_timestamps
from adfa.geometry.robotcar_se3 import LMS_FRONT_EXTRINSICS, build_se3_transform
from adfa.town import lidar


def test_beam_layout_and_scan_times():
    assert len(lidar.BEAM_ANGLES) == 541
    assert np.degrees(lidar.BEAM_ANGLES[[0, -1]]).tolist() == [-135.0, 135.0]
    assert np.allclose(np.degrees(np.diff(lidar.BEAM_ANGLES)), 0.5)
    stamps = lidar.scan_stamps(np.array([1_000_000, 1_100_000, 1_200_000]))
    assert stamps[0] == 1_000_000 and stamps[-1] == 1_200_000 and np.all(np.diff(stamps) == 20_000)  # 50 Hz


def test_scans_lie_on_the_scene(tmp_path):
    """Every written return, put back into the world with the scan's pose, lies on a box surface."""
    folder, stamps, path, scene = write_traverse(tmp_path / "t", n=8, size=(24, 32), scene_boxes=True)
    _, frame_chunks = read_timestamps(folder / "stereo.timestamps", Problems(False))
    count = lidar.simulate_traverse(scene, folder, stamps, frame_chunks, progress=False)
    scan_times, chunks = read_timestamps(folder / "lms_front.timestamps", Problems(False))
    assert count == len(scan_times) == 36 and list(chunks[[0, 24, 25, 35]]) == [1, 1, 2, 2]  # chunk of the frame
    lms = build_se3_transform(LMS_FRONT_EXTRINSICS)
    for stamp in scan_times[[0, 17, 35]]:
        points = read_scan(folder / "lms_front" / f"{stamp}.bin")
        assert points.dtype == np.float64 and 200 < len(points) <= 541
        ranges = np.hypot(points[:, 0], points[:, 1])
        assert ranges.min() >= lidar.MIN_RANGE_M and ranges.max() <= lidar.MAX_RANGE_M
        assert np.all((points[:, 2] >= 0) & (points[:, 2] <= 1))
        # Each scan is taken from the true vehicle pose at its own time.
        world = path.vehicle_pose(stamp) @ lms @ np.stack([points[:, 0], points[:, 1], 0 * ranges, 1 + 0 * ranges])
        lo, hi = scene.boxes[:, None, :3], scene.boxes[:, None, 3:]
        on_surface = np.all((world[None, :3].transpose(0, 2, 1) >= lo - 1e-3) &
                            (world[None, :3].transpose(0, 2, 1) <= hi + 1e-3), axis=2).any(axis=0)
        assert on_surface.all()
        # The sensor is 0.41 m above the road and looks down: the road is hit close below it.
        assert np.abs(world[2]).min() < 1e-3


def test_reflectance_is_the_incidence_cosine(tmp_path):
    flat = BoxScene(Path2D(), [0], boxes=[[-50, -50, -1, 50, 50, 0]])
    pose = np.eye(4)
    pose[:3, 3] = (0, 0, 2.0)
    pose[:3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]  # laser x east, y down, z north: scans across the road
    ranges = lidar.cast_scans(flat, pose[None], np.array([0]))[0]
    points = lidar.scan_points(ranges)
    straight_down = np.argmin(np.abs(lidar.BEAM_ANGLES - np.pi / 2))  # beam +90 deg = laser y = world down
    assert ranges[straight_down] == pytest.approx(2.0)
    assert np.isnan(ranges[np.argmin(np.abs(lidar.BEAM_ANGLES + np.pi / 2))])  # straight up: no hit
    # Beams at angle a from the vertical hit the flat road with incidence cosine cos(a).
    hit_angles = lidar.BEAM_ANGLES[np.isfinite(ranges)] - np.pi / 2
    inner = np.abs(hit_angles) < np.radians(80)
    assert np.allclose(points[inner, 2], np.cos(hit_angles[inner]), atol=0.01)


def test_oncoming_cars_are_scanned_where_they_are(tmp_path):
    """A box driving north at 10 m/s beside the road shows up in each scan at that scan's position."""
    path = Path2D(speed=0.0001, turn=0.0)  # the ego car stands still at the origin, facing north
    scene = BoxScene(path, [0], boxes=[[-50, -50, -1, 50, 50, 0]], mover=[2.0, 0.5, 0.0, 3.5, 2.5, 1.5],
                     mover_speed=10.0)
    frames = np.array([T0, T0 + 400_000])
    stamps = lidar.scan_stamps(frames)
    poses = lidar.laser_poses(scene, stamps)
    ranges = lidar.cast_scans(scene, poses, stamps)
    hits_car = []
    for pose, r, stamp in zip(poses, ranges, stamps, strict=True):
        beams = np.stack([np.cos(lidar.BEAM_ANGLES), np.sin(lidar.BEAM_ANGLES), 0 * r, 1 + 0 * r])
        world = pose @ np.vstack([beams[:3] * r, np.ones_like(r)])
        hits_car.append(bool(np.any(np.isfinite(r) & (world[2] > 0.05))))
        car = scene.moving_solids(int(stamp))[0]
        above = np.isfinite(r) & (world[2] > 0.05)
        assert np.all((world[0, above] >= car[0] - 1e-6) & (world[1, above] >= car[1] - 1e-6)
                      & (world[1, above] <= car[4] + 1e-6))
    # The car (y from 0.5 to 2.5 m at T0, 10 m/s) is in the laser's plane (~1.8 m ahead) only at the start.
    assert hits_car[0] and not hits_car[-1]


def test_resume_keeps_finished_scans(tmp_path):
    folder, stamps, _, scene = write_traverse(tmp_path / "t", n=4, size=(24, 32), scene_boxes=True)
    scans = folder / "lms_front"
    scans.mkdir()
    sentinel = np.array([[1.0, 2.0, 0.5]])
    sentinel.tofile(scans / f"{stamps[0]}.bin")
    calls = []
    original = scene.raycast

    def counting(origins, dirs, **kwargs):
        calls.append(len(origins))
        return original(origins, dirs, **kwargs)

    scene.raycast = counting
    lidar.simulate_traverse(scene, folder, stamps, progress=False)
    assert np.array_equal(read_scan(scans / f"{stamps[0]}.bin"), sentinel)
    assert sum(calls) == (len(lidar.scan_stamps(stamps)) - 1) * 541


def test_add_lidar_covers_every_traverse(tmp_path, monkeypatch):
    town = tmp_path / "town"
    scenes = {}
    for name in ("day-test", "night-test"):
        _, stamps, _, scenes[name] = write_traverse(town / name, n=3, size=(24, 32), scene_boxes=True)
    import adfa.town

    monkeypatch.setattr(adfa.town.scene, "load_scene", lambda town_dir, name: scenes[name])
    counts = lidar.add_lidar(town, progress=False)
    assert counts == {"day-test": 11, "night-test": 11}
    for name in counts:
        assert (town / name / "lms_front.timestamps").exists()
        assert len(list((town / name / "lms_front").iterdir())) == 11
    monkeypatch.setattr(adfa.town.scene, "load_scene", lambda *a: pytest.fail("a finished traverse is scanned again"))
    assert lidar.add_lidar(town, progress=False) == counts
    with pytest.raises(UserError, match="no night-town traverses here"):
        lidar.add_lidar(tmp_path / "empty")
