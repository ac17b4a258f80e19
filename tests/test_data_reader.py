"""adfa.data.Traverse on format-faithful RobotCar fixtures: images, Bayer, crops, INS, VO and bad input."""

import numpy as np
import pytest
from data_fixtures import UTM, Path2D, frame_colour, write_traverse

from adfa.core.errors import UserError
from adfa.data import Traverse
from adfa.data.bad_input import skip_summary
from adfa.data.images import adjust_intrinsics, crop_box, demosaic
from adfa.data.poses import interpolate_poses, se3_matrices
from adfa.geometry.robotcar_se3 import build_se3_transform


def test_rgb_frames_and_timestamps(tmp_path):
    folder, stamps, _, _ = write_traverse(tmp_path / "t", n=6)
    trav = Traverse(folder)
    assert trav.name == "t" and trav.timestamps.dtype == np.int64
    assert np.array_equal(trav.timestamps, stamps) and list(trav.chunks) == [1, 1, 1, 1, 1, 2]
    image = trav.load_image(3)
    assert image.dtype == np.uint8 and image.shape == (24, 32, 3)
    assert np.array_equal(image[-1, -1], frame_colour(3)) and np.array_equal(image[0, 0], 255 - frame_colour(3))
    assert trav.skipped == []


def test_bayer_gbrg_demosaics_to_the_known_colours(tmp_path):
    folder, _, _, _ = write_traverse(tmp_path / "t", n=3, size=(24, 32), bayer=True)
    image = Traverse(folder).load_image(2)
    assert image.shape == (24, 32, 3)
    # Away from the borders and from the edge between the two colours, bilinear demosaicing is exact.
    assert np.array_equal(image[14:22, 18:30].reshape(-1, 3), np.tile(frame_colour(2), (96, 1)))
    assert np.array_equal(image[2:10, 2:14].reshape(-1, 3), np.tile(255 - frame_colour(2), (96, 1)))


def test_pure_red_scene_comes_out_red():
    raw = np.zeros((8, 8), dtype=np.uint8)
    raw[1::2, 0::2] = 255  # GBRG: red sits at odd rows, even columns
    rgb = demosaic(raw, "gbrg")
    assert np.all(rgb[..., 1] == 0) and np.all(rgb[..., 2] == 0) and np.all(rgb[..., 0] > 0)
    assert np.all(rgb[2:-2, 2:-2, 0] == 255)
    # The same mosaic read as RGGB puts red where GBRG has green and blue: no longer red.
    assert rgb[..., 0].mean() > 3 * demosaic(raw, "rggb")[..., 0].mean()


def test_crop_and_resize_keep_projection_consistent(tmp_path):
    folder, _, _, _ = write_traverse(tmp_path / "t", n=2, size=(96, 128), traverse_json=False)
    trav = Traverse(folder)
    k_full = trav.intrinsics()
    # No traverse.json: the SDK's stereo_wide_left values, scaled from 1280x960 to 128x96.
    assert k_full[0, 0] == pytest.approx(98.3044006) and k_full[1, 2] == pytest.approx((493.378998 + 0.5) / 10 - 0.5)
    size, crop = (32, 72), "centre"
    top, bottom, left, right = crop_box(crop, 96, 128)
    assert (top, bottom, left, right) == (16, 80, 6, 122)
    k = trav.intrinsics(size, crop)
    point = np.array([0.7, -0.3, 4.0])
    u_full, v_full = (k_full @ point / point[2])[:2]
    # Pixel centres: full-image pixel c maps to (c - left + 0.5) * scale - 0.5 in the output.
    u_expected = (u_full - left + 0.5) * size[1] / (right - left) - 0.5
    v_expected = (v_full - top + 0.5) * size[0] / (bottom - top) - 0.5
    assert np.allclose((k @ point / point[2])[:2], [u_expected, v_expected])
    assert trav.load_image(1, size=size, crop=crop).shape == (32, 72, 3)
    assert trav.load_image(1, crop="hood").shape == (64, 128, 3)


def test_intrinsics_follow_traverse_json(tmp_path):
    folder, _, _, _ = write_traverse(tmp_path / "t", n=2, size=(24, 32))
    trav = Traverse(folder)
    assert np.allclose(trav.intrinsics(), trav.info["K"])
    assert np.allclose(trav.intrinsics((48, 64)), adjust_intrinsics(np.array(trav.info["K"]), (0, 24, 0, 32), (48, 64)))


def test_camera_models_give_intrinsics_and_undistort(tmp_path, monkeypatch):
    folder, stamps, _, _ = write_traverse(tmp_path / "t", n=2, size=(24, 32), traverse_json=False)
    models = tmp_path / "models"
    models.mkdir()
    (models / "stereo_wide_left.txt").write_text("30 31 15.5 11.5\n0 -0 1 0\n1 0 -0 0\n0 1 0 0\n0 0 0 1\n")
    v, u = np.mgrid[0:24, 0:32].astype(np.float64)
    # A table that samples two columns to the right: undistorted(u, v) = distorted(u + 2, v).
    np.stack([(u + 2).ravel(), v.ravel()]).astype(np.float64).tofile(models / "stereo_wide_left_distortion_lut.bin")
    trav = Traverse(folder, camera_models=models)
    assert np.allclose(trav.intrinsics(), [[30, 0, 15.5], [0, 31, 11.5], [0, 0, 1]])
    plain, undistorted = Traverse(folder).load_image(0), trav.load_image(0)
    assert np.array_equal(undistorted[:, :-2], plain[:, 2:])
    assert np.all(undistorted[:, -1] == 0)  # sampled outside the image
    monkeypatch.setenv("VPR_NIGHT_CAMERA_MODELS", str(models))  # what every command's reader falls back on
    assert np.array_equal(Traverse(folder).load_image(0), undistorted)
    monkeypatch.delenv("VPR_NIGHT_CAMERA_MODELS")
    (models / "stereo_wide_left_distortion_lut.bin").write_bytes(np.zeros(10).tobytes())
    with pytest.raises(UserError, match="distortion_lut.bin: table is for 5 pixels"):
        Traverse(folder, camera_models=models).load_image(0)
    with pytest.raises(UserError, match="stereo_wide_left.txt: camera model not found"):
        Traverse(folder, camera_models=tmp_path)


def test_gps_positions_and_poses_match_the_drive(tmp_path):
    path = Path2D(speed=9.0, turn=0.2)
    folder, stamps, _, _ = write_traverse(tmp_path / "t", n=20, path=path)
    trav = Traverse(folder)
    ins_pose = trav.poses("ins")
    for i in (0, 7, 19):
        truth = path.camera_pose(stamps[i])
        assert np.allclose(ins_pose[i][:3, :3], truth[:3, :3], atol=1e-6)
        assert np.allclose(ins_pose[i][:3, 3] - [UTM[1], UTM[0], 0], truth[:3, 3], atol=1e-4)
    positions = trav.gps_positions()
    assert positions.shape == (20, 2)
    # northing/easting are those of the INS, 1.7 m behind the camera.
    truth = np.array([path.vehicle_pose(s) @ build_se3_transform([-1.7132, 0.1181, 1.1948, 0, 0, 0])[:, 3]
                      for s in stamps])
    assert np.allclose(positions, truth[:, [1, 0]] + UTM, atol=1e-3)
    vo_pose = trav.poses("vo")  # world = the vehicle frame of the first VO row
    for i in (0, 11, 19):
        truth = np.linalg.solve(path.vehicle_pose(stamps[0]), path.camera_pose(stamps[i]))
        assert np.allclose(vo_pose[i], truth, atol=1e-6)
    rel_truth = np.linalg.solve(path.vehicle_pose(stamps[0]), path.vehicle_pose(stamps[13]))
    assert np.allclose(trav.vehicle_poses("vo", [stamps[13]])[0], rel_truth, atol=1e-6)
    with pytest.raises(UserError, match="vo.csv: 1 requested times"):
        trav.vehicle_poses("vo", [stamps[-1] + 5])


def test_interpolation_is_linear_and_slerp():
    a = se3_matrices(np.array([[0, 0, 0, 0, 0, 0.1], [10, 2, 0, 0, 0, 1.1]]))
    mid = interpolate_poses(np.array([0, 100]), a, np.array([25]))[0]
    assert np.allclose(mid[:3, 3], [2.5, 0.5, 0])
    assert np.allclose(mid[:3, :3], build_se3_transform([0, 0, 0, 0, 0, 0.35])[:3, :3])
    with pytest.raises(ValueError):
        interpolate_poses(np.array([0, 100]), a, np.array([101]))


def _set_field(line, index, value):
    fields = line.rstrip("\n").split(",")
    fields[index] = value
    return ",".join(fields) + "\n"


def _rewrite(path, edit):
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(edit(lines)))


@pytest.mark.parametrize("edit, message", [
    (lambda ls: ["timestamp,ins_status,lat\n"] + ls[1:], r"ins.csv: line 1: wrong header; expected the 15 RobotCar"),
    (lambda ls: ls[:5] + [ls[5].rstrip("\n") + ",7\n"] + ls[6:], r"ins.csv: line 6: expected 15 fields, got 16"),
    (lambda ls: ls[:5] + [_set_field(ls[5], 2, "abc")] + ls[6:], r"ins.csv: line 6: latitude is not a number: 'abc'"),
    (lambda ls: ls[:5] + [_set_field(ls[5], 14, "nan")] + ls[6:], r"ins.csv: line 6: yaw is not finite: 'nan'"),
    (lambda ls: ls[:4] + [ls[5], ls[4]] + ls[6:], r"ins.csv: line 6: unsorted timestamp"),
    (lambda ls: ls[:5] + [ls[4]] + ls[5:], r"ins.csv: line 6: duplicated timestamp"),
])
def test_malformed_ins_csv(tmp_path, edit, message):
    folder, _, _, _ = write_traverse(tmp_path / "t", n=4)
    _rewrite(folder / "gps" / "ins.csv", edit)
    with pytest.raises(UserError, match=message):
        Traverse(folder)
    if "header" not in message:  # a bad row can be skipped; a wrong header never
        trav = Traverse(folder, skip_bad=True)
        assert len(trav) == 4 and len(trav.skipped) == 1 and "ins.csv: line 6" in trav.skipped[0][1]


def test_ins_gap_and_coverage(tmp_path):
    folder, stamps, _, _ = write_traverse(tmp_path / "t", n=30)
    ins = folder / "gps" / "ins.csv"
    rows = ins.read_text().splitlines(keepends=True)
    times = np.array([int(r.split(",")[0]) for r in rows[1:]])
    keep = (times < stamps[10]) | (times > stamps[22])  # a 1.2 s hole around frames 10..22
    ins.write_text(rows[0] + "".join(r for r, k in zip(rows[1:], keep, strict=True) if k))
    with pytest.raises(UserError, match=rf"ins.csv: line \d+: frame {stamps[10]} falls in a 1.240 s gap"):
        Traverse(folder)
    trav = Traverse(folder, skip_bad=True)
    assert list(trav.timestamps) == list(stamps[:10]) + list(stamps[23:])
    assert [s for s, _ in trav.skipped] == list(stamps[10:23])
    assert len(Traverse(folder, ins_tolerance_us=2_000_000)) == 30
    ins.write_text(rows[0] + "".join(rows[1 + 60:]))  # INS starts after frame 0
    with pytest.raises(UserError, match=f"frame {stamps[0]} lies outside the INS coverage"):
        Traverse(folder)


def test_bad_frames_are_named_or_skipped(tmp_path):
    folder, stamps, _, _ = write_traverse(tmp_path / "t", n=6)
    left = folder / "stereo" / "left"
    (left / f"{stamps[1]}.png").unlink()
    data = (left / f"{stamps[2]}.png").read_bytes()
    (left / f"{stamps[2]}.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(UserError, match=f"{stamps[1]}.png: image listed but missing"):
        Traverse(folder)
    trav = Traverse(folder, skip_bad=True)
    assert list(trav.timestamps) == [stamps[0], *stamps[3:]]
    assert trav.skipped == [(stamps[1], f"{left / f'{stamps[1]}.png'}: image listed but missing"),
                            (stamps[2], f"{left / f'{stamps[2]}.png'}: truncated PNG (no IEND chunk)")]
    assert skip_summary([trav.problems]) == "skipped 2 frames: 1 image listed but missing, 1 truncated PNG"
    # Whole-looking but corrupt inside: found when loaded, or on opening under skip_bad (which decodes all)
    folder, stamps, _, _ = write_traverse(tmp_path / "u", n=3)
    corrupt = folder / "stereo" / "left" / f"{stamps[1]}.png"
    data = bytearray(corrupt.read_bytes())
    data[40:60] = b"\x00" * 20
    corrupt.write_bytes(bytes(data))
    with pytest.raises(UserError, match=f"{corrupt}: corrupt PNG .could not be decoded. .pass --skip-bad"):
        Traverse(folder, skip_bad=False).load_image(1)
    trav = Traverse(folder, skip_bad=True)
    assert list(trav.timestamps) == [stamps[0], stamps[2]]
    assert trav.skipped == [(stamps[1], f"{corrupt}: corrupt PNG (could not be decoded)")]
    assert skip_summary([trav.problems]) == "skipped 1 frame: 1 undecodable PNG"


def test_bad_timestamps_file(tmp_path):
    folder, stamps, _, _ = write_traverse(tmp_path / "t", n=5)
    ts = folder / "stereo.timestamps"
    lines = ts.read_text().splitlines(keepends=True)
    ts.write_text("".join([lines[0], lines[2], lines[1], "garbage here\n", *lines[3:]]))
    with pytest.raises(UserError, match=r"stereo.timestamps: line 3: unsorted timestamp"):
        Traverse(folder)
    trav = Traverse(folder, skip_bad=True)
    assert list(trav.timestamps) == [stamps[0], stamps[2], stamps[3], stamps[4]]
    assert "line 4: expected '<timestamp_us> <chunk>', got 'garbage here'" in trav.skipped[1][1]
    ts.unlink()
    with pytest.raises(UserError, match="stereo.timestamps: timestamps file not found"):
        Traverse(folder)
    with pytest.raises(UserError, match="traverse folder not found"):
        Traverse(tmp_path / "nowhere")


def test_depth_files(tmp_path):
    folder, stamps, _, scene = write_traverse(tmp_path / "t", n=3, scene_boxes=True)
    trav = Traverse(folder)
    depth = trav.depth(1)
    assert depth.dtype == np.float32 and depth.shape == (24, 32)
    assert np.array_equal(depth, np.load(folder / "depth" / f"{stamps[1]}.npy"))
    assert np.array_equal(trav.depth(1, size=(12, 16)), depth[1::2, 1::2])  # nearest, pixel-centre aligned
    assert np.array_equal(trav.depth(1, crop="centre"), depth[4:20, 2:30])
