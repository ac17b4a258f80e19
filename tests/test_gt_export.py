"""Ground-truth export: depth/ files, and the SDK's laser method checked against exact depth."""

import numpy as np
import pytest
from data_fixtures import Path2D, write_traverse

from adfa.cli import main
from adfa.core.errors import UserError
from adfa.data import Traverse, write_split
from adfa.data.ground_truth import export_gt
from adfa.data.laser import Visibility, project_depth, read_scan
from adfa.geometry.robotcar_se3 import G_CAMERA_IMAGE, INS_EXTRINSICS, LMS_FRONT_EXTRINSICS, STEREO_EXTRINSICS
from adfa.town.lidar import simulate_traverse

SIZE = (128, 256)


@pytest.fixture(scope="module")
def scanned(tmp_path_factory):
    """A 3 s curved drive through the box scene at 128x256 (the demo town's size), exact depth, lms_front scans."""
    root = tmp_path_factory.mktemp("scanned")
    folder, stamps, _, scene = write_traverse(root / "t", n=30, size=SIZE, scene_boxes=True,
                                              path=Path2D(speed=8.0, turn=0.05))
    simulate_traverse(scene, folder, stamps, progress=False)
    return folder


def _agreement(gt, depth):
    """(share of covered pixels within 2% of the exact depth, coverage) over frames."""
    covered = (gt > 0) & (depth > 0)
    rel = np.abs(gt[covered] - depth[covered]) / depth[covered]
    return float((rel < 0.02).mean()), float((gt > 0).mean())


def _export(folder, tmp_path, name, **kwargs):
    trav = Traverse(folder)
    summary = export_gt(trav, tmp_path / name, progress=False, **kwargs)
    data = np.load(tmp_path / name, allow_pickle=False)
    return trav, summary, data


def test_depth_source_copies_depth_files(tmp_path):
    folder, stamps, _, _ = write_traverse(tmp_path / "t", n=5, size=(24, 32), scene_boxes=True)
    trav, summary, data = _export(folder, tmp_path, "gt.npz", stamps=stamps[[3, 1]])
    assert sorted(data.files) == ["crop", "depth", "timestamps"] and str(data["crop"]) == ""
    assert data["depth"].dtype == np.float32 and data["depth"].shape == (2, 24, 32)
    assert data["timestamps"].dtype == np.int64 and list(data["timestamps"]) == [stamps[3], stamps[1]]
    assert np.array_equal(data["depth"][0], np.load(folder / "depth" / f"{stamps[3]}.npy"))
    assert summary["frames"] == 2 and 0 < summary["coverage_mean"] <= 1
    assert not (tmp_path / "gt.npz.partial").exists()
    _, _, half = _export(folder, tmp_path, "half.npz", size=(12, 16))
    assert half["depth"].shape == (5, 12, 16)
    _, _, cropped = _export(folder, tmp_path, "centre.npz", crop="centre")
    assert str(cropped["crop"]) == "centre" and cropped["depth"].shape == (5, 16, 28)


def test_lidar_gt_agrees_with_exact_depth(scanned, tmp_path):
    frames = Traverse(scanned).timestamps[[0, 6, 12]]
    depth = np.stack([Traverse(scanned).depth(i) for i in (0, 6, 12)])
    results = {}
    for poses in ("vo", "ins"):
        for rule in ("nearest", "centre"):
            _, summary, data = _export(scanned, tmp_path, f"{poses}-{rule}.npz", stamps=frames, source="lidar",
                                       poses=poses, pixel_rule=rule)
            results[poses, rule] = _agreement(data["depth"], depth)
            assert summary["coverage_mean"] == pytest.approx(results[poses, rule][1])
    for poses in ("vo", "ins"):
        within, coverage = results[poses, "centre"]
        assert within >= 0.95 and coverage > 0.3
        # The SDK's nearest-z rule reports each pixel's near edge: biased short on the receding road.
        assert 0.8 <= results[poses, "nearest"][0] < within


K_DEMO = np.array([[196.6, 0.0, 128.0], [0.0, 196.6, 64.0], [0.0, 0.0, 1.0]])


def _grid(x, y, z):
    """(4, N) homogeneous vehicle-frame points of the image-axes grid x (right), y (down), z (forward)."""
    xs, ys, zs = (a.ravel() for a in np.meshgrid(x, y, z, indexing="ij"))
    return G_CAMERA_IMAGE @ np.stack([xs, ys, zs, np.ones(xs.size)])


def test_visibility_filter_drops_hidden_points_and_keeps_the_far_road():
    """Camera 1.45 m above a road; a wall at 20 m seen behind a sparsely scanned pole at 8 m; a parked car
    whose top alone was scanned (rows of points 1.4 m up) in front of road points that its rear face hides."""
    road = _grid(np.arange(-6, 6, 0.05), [1.45], np.arange(2, 40, 0.05))
    wall = _grid(np.arange(-10, 10, 0.03), np.arange(-5, 1.45, 0.03), [20.0])
    pole = _grid(np.arange(0, 0.15, 0.04), np.arange(-3, 1.45, 0.3), [8.0])  # a few returns per metre
    car_top = _grid(np.arange(-4, -2, 0.05), [0.05], np.arange(6, 10, 0.2))
    hidden_road = _grid(np.arange(-4, -2, 0.05), [1.45], np.arange(10.2, 14, 0.05))
    x, _, z, _ = np.linalg.solve(G_CAMERA_IMAGE, road)
    road_mask = ~((x > -4.05) & (x < -1.95) & (z > 6))  # under and behind the car: `hidden_road` only
    points = np.hstack([road[:, road_mask], wall, pole, car_top, hidden_road])
    plain = project_depth(points, K_DEMO, (128, 256), rule="centre")
    filtered = project_depth(points, K_DEMO, (128, 256), rule="centre", visibility=Visibility())
    pole_cols = slice(128, 132)  # u = 128 + 196.6 * x / 8 for x in [0, 0.15]
    pole_rows = slice(16, 78)  # where the wall (y in [-5, 1.45] m at 20 m) stands behind the pole
    assert (plain[pole_rows, pole_cols] == np.float32(20.0)).sum() > 20  # the wall shows through the pole's gaps
    assert not (filtered[pole_rows, pole_cols] == np.float32(20.0)).any()
    # The car's rear face (z = 6 m, 1.4 m high) spans rows 64 + 196.6 * [0.05, 1.45] / 6; the road behind it
    # (z 10-14 m) projects there, and the stixels below the scanned top hide it.
    car_cols = slice(int(128 - 196.6 * 4 / 6) + 3, int(128 - 196.6 * 2 / 10) - 3)
    behind = (plain[:, car_cols] > 10) & (plain[:, car_cols] < 14.5)
    assert behind.sum() > 50 and not ((filtered[:, car_cols] > 10) & (filtered[:, car_cols] < 14.5)).any()
    # Nothing hides the road right of the pole up to the wall (10-20 m away in rows 79-92, ~6% of depth per
    # row: the neighbourhood test would drop it if the ground counted as an occluder), nor the open wall.
    open_road = np.zeros_like(plain, dtype=bool)
    open_road[79:, 140:] = plain[79:, 140:] > 0
    assert open_road[79:93].sum() > 500 and np.array_equal(filtered[open_road], plain[open_road])
    open_wall = np.zeros_like(open_road)
    open_wall[16:78, 150:] = plain[16:78, 150:] == np.float32(20.0)
    assert open_wall.sum() > 2000 and (filtered[open_wall] == np.float32(20.0)).all()
    with pytest.raises(UserError, match="odd"):
        Visibility(kernel=4)


def test_max_vantage_keeps_the_scans_near_the_camera(scanned, tmp_path):
    trav = Traverse(scanned)
    frames = trav.timestamps[[0, 6]]
    _, every, _ = _export(scanned, tmp_path, "all.npz", stamps=frames, source="lidar", pixel_rule="centre")
    _, near, data = _export(scanned, tmp_path, "near.npz", stamps=frames, source="lidar", pixel_rule="centre",
                            max_vantage_m=6.0)
    assert 0 < near["coverage_mean"] < 0.8 * every["coverage_mean"]
    # The laser sits 1.76 m ahead of the camera and scans the road just before it: the depth ahead of the car
    # that scans within 6 m of the camera reach stays below ~10 m.
    assert data["depth"].max() < 12.0


def test_wrong_extrinsics_break_the_agreement(scanned, tmp_path):
    extrinsics = tmp_path / "extrinsics"
    extrinsics.mkdir()
    shifted = list(LMS_FRONT_EXTRINSICS)
    shifted[2] += 0.3  # the laser 30 cm lower than it was
    for name, values in (("stereo", STEREO_EXTRINSICS), ("ins", INS_EXTRINSICS), ("lms_front", shifted)):
        (extrinsics / f"{name}.txt").write_text(" ".join(str(v) for v in values) + "\n")
    trav = Traverse(scanned)
    frames = trav.timestamps[[0, 6]]
    _, _, data = _export(scanned, tmp_path, "bad.npz", stamps=frames, source="lidar", pixel_rule="centre",
                         extrinsics_dir=extrinsics)
    assert _agreement(data["depth"], np.stack([trav.depth(0), trav.depth(6)]))[0] < 0.6
    (extrinsics / "ins.txt").write_text("1 2 3\n")
    with pytest.raises(UserError, match=r"ins.txt: line 1: expected 6 numbers"):
        export_gt(trav, tmp_path / "x.npz", source="lidar", extrinsics_dir=extrinsics, progress=False)


def test_export_resumes_from_partial_frames(tmp_path):
    folder, stamps, _, _ = write_traverse(tmp_path / "t", n=4, size=(24, 32), scene_boxes=True)
    trav = Traverse(folder)
    out = tmp_path / "gt.npz"
    partial = tmp_path / "gt.npz.partial"
    marker = np.full((24, 32), 7.0, dtype=np.float32)
    # A first run stops at frame 3 (its depth file is missing): frames 0-2 are kept in gt.npz.partial/.
    (folder / "depth" / f"{stamps[3]}.npy").rename(tmp_path / "held.npy")
    with pytest.raises(UserError, match="depth file not found"):
        export_gt(trav, out, progress=False)
    assert sorted(p.name for p in partial.iterdir()) == sorted(["settings.json", *(f"{s}.npy" for s in stamps[:3])])
    np.save(partial / f"{stamps[1]}.npy", marker)  # proves the finished frame is reused, not recomputed
    (tmp_path / "held.npy").rename(folder / "depth" / f"{stamps[3]}.npy")
    export_gt(trav, out, progress=False)
    data = np.load(out)
    assert np.array_equal(data["depth"][1], marker) and not partial.exists()
    # Other settings: the leftover folder is discarded.
    partial.mkdir()
    (partial / "settings.json").write_text('{"source": "other"}')
    np.save(partial / f"{stamps[1]}.npy", marker)
    export_gt(trav, out, progress=False)
    assert not np.array_equal(np.load(out)["depth"][1], marker)


def test_cli_export_and_errors(scanned, tmp_path, capsys):
    split = tmp_path / "split.txt"
    stamps = Traverse(scanned).timestamps
    write_split(split, stamps[[2, 4]])
    out = tmp_path / "gt.npz"
    code = main(["export-gt", "--traverse", str(scanned), "--split", str(split), "--source", "lidar",
                 "--poses", "ins", "--window-us", "2e6", "--pixel-rule", "centre", "--compare-depth",
                 "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "2 frames at 128x256 from lidar (ins poses); ground truth covers" in printed
    within = float(printed.split("agreement with depth/: ")[1].split("%")[0])
    assert 95.0 <= within <= 100.0
    assert list(np.load(out)["timestamps"]) == list(stamps[[2, 4]])
    assert main(["export-gt", "--traverse", str(scanned), "--split", str(split), "--source", "lidar",
                 "--visibility-filter", "--visibility-kernel", "7", "--max-vantage-m", "20", "--out", str(out)]) == 0
    assert "ground truth covers" in capsys.readouterr().out
    assert main(["export-gt", "--traverse", str(scanned), "--visibility-margin", "0.2", "--out", str(out)]) == 2
    assert "need --visibility-filter" in capsys.readouterr().err
    split.write_text(f"{stamps[2]}\n123\n")
    assert main(["export-gt", "--traverse", str(scanned), "--split", str(split), "--out", str(out)]) == 2
    assert "split.txt: 1 timestamps are not frames" in capsys.readouterr().err
    assert main(["export-gt", "--traverse", str(scanned), "--split", str(split), "--skip-bad", "--source", "depth",
                 "--out", str(out)]) == 0
    assert list(np.load(out)["timestamps"]) == [stamps[2]]


def test_bad_laser_files(tmp_path):
    folder, stamps, _, scene = write_traverse(tmp_path / "t", n=6, size=(24, 32), scene_boxes=True)
    simulate_traverse(scene, folder, stamps, progress=False)
    trav = Traverse(folder)
    scans = sorted((folder / "lms_front").iterdir())
    assert read_scan(scans[0]).shape[1] == 3
    scans[3].write_bytes(scans[3].read_bytes()[:-8])
    with pytest.raises(UserError, match=rf"{scans[3].name}: \d+ bytes is not a whole number of float64 triples"):
        export_gt(trav, tmp_path / "gt.npz", source="lidar", progress=False)
    scans[3].unlink()
    with pytest.raises(UserError, match=rf"{scans[3].name}: laser scan listed but missing"):
        export_gt(trav, tmp_path / "gt2.npz", source="lidar", progress=False)
    (folder / "lms_front.timestamps").unlink()
    with pytest.raises(UserError, match="lms_front.timestamps: timestamps file not found"):
        export_gt(trav, tmp_path / "gt3.npz", source="lidar", progress=False)


def test_settings_are_one_validated_dataclass(tmp_path):
    from adfa.data.ground_truth import GTSettings

    folder, _, _, _ = write_traverse(tmp_path / "t", n=3, size=(24, 32), scene_boxes=True)
    trav = Traverse(folder)
    small = GTSettings(size=(12, 16))
    export_gt(trav, tmp_path / "a.npz", small, progress=False)
    export_gt(trav, tmp_path / "b.npz", size=(12, 16), progress=False)   # the same settings as keywords
    assert np.array_equal(np.load(tmp_path / "a.npz")["depth"], np.load(tmp_path / "b.npz")["depth"])
    assert np.load(tmp_path / "a.npz")["depth"].shape == (3, 12, 16)
    for bad, words in (({"pixel_rule": "median"}, "unknown pixel rule 'median'"), ({"poses": "gps"}, "poses 'gps'"),
                       ({"window_us": 0}, "window_us must be positive"), ({"crop": "wide"}, "crop 'wide'")):
        with pytest.raises(UserError, match=words):
            export_gt(trav, tmp_path / "c.npz", small, progress=False, **bad)
    assert not (tmp_path / "c.npz").exists() and not (tmp_path / "c.npz.partial").exists()
