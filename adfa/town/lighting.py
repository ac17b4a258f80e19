"""Day and night illumination: sun and sky, night ambient (<= 5% of day), lamps, ego and oncoming headlights.

Point lights have radiant intensity I(w) = rgb * mix(floor, 1, max(w.dir, 0)^p) and inverse-square falloff.
Street lamps point down with a broad lobe; headlights are narrow beams.
"""

from __future__ import annotations

import dataclasses
import zlib

import numpy as np

from adfa.town.camera import CAMERA_HEIGHT
from adfa.town.cars import HEADLIGHT, HEADLIGHT_EXPONENT, HEADLIGHT_HEIGHT, HEADLIGHT_INTENSITY

MAX_LIGHTS = 16        # point lights per frame (uniform arrays of the main shader)
NIGHT_AMBIENT = 0.0005  # share of the day's sky light left at night (at most 5%: night frames stay dark)
LAMP_SHAPE = (1.5, 0.05)
LAMP_GLARE_SHAPE = (1.5, 0.35)  # seen from the side, a lamp's diffuser outshines the light it sheds
LAMP_RANGE = 50.0       # lamps farther than this from the camera do not light the frame (faded in 15 m)


@dataclasses.dataclass(frozen=True)
class Sky:
    night: bool
    sun_dir: tuple[float, float, float]
    sun_rgb: tuple[float, float, float]
    sky_rgb: tuple[float, float, float]
    ground_rgb: tuple[float, float, float]
    ambient: float


def sky_for(seed: int, traverse: str, night: bool) -> Sky:
    """The sun of a day traverse (azimuth and elevation from the seed) or the night sky."""
    rng = np.random.default_rng([seed, zlib.crc32(traverse.encode()), 5])
    azimuth, elevation = rng.uniform(0, 2 * np.pi), rng.uniform(np.radians(18), np.radians(48))
    sun = (np.cos(elevation) * np.sin(azimuth), np.cos(elevation) * np.cos(azimuth), np.sin(elevation))
    return Sky(night, tuple(float(v) for v in sun), (3.0, 2.85, 2.55), (0.50, 0.62, 0.85), (0.20, 0.19, 0.17),
               NIGHT_AMBIENT if night else 1.0)


@dataclasses.dataclass
class Lights:
    pos: np.ndarray    # (L, 3)
    dir: np.ndarray    # (L, 3) unit beam axes
    rgb: np.ndarray    # (L, 3) intensity on the axis
    shape: np.ndarray  # (L, 2) lobe exponent, floor
    glare: np.ndarray  # (L,) bool: visible as a glare source (not the ego headlights)

    def __len__(self) -> int:
        return len(self.pos)

    def first(self, n: int) -> Lights:
        return Lights(self.pos[:n], self.dir[:n], self.rgb[:n], self.shape[:n], self.glare[:n])


def ego_headlights(t_world_vehicle: np.ndarray) -> Lights:
    """Two dipped beams 1.9 m ahead of the camera, 0.7 m either side, pitched 1.5 degrees down."""
    down = CAMERA_HEIGHT - HEADLIGHT_HEIGHT
    local = np.array([[1.9, -0.7, down, 1.0], [1.9, 0.7, down, 1.0]])
    pos = (t_world_vehicle @ local.T).T[:, :3]
    axis = t_world_vehicle[:3, :3] @ np.array([np.cos(0.026), 0.0, np.sin(0.026)])
    return Lights(pos, np.repeat(axis[None], 2, 0), np.repeat(HEADLIGHT[None] * HEADLIGHT_INTENSITY, 2, 0),
                  np.repeat([[HEADLIGHT_EXPONENT, 0.0]], 2, 0), np.zeros(2, bool))


def frame_lights(scene, timestamp_us: int, t_world_vehicle: np.ndarray, night: bool) -> Lights:
    """The lights of one night frame: ego and oncoming headlights, then the nearest lamps (up to MAX_LIGHTS)."""
    if not night:
        return Lights(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2)), np.zeros(0, bool))
    ego = ego_headlights(t_world_vehicle)
    on_pos, on_dir = scene.oncoming.headlights(scene.trajectory, scene.seconds(timestamp_us))
    cam = t_world_vehicle[:3, 3]
    lamps, colour = scene.town.lamps, scene.town.lamp_colour
    dist = np.linalg.norm(lamps - cam, axis=1)
    budget = MAX_LIGHTS - len(ego) - len(on_pos)
    order = np.argsort(dist)[:max(budget, 0)]
    order = order[dist[order] < LAMP_RANGE]
    fade = np.clip((LAMP_RANGE - dist[order]) / 15.0, 0.0, 1.0)[:, None]
    n_on, n_l = len(on_pos), len(order)
    return Lights(
        np.concatenate([ego.pos, on_pos, lamps[order]]),
        np.concatenate([ego.dir, on_dir, np.repeat([[0.0, 0.0, -1.0]], n_l, 0)]),
        np.concatenate([ego.rgb, np.repeat(HEADLIGHT[None] * HEADLIGHT_INTENSITY, n_on, 0), colour[order] * fade]),
        np.concatenate([ego.shape, np.repeat([[HEADLIGHT_EXPONENT, 0.0]], n_on, 0), np.repeat([LAMP_SHAPE], n_l, 0)]),
        np.concatenate([ego.glare, np.ones(n_on, bool), np.ones(n_l, bool)]),
    )


def glare_sources(scene, timestamp_us: int, lights: Lights) -> Lights:
    """Every light that may shine into the camera: all lamps within the render distance (not only those
    lighting the frame) and the oncoming headlights."""
    cam = scene.camera_pose(timestamp_us)[:3, 3]
    lamps = scene.town.lamps
    near = np.linalg.norm(lamps - cam, axis=1) < scene.far
    keep = lights.glare & (lights.shape[:, 0] == HEADLIGHT_EXPONENT)
    n = int(near.sum())
    return Lights(np.concatenate([lights.pos[keep], lamps[near]]),
                  np.concatenate([lights.dir[keep], np.repeat([[0.0, 0.0, -1.0]], n, 0)]),
                  np.concatenate([lights.rgb[keep], scene.town.lamp_colour[near]]),
                  np.concatenate([lights.shape[keep], np.repeat([LAMP_GLARE_SHAPE], n, 0)]),
                  np.ones(int(keep.sum()) + n, bool))
