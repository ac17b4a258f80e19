"""The embedded night town (issue 2, section 3): rendered once on the tiny profile and shared by the tests."""

import csv
import json

import cv2
import numpy as np
import pytest

from adfa.core.errors import UserError
from adfa.core.locks import LOCK_NAME
from adfa.geometry.robotcar_se3 import build_se3_transform
from adfa.geometry.utm import latlon_to_utm
from adfa.town import SEMANTIC_CLASSES, TRAVERSE_NAMES, load_scene, make_town
from adfa.town.camera import UTM_ORIGIN, ins_pose_ned, intrinsics
from adfa.town.lighting import sky_for
from adfa.town.pipeline import frame_rng, render_frame
from adfa.town.profiles import PROFILES, TRAVERSES, traverse_spec
from adfa.town.renderer import Renderer
from adfa.town.sensor import SensorModel
from adfa.town.summary import LUMA

NIGHT = [t for t in TRAVERSE_NAMES if t.startswith("night")]
DAY = [t for t in TRAVERSE_NAMES if t.startswith("day")]


@pytest.fixture(scope="session")
def town(tiny_town):
    return tiny_town  # tests/conftest.py renders the tiny town once per session


@pytest.fixture(scope="session")
def renderer():
    cfg = PROFILES["tiny"]
    r = Renderer(cfg.size, cfg.far, cfg.shadow_map)
    yield r
    r.release()


def _images(town, traverse):
    files = sorted((town / traverse / "stereo" / "left").glob("*.png"))
    return [cv2.cvtColor(cv2.imread(str(f)), cv2.COLOR_BGR2RGB) for f in files]


def _luma(img):
    return (img.astype(np.float32) / 255.0) @ LUMA


def test_layout_is_complete_and_consistent(town):
    info = json.loads((town / "town.json").read_text())
    assert (info["seed"], info["profile"], info["size"]) == (0, "tiny", [64, 128])
    assert sorted(info["traverses"]) == sorted(TRAVERSE_NAMES)
    assert [p.name for p in town.glob(".*")] == [LOCK_NAME], "no partial folders or manifest left behind"
    config = PROFILES["tiny"]
    for name in TRAVERSE_NAMES:
        t = town / name
        spec = traverse_spec(name)
        stamps = [int(line.split()[0]) for line in (t / "stereo.timestamps").read_text().splitlines()]
        assert len(stamps) == info["traverses"][name]["frames"] == getattr(config, spec.frames_field) >= 6
        assert np.all(np.diff(stamps) <= 100_000), "at least 10 Hz"
        for ts in stamps:
            assert (t / "stereo" / "left" / f"{ts}.png").is_file() and (t / "semantic" / f"{ts}.png").is_file()
        depth = np.load(t / "depth" / f"{stamps[0]}.npy")
        assert depth.dtype == np.float32 and depth.shape == (64, 128)
        meta = json.loads((t / "traverse.json").read_text())
        assert np.allclose(meta["K"], intrinsics((64, 128)))
        assert meta["semantic_classes"] == SEMANTIC_CLASSES and meta["time_of_day"] == name.split("-")[0]
        split = [int(v) for v in (town / "splits" / f"{name}.txt").read_text().split()]
        assert set(split) <= set(stamps)
        assert len(split) == (getattr(config, spec.split_field) if spec.split_field else len(stamps))
    assert [traverse_spec(n).split_field for n in ("night-test", "night-val")] == ["night_test_split",
                                                                                   "night_val_split"]


def test_intrinsics_are_the_cropped_robotcar_camera():
    k = intrinsics((640, 1152))
    assert np.allclose([k[0, 0], k[1, 1], k[0, 2], k[1, 2]], [983.044006, 983.044006, 579.646973, 333.378998])
    k = intrinsics((128, 256))
    assert np.isclose(k[0, 0], 983.044006 * 256 / 1152) and np.isclose(k[1, 2], 333.378998 * 128 / 640)


def test_ins_csv_robotcar_columns_utm_and_extrinsics(town):
    scene = load_scene(town, "day-ref")
    with open(town / "day-ref" / "gps" / "ins.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ("timestamp,ins_status,latitude,longitude,altitude,northing,easting,down,utm_zone,"
                       "velocity_north,velocity_east,velocity_down,roll,pitch,yaw").split(",")
    body = rows[1:]
    assert all(len(r) == 15 and r[1] == "INS_SOLUTION_GOOD" and r[8] == "30U" for r in body)
    north = np.array([float(r[5]) for r in body])
    east = np.array([float(r[6]) for r in body])
    assert 5.70e6 < north.min() < 5.77e6 and 5.8e5 < east.min() < 6.6e5
    n2, e2 = latlon_to_utm(np.array([float(r[2]) for r in body]), np.array([float(r[3]) for r in body]), 30)
    assert np.abs(n2 - north).max() < 0.01 and np.abs(e2 - east).max() < 0.01
    # Orientation is exact; position is the true INS position plus a slowly varying GPS offset of about 1 m.
    ts = int(body[10][0])
    truth = ins_pose_ned(scene.vehicle_pose(ts))
    roll, pitch, yaw = (float(v) for v in body[10][12:15])
    assert np.allclose(build_se3_transform([0, 0, 0, roll, pitch, yaw])[:3, :3], truth[:3, :3], atol=1e-6)
    offset = np.array([north[10] - UTM_ORIGIN[0], east[10] - UTM_ORIGIN[1]]) - truth[:2, 3]
    assert 1e-3 < np.linalg.norm(offset) < 4.0
    later = len(body) - 1
    truth2 = ins_pose_ned(scene.vehicle_pose(int(body[later][0])))
    offset2 = np.array([north[later] - UTM_ORIGIN[0], east[later] - UTM_ORIGIN[1]]) - truth2[:2, 3]
    assert np.linalg.norm(offset2 - offset) < 0.02, "relative GPS positions stay accurate over seconds"


def test_vo_chains_to_the_true_poses(town):
    scene = load_scene(town, "night-query")
    with open(town / "night-query" / "vo" / "vo.csv") as f:
        rows = list(csv.reader(f))[1:]
    pose = scene.vehicle_pose(int(rows[0][1]))
    for r in rows:
        pose = pose @ build_se3_transform([float(v) for v in r[2:8]])
    assert np.allclose(pose, scene.vehicle_pose(int(rows[-1][0])), atol=1e-5)


def test_night_is_dark_saturated_and_noisy(town):
    info = json.loads((town / "town.json").read_text())["traverses"]
    day = np.mean([_luma(im).mean() for t in DAY for im in _images(town, t)])
    saturated = {}
    for name in NIGHT:
        imgs = _images(town, name)
        assert np.mean([_luma(im).mean() for im in imgs]) <= 0.25 * day
        saturated[name] = [(im.max(axis=2) == 255).mean() >= 0.001 for im in imgs]
        assert np.mean(saturated[name]) >= 0.5 or len(imgs) < 10, "a handful of val frames is too few for a share"
        assert info[name]["dark_noise_std"] >= 1.5 / 255
    assert np.mean(sum(saturated.values(), [])) >= 0.5


def test_rerender_is_deterministic_and_dark_noise_is_real(town, renderer):
    scene = load_scene(town, "night-train")
    ts = int(scene.timestamps[7])
    renderer.set_geometry(scene.static)
    frame = render_frame(renderer, scene, ts, sky_for(0, "night-train", True), SensorModel(),
                         frame_rng(0, "night-train", ts))
    written = cv2.cvtColor(cv2.imread(str(town / "night-train" / "stereo" / "left" / f"{ts}.png")), cv2.COLOR_BGR2RGB)
    assert np.abs(written.astype(int) - frame.rgb).max() <= 1
    assert np.array_equal(np.load(town / "night-train" / "depth" / f"{ts}.npy"), frame.depth)
    assert np.array_equal(cv2.imread(str(town / "night-train" / "semantic" / f"{ts}.png"), 0), frame.semantic)
    dark = (frame.clean @ LUMA) < 0.15
    assert dark.mean() > 0.2, "night frames have large dark regions"
    assert np.std(written[dark] / 255.0 - frame.clean[dark]) >= 1.5 / 255


def test_same_pose_day_and_night_have_identical_depth(town, renderer):
    scene = load_scene(town, "day-ref")
    renderer.set_geometry(scene.static)
    ts = int(scene.timestamps[5])
    day = render_frame(renderer, scene, ts, sky_for(0, "day-ref", False), SensorModel(), frame_rng(0, "a", ts))
    night = render_frame(renderer, scene, ts, sky_for(0, "day-ref", True), SensorModel(), frame_rng(0, "a", ts))
    assert np.array_equal(day.depth, night.depth) and np.array_equal(day.semantic, night.semantic)
    assert night.rgb.mean() < 0.5 * day.rgb.mean()


@pytest.mark.parametrize("traverse", ["day-train", "night-test"])
def test_depth_matches_analytic_ray_casting_within_1cm(town, traverse):
    scene = load_scene(town, traverse)
    ts = int(scene.timestamps[len(scene.timestamps) // 2])
    depth = np.load(town / traverse / "depth" / f"{ts}.npy")
    h, w = depth.shape
    pad = np.pad(depth, 1, mode="edge")
    win = np.stack([pad[i:i + h, j:j + w] for i in range(3) for j in range(3)])
    smooth = (win.max(0) - win.min(0) < 0.05 * np.maximum(depth, 1e-3)) & (win.min(0) > 0)
    rng = np.random.default_rng(0)
    v, u = np.nonzero(smooth)
    pick = rng.choice(len(u), 300, replace=False)
    u, v = u[pick], v[pick]
    k_inv = np.linalg.inv(scene.K)
    rays = (k_inv @ np.stack([u, v, np.ones_like(u)]).astype(np.float64)).T
    unit = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    pose = scene.camera_pose(ts)
    dist, cls = scene.raycast(np.repeat(pose[None, :3, 3], len(u), 0), unit @ pose[:3, :3].T, timestamp_us=ts,
                              return_class=True)
    z = dist * unit[:, 2]
    assert np.abs(z - depth[v, u]).max() < 0.01
    sky = np.nonzero(depth == 0)
    if len(sky[0]):
        s = rng.choice(len(sky[0]), min(50, len(sky[0])), replace=False)
        r2 = (k_inv @ np.stack([sky[1][s], sky[0][s], np.ones(len(s))])).T
        r2 /= np.linalg.norm(r2, axis=1, keepdims=True)
        d2 = scene.raycast(np.repeat(pose[None, :3, 3], len(s), 0), r2 @ pose[:3, :3].T, timestamp_us=ts)
        assert np.all(d2 * r2[:, 2] > scene.far - 1.0)


def test_every_class_appears_in_the_towns(town, renderer):
    seen = set()
    for name in TRAVERSE_NAMES:
        for f in (town / name / "semantic").glob("*.png"):
            seen |= set(np.unique(cv2.imread(str(f), 0)).tolist())
    assert seen == set(SEMANTIC_CLASSES.values())


def test_day_images_carry_texture_below_the_horizon(town):
    cy = intrinsics((64, 128))[1, 2]
    for name in DAY:
        for img in _images(town, name):
            g = _luma(img)[int(np.ceil(cy)) + 1:]
            g = g[: g.shape[0] // 8 * 8, : g.shape[1] // 8 * 8]
            patches = g.reshape(g.shape[0] // 8, 8, -1, 8).swapaxes(1, 2).reshape(-1, 64)
            assert (patches.std(axis=1) >= 2 / 255).mean() >= 0.8


def test_oncoming_cars_moved_into_place_match_cars_built_there():
    from adfa.town.cars import car_solids
    from adfa.town.scene import build_scene
    from adfa.town.solids import Geometry

    scene = build_scene(PROFILES["tiny"], 0, "night-test")
    on = scene.oncoming
    t = next(t for t in on.meet_t if len(on.states(scene.trajectory, t)[2]) >= 2)
    centre, heading, idx = on.states(scene.trajectory, t)
    moved = Geometry(on.solids(scene.trajectory, t, lit=True))
    built = Geometry(car_solids(centre, heading, on.length[idx], np.full(len(idx), 1.8), on.paint[idx],
                                np.ones(len(idx))))
    a, b = moved.cells(), built.cells()
    order_a, order_b = (np.lexsort(c[0][:, :3].T) for c in (a, b))
    cols = [0, 1, 2, 3, 4, 5, 8, 9, 10, 12, 13, 14, 15, 16, 17]  # position, normal, paint, b, material, class
    assert np.allclose(a[0][order_a][:, cols], b[0][order_b][:, cols], atol=1e-4)
    rng = np.random.default_rng(1)
    dirs = rng.normal(size=(400, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    targets = np.concatenate([centre, np.full((len(centre), 1), 0.8)], axis=1)[rng.integers(0, len(centre), 400)]
    origins = targets - dirs * 12.0
    hits = built.raycast(origins, dirs)
    assert np.isfinite(hits).sum() > 300 and np.allclose(moved.raycast(origins, dirs), hits, atol=1e-9)


def test_glare_spreads_each_source_over_the_image_keeping_its_light():
    from adfa.town.lighting import Lights
    from adfa.town.sensor import add_glare

    k = intrinsics((128, 256))
    pose = np.eye(4)  # camera at the origin looking along +z
    src = Lights(np.array([[0.0, 0.0, 40.0]]), np.array([[0.0, 0.0, -1.0]]), np.array([[1.0, 0.5, 0.25]]),
                 np.array([[18.0, 0.0]]), np.ones(1, bool))
    model = SensorModel()
    black = np.zeros((128, 256, 3), np.float32)
    depth = np.zeros((128, 256), np.float32)
    out = add_glare(black, depth, k, pose, src, model)
    flux = src.rgb[0] / 40.0**2 * k[0, 0] * k[1, 1]
    kept = sum(w for s, w in model.glare if 3 * s * 256 < 40)  # halos narrow enough to stay inside the image
    assert np.all(out.sum(axis=(0, 1)) >= kept * flux * 0.999)
    assert np.all(out.sum(axis=(0, 1)) <= sum(w for _, w in model.glare) * flux * 1.001)
    v, u = np.unravel_index(np.argmax(out[..., 0]), depth.shape)
    assert (u, v) == (round(k[0, 2]), round(k[1, 2])), "the core sits on the source's pixel"
    hidden = add_glare(black, np.full_like(depth, 10.0), k, pose, src, model)
    assert not hidden.any(), "a source behind a surface shines no glare"


def test_camera_pose_interpolates_between_frames(town):
    scene = load_scene(town, "day-test")
    a, b = int(scene.timestamps[3]), int(scene.timestamps[4])
    pa, pb, pm = (scene.camera_pose(t)[:3, 3] for t in (a, b, (a + b) // 2))
    assert np.linalg.norm(pb - pa) > 0.3
    assert np.linalg.norm(pm - (pa + pb) / 2) < 0.05
    r = scene.camera_pose(a)[:3, :3]
    assert np.allclose(r.T @ r, np.eye(3)) and r[2, 2] < 0.05, "camera z looks forward, horizontally"


def test_other_seed_gives_other_town():
    from adfa.town.layout import generate_town

    a, b = generate_town(PROFILES["tiny"], 0), generate_town(PROFILES["tiny"], 1)
    assert a.footprints.shape != b.footprints.shape or not np.allclose(a.footprints, b.footprints)
    assert np.allclose(generate_town(PROFILES["tiny"], 0).footprints, a.footprints)


def test_refuses_another_town_and_bad_input(town, tmp_path):
    with pytest.raises(UserError, match="holds another town.*seed 0.*overwrite"):
        make_town(town, profile="tiny", seed=1, progress=False)
    assert [p.name for p in town.glob(".*")] == [LOCK_NAME]
    assert make_town(town, profile="tiny", seed=0, progress=False) == town  # already complete: nothing to do
    with pytest.raises(UserError, match="unknown profile 'huge'"):
        make_town(tmp_path / "x", profile="huge")
    with pytest.raises(UserError, match="multiples of 32"):
        make_town(tmp_path / "y", profile="tiny", size=(60, 128))
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()
    with pytest.raises(UserError, match="town.json"):
        load_scene(tmp_path, "day-ref")
    with pytest.raises(UserError, match="unknown traverse"):
        load_scene(town, "dusk")


def test_no_egl_names_the_debian_packages(monkeypatch, tmp_path):
    import moderngl

    def broken(**kwargs):
        raise Exception("eglGetDisplay failed")

    monkeypatch.setattr(moderngl, "create_standalone_context", broken)
    with pytest.raises(UserError, match="libegl1 libegl-mesa0 libgl1-mesa-dri"):
        make_town(tmp_path / "t", profile="tiny")
    assert not (tmp_path / "t").exists()


def test_killed_traverse_is_not_whole_and_resumes(tmp_path, renderer, monkeypatch):
    from adfa.town import writer
    from adfa.town.scene import build_scene

    scene = build_scene(PROFILES["tiny"], 3, "day-test")
    calls = []
    real = writer.expose

    def dying(*args, **kwargs):
        if len(calls) == 5:
            raise KeyboardInterrupt
        calls.append(1)
        return real(*args, **kwargs)

    class Bar:
        def update(self, n):
            pass

    monkeypatch.setattr(writer, "expose", dying)
    with pytest.raises(KeyboardInterrupt):
        writer._write_traverse(tmp_path, scene, renderer, False, Bar())
    assert not (tmp_path / "day-test").exists() and (tmp_path / ".day-test.partial").is_dir()
    assert len(list((tmp_path / ".day-test.partial" / "depth").glob("*.npy"))) == 5, "rendered frames were written"
    monkeypatch.setattr(writer, "expose", lambda *a, **k: (calls.append(1), real(*a, **k))[1])
    summary = writer._write_traverse(tmp_path, scene, renderer, False, Bar())
    assert len(calls) == len(scene.timestamps), "the rerun rendered only the missing frames"
    assert summary["frames"] == len(scene.timestamps) and (tmp_path / "day-test" / "traverse.json").is_file()
    assert not (tmp_path / ".day-test.partial").exists()


def test_cli_errors_are_clear(tmp_path, capsys):
    from adfa.cli import main

    assert main(["make-town", "--profile", "tiny", "--size", "60", "128", "--out", str(tmp_path / "a")]) == 2
    assert "multiples of 32" in capsys.readouterr().err
    assert main(["make-town", "--profile", "huge", "--out", str(tmp_path / "b")]) == 2
    assert "unknown profile" in capsys.readouterr().err


def test_preview_contact_sheet_and_route_map(town, tmp_path):
    """On a copy: the session's town is shared read-only (a later test compares its files with a fresh render)."""
    import shutil

    copy = shutil.copytree(town, tmp_path / "tiny")
    assert make_town(copy, profile="tiny", seed=0, preview=True, progress=False) == copy
    sheet = cv2.imread(str(copy / "preview.png"))
    route_map = cv2.imread(str(copy / "route-map.png"))
    assert sheet.shape[1] >= 1000 and route_map is not None
    assert sheet.std() > 20, "the sheet shows pictures, not a blank canvas"


def test_demo_profile_drives_2km_of_streets_and_shows_every_class():
    """Issue 2: a route of at least 2 km in the demo profile, and every class in a demo traverse."""
    from adfa.town.pipeline import expose
    from adfa.town.scene import build_scene
    from adfa.town.writer import driven_length

    config = PROFILES["demo"]
    scenes = {name: build_scene(config, 0, name) for name in TRAVERSE_NAMES}
    assert driven_length(list(scenes.values())) >= 2000.0
    demo_renderer = Renderer(config.size, config.far, config.shadow_map)
    try:
        scene = scenes["day-ref"]
        demo_renderer.set_geometry(scene.static)
        seen = set()
        for ts in scene.timestamps[::10]:
            seen |= set(np.unique(expose(demo_renderer, scene, int(ts), sky_for(0, "day-ref", False))
                                  .out.semantic).tolist())
    finally:
        demo_renderer.release()
    assert seen == set(SEMANTIC_CLASSES.values())


def test_bayer_output_is_gbrg_that_the_reader_demosaics_back(town):
    """--bayer writes RobotCar's GBRG mosaic; adfa.data's SDK demosaicing recovers the colours."""
    from adfa.data.images import demosaic
    from adfa.town.sensor import bayer_gbrg

    rgb = _images(town, "day-ref")[3]
    raw = bayer_gbrg(rgb)
    assert raw.shape == rgb.shape[:2] and raw.dtype == np.uint8
    assert np.array_equal(raw[0::2, 0::2], rgb[0::2, 0::2, 1]) and np.array_equal(raw[0::2, 1::2], rgb[0::2, 1::2, 2])
    assert np.array_equal(raw[1::2, 0::2], rgb[1::2, 0::2, 0]) and np.array_equal(raw[1::2, 1::2], rgb[1::2, 1::2, 1])
    colours = np.random.default_rng(0).integers(0, 256, (4, 8, 3)).astype(np.uint8)
    blocks = np.kron(colours, np.ones((16, 16, 1), dtype=np.uint8))  # flat 16x16 colour blocks
    back = demosaic(bayer_gbrg(blocks), "gbrg").astype(int)
    near_edge = np.isin(np.arange(128) % 16, (0, 1, 14, 15))
    keep = ~near_edge[:64, None] & ~near_edge[None, :]
    assert np.abs(back - blocks.astype(int))[keep].max() <= 1


def test_day_twins_repeat_the_night_traverses_by_day(town, tmp_path):
    import shutil

    from adfa.data.resolve import resolve_traverse
    from adfa.town import DAY_TWIN_NAMES

    copy = tmp_path / "tiny"
    shutil.copytree(town, copy)
    assert make_town(copy, profile="tiny", seed=0, progress=False, day_twins=True) == copy
    assert DAY_TWIN_NAMES == tuple(f"{n}-by-day" for n in NIGHT)
    for night in NIGHT:
        twin = copy / f"{night}-by-day"
        info = json.loads((twin / "traverse.json").read_text())
        assert (info["time_of_day"], info["day_twin_of"]) == ("day", night)
        assert (twin / "stereo.timestamps").read_text() == (copy / night / "stereo.timestamps").read_text()
        assert (copy / "splits" / f"{night}-by-day.txt").read_text() == (copy / "splits" / f"{night}.txt").read_text()
        for sub in ("gps/ins.csv", "vo/vo.csv"):  # the same poses and GPS readings
            assert (twin / sub).read_bytes() == (copy / night / sub).read_bytes()
        for f in sorted((copy / night / "depth").glob("*.npy")):  # the same scene, cars included
            assert np.array_equal(np.load(f), np.load(twin / "depth" / f.name))
            sem = f"semantic/{f.stem}.png"
            assert np.array_equal(cv2.imread(str(copy / night / sem)), cv2.imread(str(twin / sem)))
        day_luma = np.mean([_luma(i).mean() for i in _images(copy, twin.name)])
        night_luma = np.mean([_luma(i).mean() for i in _images(copy, night)])
        assert day_luma > 3 * night_luma
    assert json.loads((copy / "town.json").read_text())["traverses"].keys() == set(TRAVERSE_NAMES)
    stamp = (copy / "night-test-by-day" / "traverse.json").stat().st_mtime_ns
    make_town(copy, profile="tiny", seed=0, progress=False, day_twins=True)  # complete: nothing rendered again
    assert (copy / "night-test-by-day" / "traverse.json").stat().st_mtime_ns == stamp
    assert resolve_traverse(copy / "night-test-by-day") == copy / "night-test-by-day"
    with pytest.raises(UserError, match="night-test-by-day"):
        resolve_traverse("dusk-test")


def test_the_town_renders_the_traverses_the_layout_names():
    """Traverse names resolve against `adfa.data.layout` (data never imports the town): the town's specs match."""
    from adfa.data.layout import DAY_TWIN_NAMES, TOWN_TRAVERSES
    from adfa.town.profiles import DAY_TWINS, TRAVERSES

    assert tuple(t.name for t in TRAVERSES) == TOWN_TRAVERSES
    assert tuple(t.name for t in DAY_TWINS) == DAY_TWIN_NAMES


def _street_points(config, spec) -> np.ndarray:
    """(N, 2) points every 2 m along the centreline a traverse drives while it records (no rendering)."""
    from adfa.town.scene import drive

    trajectory = drive(config, 0, spec.name)
    arc = trajectory.arc_at(trajectory.frame_times[[0, -1]])
    x, y, _ = trajectory.centre_at(np.arange(arc[0], arc[1] + 2.0, 2.0))
    return np.stack([x, y], axis=1)


def _nearest(a: np.ndarray, b: np.ndarray) -> float:
    """The smallest distance between a point of `a` and one of `b`."""
    from sklearn.neighbors import KDTree

    return float(KDTree(b).query(a, k=1)[0].min())


@pytest.mark.parametrize("profile", list(PROFILES))
def test_train_test_and_val_streets_lie_apart(profile):
    """No traverse comes within 20 m of a street that a traverse of another region drives: validation shares no
    street with training nor with the test and place-recognition traverses (and test none with training)."""
    config = PROFILES[profile]
    regions = {}
    for spec in TRAVERSES:
        regions.setdefault(spec.region, []).append(_street_points(config, spec))
    regions = {region: np.concatenate(points) for region, points in regions.items()}
    assert set(regions) == {"train", "test", "val"}
    for a, b in (("val", "train"), ("val", "test"), ("test", "train")):
        assert _nearest(regions[a], regions[b]) > 20.0, f"{profile}: {a} and {b} streets meet"


def test_reference_val_split_holds_300_gt_frames_and_300_places():
    """Issue 23: day-val and night-val with >= 300 GT frames each (night-val's split file lists them: moving
    frames, sampled as night-test's are), and >= 300 references at 2 m in day-val-ref."""
    from adfa.data.frame_sampling import sample_by_distance
    from adfa.town.scene import build_scene, drive
    from adfa.town.writer import _split

    config = PROFILES["reference"]
    assert config.val_frames >= 300 and config.night_val_split >= 300
    assert len(_split(build_scene(config, 0, "night-val"), traverse_spec("night-val"))) == config.night_val_split
    ref = drive(config, 0, "day-val-ref")
    positions = np.array([ref.vehicle_pose(t)[:2, 3] for t in ref.frame_times])
    assert len(sample_by_distance(positions, spacing_m=2.0)) >= 300


def test_val_traverses_have_gt_gps_and_their_own_streets(town):
    """The tiny town's val traverses: depth for every frame, GPS, and no position within 20 m of a train or test
    traverse's GPS."""
    from adfa.data import Traverse

    def gps(name):
        return Traverse(town / name).poses("ins")[:, :2, 3]

    val = [t.name for t in TRAVERSES if t.region == "val"]
    assert val == ["day-val", "night-val", "day-val-ref", "night-val-query"]
    others = np.concatenate([gps(t.name) for t in TRAVERSES if t.region != "val"])
    for name in val:
        trav = Traverse(town / name)
        assert len(trav) == getattr(PROFILES["tiny"], traverse_spec(name).frames_field)
        assert all(trav.depth(i).shape == (64, 128) and trav.depth(i).max() > 0 for i in range(len(trav)))
        assert _nearest(gps(name), others) > 20.0
