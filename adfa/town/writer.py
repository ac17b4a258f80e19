"""`make_town`: render the traverses of a town (`TRAVERSES`; on request also the night ones' day twins) into the
RobotCar layout (docs/architecture.md).

Crash safety: each traverse is written into `.<name>.partial/` (every file atomically, so a rerun resumes
frame by frame) and renamed into place when complete; `town.json` is written last. The folder's identity
(seed, profile, size, version, bayer) is recorded first in `.town-partial.json`; another town's folder is
refused unless `overwrite`.
"""

from __future__ import annotations

import json
import shutil
import zlib
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits  # installed with scikit-learn

from adfa.core.errors import UserError
from adfa.core.fileio import read_json, write_json, write_text
from adfa.core.locks import locked
from adfa.core.paths import default_town_dir
from adfa.data.layout import INS_RATE_HZ, TraverseWriter
from adfa.geometry.robotcar_se3 import se3_to_xyzrpy
from adfa.town.camera import CAMERA_HEIGHT, UTM_ORIGIN, UTM_ZONE, ins_pose_ned
from adfa.town.classes import SEMANTIC_CLASSES
from adfa.town.lighting import sky_for
from adfa.town.pipeline import Shot, develop, expose, frame_rng
from adfa.town.profiles import (
    DAY_TWIN_NAMES,
    DAY_TWINS,
    GENERATOR_VERSION,
    TRAVERSE_NAMES,
    TRAVERSES,
    TownConfig,
    TraverseSpec,
    town_config,
    traverse_spec,
)
from adfa.town.scene import Scene, build_scene
from adfa.town.sensor import SensorModel, bayer_gbrg
from adfa.town.summary import frame_stats, summarise

MANIFEST = ".town-partial.json"
STATIC_STEP_M = 0.05   # frames that moved less than this since the previous frame are static
PREVIEW_FILES = ("preview.png", "route-map.png")
MAX_PENDING = 2        # rendered frames waiting for the sensor/writer thread


def _identity(config: TownConfig, profile: str, seed: int, bayer: bool) -> dict:
    return {"seed": int(seed), "profile": profile, "size": list(config.size), "version": GENERATOR_VERSION,
            "bayer": bool(bayer)}


def _same(info: dict, identity: dict) -> bool:
    return all(info.get(k) == v for k, v in identity.items())


def _describe(info: dict) -> str:
    return ", ".join(f"{k} {info.get(k)!r}" for k in ("seed", "profile", "size", "version", "bayer"))


def _our_entries(out: Path) -> list[Path]:
    traverses = (*TRAVERSE_NAMES, *DAY_TWIN_NAMES)
    names = [*traverses, *(f".{n}.partial" for n in traverses), "splits", "town.json", MANIFEST, *PREVIEW_FILES]
    return [out / n for n in names if (out / n).exists()]


def _remove(paths: list[Path]) -> None:
    for p in paths:
        shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()


def _claim(out: Path, identity: dict, overwrite: bool) -> bool:
    """Prepare `out` for this town; True if it already holds it complete."""
    for name in ("town.json", MANIFEST):
        path = out / name
        if path.exists():
            info = read_json(path)
            if _same(info, identity):
                return name == "town.json"
            if not overwrite:
                raise UserError(f"{out}: holds another town ({_describe(info)}); pass --overwrite to replace it "
                                "or choose another --out")
            _remove(_our_entries(out))
            break
    else:
        found = _our_entries(out)
        if found and not overwrite:
            raise UserError(f"{out}: holds {found[0].name} but no town.json; pass --overwrite to replace it")
        _remove(found)
    write_json(out / MANIFEST, identity)
    return False


def make_town(out=None, profile: str = "demo", seed: int = 0, size=None, bayer: bool = False,
              overwrite: bool = False, preview: bool = False, progress: bool = True, lidar: bool = False,
              day_twins: bool = False, wait: bool = False) -> Path:
    """Render the whole town (every traverse of `TRAVERSES`) into `out` (default: the data folder's
    town-<profile>); with `lidar`, also simulated lms_front scans (`adfa.town.lidar.add_lidar`); with `day_twins`,
    also each night traverse by day (`DAY_TWIN_NAMES`, added to a complete town too). `out` is locked while it is
    written (`adfa.core.locks`; `wait` for another writer rather than stop)."""
    config = town_config(profile, size)
    out = Path(out) if out is not None else default_town_dir(profile)
    if out.exists() and not out.is_dir():
        raise UserError(f"{out}: exists and is not a folder")
    with locked(out, wait=wait):
        return _make_town(out, config, profile, seed, bayer, overwrite, preview, progress, lidar, day_twins)


def _make_town(out: Path, config: TownConfig, profile: str, seed: int, bayer: bool, overwrite: bool, preview: bool,
               progress: bool, lidar: bool, day_twins: bool) -> Path:
    identity = _identity(config, profile, seed, bayer)
    complete = (out / "town.json").exists() and _same(read_json(out / "town.json"), identity)
    twins = [t for t in DAY_TWINS if day_twins and not (out / t.name / "traverse.json").exists()]
    renderer = None
    if not complete or twins:
        from adfa.town.renderer import Renderer

        renderer = Renderer(config.size, config.far, config.shadow_map)  # fails early without EGL
    if not _claim(out, identity, overwrite):
        scenes = _write_traverses(out, config, seed, TRAVERSES, renderer, bayer, progress, "night town")
        summaries = {name: read_json(out / name / "traverse.json")["summary"] for name in scenes}
        driven = driven_length(list(scenes.values()))
        frames = sum(getattr(config, t.frames_field) for t in TRAVERSES)
        write_json(out / "town.json", {**identity, "fps": config.fps, "frames": frames,
                                       "driven_street_length_m": round(driven, 1),
                                       "utm": {"zone": UTM_ZONE, "origin_northing": UTM_ORIGIN[0],
                                               "origin_easting": UTM_ORIGIN[1]},
                                       "semantic_classes": SEMANTIC_CLASSES, "traverses": summaries})
        (out / MANIFEST).unlink(missing_ok=True)
    if twins:
        _write_traverses(out, config, seed, twins, renderer, bayer, progress, "day twins")
    if renderer is not None:
        renderer.release()
    if preview and not all((out / f).exists() for f in PREVIEW_FILES):
        from adfa.town.preview import write_preview
        write_preview(out)
    if lidar:
        from adfa.town.lidar import add_lidar
        add_lidar(out, progress)
    return out


def _write_traverses(out: Path, config: TownConfig, seed: int, specs, renderer, bayer: bool, progress: bool,
                     desc: str) -> dict[str, Scene]:
    """Render the traverses of `specs` not yet complete in `out`, and their split files; returns their scenes."""
    from tqdm import tqdm

    scenes = {spec.name: build_scene(config, seed, spec.name) for spec in specs}
    total = sum(len(scene.timestamps) for scene in scenes.values())
    with tqdm(total=total, unit="frame", desc=desc, disable=not progress, dynamic_ncols=True) as bar:
        for spec in specs:
            bar.set_description(spec.name)
            scene = scenes[spec.name]
            if (out / spec.name / "traverse.json").exists():
                bar.update(len(scene.timestamps))
                continue
            _write_traverse(out, scene, renderer, bayer, bar)
    for spec in specs:
        split = _split(scenes[spec.name], traverse_spec(spec.scene_key))  # a day twin lists its night one's frames
        write_text(out / "splits" / f"{spec.name}.txt", "".join(f"{t}\n" for t in split))
    return scenes


def _write_frame(shot: Shot, model: SensorModel, rng, blur: bool, bayer: bool, writer: TraverseWriter) -> dict:
    """The sensor part of a frame and its files (numpy, OpenCV and I/O only: runs beside the renderer)."""
    frame = develop(shot, model, rng, blur)
    stamp = shot.timestamp_us
    writer.write_image(stamp, bayer_gbrg(frame.rgb) if bayer else frame.rgb)
    writer.write_semantic(stamp, frame.semantic)
    writer.write_depth(stamp, frame.depth)
    return {"timestamp": stamp, "exposure_s": frame.exposure_s, "gain": frame.gain,
            **frame_stats(frame.rgb, frame.clean)}


def _frame_files(writer: TraverseWriter, stamp: int) -> tuple[Path, ...]:
    return writer.image_path(stamp), writer.depth_path(stamp), writer.semantic_path(stamp)


def _write_traverse(out: Path, scene: Scene, renderer, bayer: bool, bar) -> dict:
    tmp = out / f".{scene.traverse}.partial"
    writer = TraverseWriter(tmp)
    renderer.set_geometry(scene.static)
    sky = sky_for(scene.seed, scene.traverse, scene.night)
    model = SensorModel()
    log = tmp / ".frames.jsonl"
    done = {}
    if log.exists():
        for line in log.read_text().splitlines():
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:  # a line cut short by a kill
                continue
            done[rec["timestamp"]] = rec
    stats = {}
    pending: deque = deque()
    # The renderer (this thread and llvmpipe's) and one thread for the sensor model and the files overlap;
    # BLAS stays single-threaded (its threads would only contend for the same cores).
    with log.open("a") as log_file, ThreadPoolExecutor(1) as pool, threadpool_limits(1, user_api="blas"):

        def finish():
            rec = pending.popleft().result()
            log_file.write(json.dumps(rec) + "\n")
            log_file.flush()
            stats[rec["timestamp"]] = rec
            bar.update(1)

        try:
            for ts in scene.timestamps:
                ts = int(ts)
                if ts in done and all(f.exists() for f in _frame_files(writer, ts)):
                    stats[ts] = done[ts]
                    bar.update(1)
                    continue
                shot = expose(renderer, scene, ts, sky)
                pending.append(pool.submit(_write_frame, shot, model, frame_rng(scene.seed, scene.traverse, ts),
                                           scene.config.motion_blur, bayer, writer))
                while len(pending) > MAX_PENDING:
                    finish()
        finally:  # frames already rendered are written and logged, also when interrupted
            while pending:
                finish()
    stats = [stats[int(t)] for t in scene.timestamps]
    writer.write_timestamps(scene.timestamps, chunks=1)
    writer.write_ins(*ins_track(scene), utm_zone=UTM_ZONE)
    writer.write_vo(scene.timestamps, [scene.vehicle_pose(t) for t in scene.timestamps])
    pos = np.array([scene.camera_pose(t)[:3, 3] for t in scene.timestamps])
    steps = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    summary = summarise(stats, float(steps.sum()), int((steps < STATIC_STEP_M).sum()), scene.night)
    writer.write_info({
        "traverse": scene.traverse, "K": scene.K.tolist(), "size": list(scene.config.size), "seed": scene.seed,
        "version": GENERATOR_VERSION, "time_of_day": "night" if scene.night else "day", "fps": scene.config.fps,
        "bayer": "gbrg" if bayer else None, "camera_height_m": CAMERA_HEIGHT, "semantic_classes": SEMANTIC_CLASSES,
        "depth": "float32 metres, camera z, 0 where nothing is hit", "summary": summary,
        "day_twin_of": traverse_spec(scene.traverse).poses_of or None})
    log.unlink()
    final = out / scene.traverse
    tmp.rename(final)
    return summary


def gps_offset(scene: Scene, t: np.ndarray) -> np.ndarray:
    """(N, 3) NED GPS error: a per-traverse bias of about 1 m plus a slow wander (periods 10-30 min), so relative
    positions over +-10 s stay within a few centimetres."""
    rng = np.random.default_rng([scene.seed, zlib.crc32(scene.scene_key.encode()), 99])
    bias = rng.normal(0.0, [0.8, 0.8, 0.4])
    periods = rng.uniform(600.0, 1800.0, (3, 3))
    phases = rng.uniform(0, 2 * np.pi, (3, 3))
    amp = np.array([0.25, 0.25, 0.1])
    wander = np.sin(2 * np.pi * t[:, None, None] / periods[None] + phases[None]).sum(axis=2) / 3
    return bias[None] + amp[None] * wander


def ins_track(scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(stamps, ned, rpy, velocity) of gps/ins.csv at 50 Hz from the first frame to 1 s after the last: INS pose
    = vehicle pose x SE3(INS_EXTRINSICS), in NED UTM zone 30U, with GPS noise on the position."""
    ts0, ts1 = int(scene.timestamps[0]), int(scene.timestamps[-1]) + 1_000_000
    stamps = np.arange(ts0, ts1 + 1, int(1e6 / INS_RATE_HZ), dtype=np.int64)
    poses = np.array([ins_pose_ned(scene.vehicle_pose(t)) for t in stamps])
    noise = gps_offset(scene, scene.trajectory.seconds(stamps))
    ned = poses[:, :3, 3] + noise + np.array([UTM_ORIGIN[0], UTM_ORIGIN[1], 0.0])
    velocity = np.gradient(poses[:, :3, 3], 1.0 / INS_RATE_HZ, axis=0)
    rpy = np.array([se3_to_xyzrpy(pose)[3:] for pose in poses])
    return stamps, ned, rpy, velocity


def _split(scene: Scene, spec: TraverseSpec) -> np.ndarray:
    """All frames, except where `spec` names a split size (night-test, night-val): a random sample of that many
    moving frames (the paper's 498-frame test list)."""
    ts = scene.timestamps
    if not spec.split_field:
        return ts
    pos = np.array([scene.camera_pose(t)[:3, 3] for t in ts])
    moving = np.nonzero(np.linalg.norm(np.diff(pos, axis=0), axis=1) >= STATIC_STEP_M)[0] + 1
    moving = moving[moving < len(ts) - 1]
    rng = np.random.default_rng([scene.seed, 498])
    pick = rng.choice(moving, size=min(getattr(scene.config, spec.split_field), len(moving)), replace=False)
    return ts[np.sort(pick)]


def driven_length(scenes: list[Scene], cell: float = 5.0) -> float:
    """Length of distinct streets driven by all traverses (5 m cells along the route)."""
    cells = set()
    for sc in scenes:
        s = sc.trajectory.arc_at(sc.trajectory.frame_times)
        samples = np.arange(s[0], s[-1], 1.0)
        x, y, _ = sc.trajectory.centre_at(samples)
        cells |= set(zip(np.floor(x / cell).astype(int).tolist(), np.floor(y / cell).astype(int).tolist(),
                         strict=True))
    return len(cells) * cell
