"""`--preview`: a contact sheet (day, night, depth, semantics of the same poses) and a route map."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from adfa.core.fileio import read_json, save_figure
from adfa.town.classes import class_palette
from adfa.town.lighting import sky_for
from adfa.town.pipeline import frame_rng, render_frame
from adfa.town.profiles import TRAVERSE_NAMES
from adfa.town.scene import load_scene
from adfa.town.sensor import SensorModel

TRAVERSE_COLOURS = {"day-train": "#1f77b4", "night-train": "#17becf", "day-test": "#2ca02c",
                    "night-test": "#d62728", "day-ref": "#ff7f0e", "night-query": "#9467bd",
                    "day-train-2": "#aec7e8", "day-val": "#8c564b", "night-val": "#e377c2", "day-val-ref": "#bcbd22",
                    "night-val-query": "#7f7f7f"}


def depth_colours(depth: np.ndarray, far: float = 80.0) -> np.ndarray:
    """Inverse depth in the magma colour map; black where nothing is hit."""
    import matplotlib

    inv = np.where(depth > 0, 1.0 / np.maximum(depth, 1.0), 0.0)
    rgb = matplotlib.colormaps["magma"](np.clip(inv / inv.max() if inv.max() > 0 else inv, 0, 1))[..., :3]
    rgb[depth <= 0] = 0
    return (rgb * 255).astype(np.uint8)


def contact_sheet(town_dir: Path, traverse: str = "day-ref", columns: int = 4) -> np.ndarray:
    """(4 rows x columns) RGB mosaic: day, night of the same pose, depth, semantics."""
    from adfa.town.renderer import Renderer

    scene = load_scene(town_dir, traverse)
    stamps = scene.timestamps[np.linspace(len(scene.timestamps) * 0.1, len(scene.timestamps) - 1, columns).astype(int)]
    renderer = Renderer(scene.config.size, scene.config.far, scene.config.shadow_map)
    renderer.set_geometry(scene.static)
    palette = class_palette()
    rows = [[], [], [], []]
    for ts in stamps:
        day = render_frame(renderer, scene, int(ts), sky_for(scene.seed, traverse, False), SensorModel(),
                           frame_rng(scene.seed, traverse, ts))
        night = render_frame(renderer, scene, int(ts), sky_for(scene.seed, "night-query", True), SensorModel(),
                             frame_rng(scene.seed, "night-query", ts), blur=scene.config.motion_blur)
        for row, img in zip(rows, (day.rgb, night.rgb, depth_colours(day.depth), palette[day.semantic]),
                            strict=True):
            row.append(img)
    renderer.release()
    gap = 4
    h, w = rows[0][0].shape[:2]
    sheet = np.full((4 * h + 3 * gap, columns * w + (columns - 1) * gap, 3), 255, np.uint8)
    for r, row in enumerate(rows):
        for c, img in enumerate(row):
            sheet[r * (h + gap):r * (h + gap) + h, c * (w + gap):c * (w + gap) + w] = img
    return sheet


def write_preview(town_dir) -> tuple[Path, Path]:
    """Write preview.png (contact sheet) and route-map.png into the town folder."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    town_dir = Path(town_dir)
    sheet = contact_sheet(town_dir)
    scale = max(1, int(np.ceil(1000 / sheet.shape[1])))
    sheet = cv2.resize(sheet, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    labels = ("day", "night, same pose", "depth", "semantics")
    fig, ax = plt.subplots(figsize=(sheet.shape[1] / 100 + 1.2, sheet.shape[0] / 100), dpi=100)
    ax.imshow(sheet, interpolation="nearest")
    ax.set_xticks([])
    step = sheet.shape[0] / 4
    ax.set_yticks([step * (k + 0.5) for k in range(4)], labels)
    for s in ax.spines.values():
        s.set_visible(False)
    fig.tight_layout()
    sheet_path = save_figure(fig, town_dir / "preview.png")

    info = read_json(town_dir / "town.json")
    scenes = {name: load_scene(town_dir, name) for name in TRAVERSE_NAMES}
    towns = {id(scene.town): scene.town for scene in scenes.values()}  # the main and the val district
    fig, ax = plt.subplots(figsize=(9, 6.5), dpi=110)
    for town in towns.values():
        for x0, y0, x1, y1 in town.footprints:
            ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, color="#c8c8c8", lw=0))
    for name, scene in scenes.items():
        pos = np.array([scene.camera_pose(t)[:3, 3] for t in scene.timestamps])
        length = info["traverses"][name]["route_length_m"]
        ax.plot(pos[:, 0], pos[:, 1], color=TRAVERSE_COLOURS[name], lw=2, label=f"{name} ({length:.0f} m)")
        ax.plot(*pos[0, :2], "o", color=TRAVERSE_COLOURS[name], ms=5)
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(f"night town, seed {info['seed']}, profile {info['profile']}: routes (dot = start)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.tight_layout()
    map_path = save_figure(fig, town_dir / "route-map.png", dpi=110)
    return sheet_path, map_path
