"""One frame from pose to pixels: lights, render, motion blur, glare, vignetting, exposure, noise.

Two steps, so that a writer can overlap them: `expose` holds every OpenGL call (the thread owning the
context), `develop` is numpy/OpenCV only (the optics and the sensor) and may run in another thread.
"""

from __future__ import annotations

import dataclasses
import zlib

import numpy as np

from adfa.town.lighting import Lights, Sky, frame_lights, glare_sources
from adfa.town.renderer import Renderer, RenderOutput
from adfa.town.sensor import SensorModel, add_glare, capture, motion_blur, vignetting
from adfa.town.solids import Geometry


@dataclasses.dataclass
class Frame:
    rgb: np.ndarray       # (H, W, 3) uint8 sRGB as written
    clean: np.ndarray     # (H, W, 3) float32 the same without noise or quantisation, in [0, 1]
    depth: np.ndarray     # (H, W) float32 camera z, metres
    semantic: np.ndarray  # (H, W) uint8
    exposure_s: float
    gain: float


@dataclasses.dataclass
class Shot:
    """A rendered frame before the optics and the sensor."""

    scene: object
    timestamp_us: int
    sky: Sky
    lights: Lights
    t_world_camera: np.ndarray
    out: RenderOutput


def frame_rng(seed: int, traverse: str, timestamp_us: int) -> np.random.Generator:
    return np.random.default_rng([seed, zlib.crc32(traverse.encode()), int(timestamp_us) & 0xFFFFFFFF,
                                  int(timestamp_us) >> 32])


def expose(renderer: Renderer, scene, timestamp_us: int, sky: Sky) -> Shot:
    """Render `scene` at `timestamp_us` under `sky` (day or night): the OpenGL part of a frame."""
    t_wv = scene.vehicle_pose(timestamp_us)
    t_wc = scene.camera_pose(timestamp_us)
    lights = frame_lights(scene, timestamp_us, t_wv, sky.night)
    moving = scene.oncoming.solids(scene.trajectory, scene.seconds(timestamp_us), lit=sky.night)
    out = renderer.render(t_wc, scene.K, sky, lights, Geometry(moving) if moving else None)
    return Shot(scene, timestamp_us, sky, lights, t_wc, out)


def develop(shot: Shot, model: SensorModel, rng: np.random.Generator, blur: bool = True) -> Frame:
    """The camera `model` looking at a rendered shot: motion blur over the exposure, glare, vignetting, noise."""
    scene, out, t_wc, ts = shot.scene, shot.out, shot.t_world_camera, shot.timestamp_us
    radiance = out.radiance
    t_exp, gain = model.auto_exposure(radiance)
    if blur and t_exp > 0.01:
        inv = np.linalg.inv(t_wc)
        offsets = (np.arange(model.blur_samples) / (model.blur_samples - 1) - 0.5) * t_exp * 1e6
        poses = [inv @ scene.camera_pose(ts + dt) for dt in offsets]
        if not all(np.allclose(p, np.eye(4), atol=1e-9) for p in poses):  # a standing car does not blur
            radiance = motion_blur(radiance, out.depth, scene.K, poses)
    if shot.sky.night:
        radiance = add_glare(radiance, out.depth, scene.K, t_wc, glare_sources(scene, ts, shot.lights), model)
    radiance = radiance * vignetting(out.depth.shape, scene.K)
    rgb, clean = capture(radiance, t_exp, gain, model, rng)
    return Frame(rgb, clean, out.depth, out.semantic, t_exp, gain)


def render_frame(renderer: Renderer, scene, timestamp_us: int, sky: Sky, model: SensorModel,
                 rng: np.random.Generator, blur: bool = True) -> Frame:
    """Render `scene` at `timestamp_us` under `sky` (day or night) through the camera `model`."""
    return develop(expose(renderer, scene, timestamp_us, sky), model, rng, blur)
