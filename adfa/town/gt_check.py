"""Laser ground truth of night-town traverses against the rendered depth (docs/results/gt_agreement.md).

    python -m adfa.town.gt_check --town DIR [--traverses night-train,night-test] [--report FILE]

For each traverse the simulated LMS-151 is run again without the oncoming cars (a static scene: accumulated
scans smear anything that moves, so the agreement is measured on static scenes) into a scratch copy of the
traverse; its scans are exported with `export_gt` under each ground-truth method and both pose sources, and
compared with depth/ at the pixels the laser covers where no oncoming car stands in front of the rendered
surface. Reported: share of covered pixels within 2% and 5% relative error, coverage (share of all pixels
with laser GT), and the 2% share per semantic class. Frames are those with at least `--ahead-s` seconds of
scans after them: the push-broom laser sweeps the street only when the car gets there, so the last frames of
a traverse have no laser GT ahead of them.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np

from adfa.core.errors import UserError
from adfa.data.laser import Visibility

POSES = ("vo", "ins")
TARGET_WITHIN_2PCT = 0.95


def methods(vantage_m: float) -> dict[str, dict]:
    """The ground-truth methods compared: export_gt keyword arguments by name."""
    return {
        "sdk": {"pixel_rule": "nearest"},
        "centre": {"pixel_rule": "centre"},
        "visibility": {"pixel_rule": "centre", "visibility": Visibility()},
        "visibility+vantage": {"pixel_rule": "centre", "visibility": Visibility(), "max_vantage_m": vantage_m},
    }


def static_laser_copy(town: Path, name: str, scratch: Path) -> Path:
    """`scratch/name`: the traverse's files linked, plus lms_front scans of the scene without oncoming cars."""
    from adfa.data.bad_input import Problems
    from adfa.data.layout import LASER, timestamps_file
    from adfa.data.timestamps import read_timestamps
    from adfa.town.lidar import simulate_traverse
    from adfa.town.scene import load_scene

    source = town / name
    folder = scratch / name
    folder.mkdir(parents=True)
    for entry in source.iterdir():
        if not entry.name.startswith(LASER):
            os.symlink(entry.resolve(), folder / entry.name)
    stamps, chunks = read_timestamps(source / timestamps_file("stereo"), Problems(None))
    simulate_traverse(load_scene(town, name), folder, stamps, chunks, progress=False, moving=False)
    return folder


def static_pixels(scene, traverse, i: int, depth: np.ndarray) -> np.ndarray:
    """(H, W) True where no oncoming car is in front of (or at) the rendered surface of frame i; rays are cast
    only inside the image box of the cars' vertices (all of the image when a car reaches behind the camera)."""
    from adfa.town import solids

    stamp = int(traverse.timestamps[i])
    moving = scene.moving_solids(stamp)
    static = np.ones(depth.shape, dtype=bool)
    if not moving:
        return static
    cars = solids.Geometry(moving)
    h, w = depth.shape
    k = traverse.intrinsics()
    pose = scene.camera_pose(stamp)
    vertices = np.concatenate([b.vertices[..., :3].reshape(-1, 3) for b in moving]).astype(np.float64)
    corners = np.linalg.inv(pose)[:3] @ np.vstack([vertices.T, np.ones(len(vertices))])
    rows, cols = slice(0, h), slice(0, w)
    if corners[2].min() > 0.1:
        u, v = (k @ corners)[:2] / corners[2]
        cols = slice(int(np.clip(np.floor(u.min()), 0, w)), int(np.clip(np.ceil(u.max()) + 1, 0, w)))
        rows = slice(int(np.clip(np.floor(v.min()), 0, h)), int(np.clip(np.ceil(v.max()) + 1, 0, h)))
    v, u = np.mgrid[rows, cols].astype(np.float64)
    if not u.size:
        return static
    rays = np.linalg.solve(k, np.stack([u.ravel(), v.ravel(), np.ones(u.size)]))
    lengths = np.linalg.norm(rays, axis=0)
    dirs = (pose[:3, :3] @ (rays / lengths)).T
    z = (cars.raycast(np.repeat(pose[None, :3, 3], u.size, axis=0), dirs) / lengths).reshape(u.shape)
    static[rows, cols] = ~(np.isfinite(z) & (z <= depth[rows, cols] * 1.01 + 0.05))
    return static


def check_frames(traverse, laser_stamps: np.ndarray, ahead_s: float) -> np.ndarray:
    """Indices of the frames with at least ahead_s seconds of scans after them."""
    frames = np.nonzero(traverse.timestamps <= laser_stamps[-1] - int(ahead_s * 1e6))[0]
    if not len(frames):
        raise UserError(f"{traverse.path}: no frame has {ahead_s} s of laser scans after it; lower --ahead-s")
    return frames


def agreement(gt: np.ndarray, depth: np.ndarray, mask: np.ndarray, semantic: np.ndarray | None,
              class_names: dict[int, str]) -> dict:
    """Shares of covered pixels (gt > 0, depth > 0, mask) within 2% / 5%, coverage, 2% share per class."""
    covered = (gt > 0) & (depth > 0) & mask
    rel = np.abs(gt[covered] - depth[covered]) / depth[covered]
    out = {"pixels": int(covered.sum()), "within_2pct": float((rel < 0.02).mean()) if covered.any() else 0.0,
           "within_5pct": float((rel < 0.05).mean()) if covered.any() else 0.0,
           "coverage": float((gt > 0).mean()), "classes": {}}
    if semantic is not None:
        ids = semantic[covered]
        for cid in np.unique(ids):
            pick = ids == cid
            out["classes"][class_names.get(int(cid), str(int(cid)))] = (int(pick.sum()),
                                                                        float((rel[pick] < 0.02).mean()))
    return out


def check_traverse(town: Path, name: str, scratch: Path, ahead_s: float = 1.5, vantage_m: float = 15.0,
                   window_us: float = 1e7, method_names=None) -> dict:
    """{(method, poses): agreement} on the static scene of one traverse for the methods named (default all),
    plus "frames" (checked), "of" (in the traverse) and "static_share" (of their pixels)."""
    import cv2

    from adfa.data.bad_input import Problems
    from adfa.data.ground_truth import export_gt
    from adfa.data.timestamps import read_timestamps
    from adfa.data.traverse import Traverse
    from adfa.town.scene import load_scene

    folder = static_laser_copy(town, name, scratch)
    traverse = Traverse(folder)
    laser_stamps, _ = read_timestamps(folder / "lms_front.timestamps", Problems(None))
    frames = check_frames(traverse, laser_stamps, ahead_s)
    scene = load_scene(town, name)
    depth = np.stack([traverse.depth(int(i)) for i in frames])
    mask = np.stack([static_pixels(scene, traverse, int(i), d) for i, d in zip(frames, depth, strict=True)])
    semantic_dir = folder / "semantic"
    semantic = None
    if semantic_dir.is_dir():
        semantic = np.stack([cv2.imread(str(semantic_dir / f"{traverse.timestamps[i]}.png"), cv2.IMREAD_UNCHANGED)
                             for i in frames])
    class_names = {v: k for k, v in (traverse.info or {}).get("semantic_classes", {}).items()}
    results = {"frames": len(frames), "of": len(traverse), "static_share": float(mask.mean())}
    for method, kwargs in methods(vantage_m).items():
        if method_names is not None and method not in method_names:
            continue
        for poses in POSES:
            out = scratch / f"{name}-{method}-{poses}.npz"
            export_gt(traverse, out, stamps=traverse.timestamps[frames], source="lidar", poses=poses,
                      window_us=window_us, progress=False, **kwargs)
            with np.load(out, allow_pickle=False) as data:
                results[method, poses] = agreement(data["depth"], depth, mask, semantic, class_names)
    return results


def report(town: Path, names: list[str], results: dict[str, dict], ahead_s: float, vantage_m: float) -> str:
    """Markdown tables of the results of `check_traverse` per traverse."""
    lines = [f"Town `{town}`; frames with >= {ahead_s} s of scans after them; static scene (laser without "
             "oncoming cars, pixels without them); `visibility` = `Visibility()` defaults "
             f"{Visibility()}; vantage = scans within {vantage_m} m of the camera.", "",
             "| traverse | frames | method | poses | within 2% | within 5% | coverage | 2% share by class (pixels) |",
             "|---|---|---|---|---|---|---|---|"]
    for name in names:
        res = results[name]
        for key, row in res.items():
            if not isinstance(key, tuple):
                continue
            method, poses = key
            classes = ", ".join(f"{c} {share:.2f} ({n})" for c, (n, share) in sorted(row["classes"].items()))
            share = f"{100 * row['within_2pct']:.1f}%"
            if row["within_2pct"] >= TARGET_WITHIN_2PCT:
                share = f"**{share}**"
            lines.append(f"| {name} | {res['frames']}/{res['of']} | {method} | {poses} | {share} | "
                         f"{100 * row['within_5pct']:.1f}% | {100 * row['coverage']:.1f}% | {classes} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    from adfa.core.fileio import write_text

    parser = argparse.ArgumentParser(prog="python -m adfa.town.gt_check", description=__doc__.split("\n")[0])
    parser.add_argument("--town", required=True, help="a rendered night town (adfa make-town --out DIR)")
    parser.add_argument("--traverses", default="night-train,night-test,night-query,day-train,day-test,day-ref",
                        help="comma-separated traverse names")
    parser.add_argument("--ahead-s", type=float, default=1.5, help="frames need this many seconds of scans after")
    parser.add_argument("--vantage-m", type=float, default=15.0, help="max vantage distance of the vantage method")
    parser.add_argument("--report", help="also write the Markdown tables to this file")
    args = parser.parse_args(argv)
    town = Path(args.town)
    names = [n for n in args.traverses.split(",") if n]
    try:
        if not (town / "town.json").exists():
            raise UserError(f"{town}: no town.json (render one with adfa make-town)")
        missing = [n for n in names if not (town / n).is_dir()]
        if missing:
            raise UserError(f"{town / missing[0]}: traverse not found")
        results = {}
        with tempfile.TemporaryDirectory() as scratch:
            for name in names:
                results[name] = check_traverse(town, name, Path(scratch), args.ahead_s, args.vantage_m)
    except UserError as err:
        parser.error(str(err))
    text = report(town, names, results, args.ahead_s, args.vantage_m)
    print(text)
    if args.report:
        write_text(args.report, text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
