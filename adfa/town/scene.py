"""One traverse's scene: the static town, that traverse's parked and oncoming cars, and its trajectory.

`build_scene(config, seed, traverse)` is deterministic; `load_scene(town_dir, traverse)` rebuilds the scene of a
written town from its town.json.
"""

from __future__ import annotations

import zlib
from functools import lru_cache
from pathlib import Path

import numpy as np

from adfa.core.errors import UserError
from adfa.core.fileio import read_json
from adfa.town import solids
from adfa.town.camera import camera_from_vehicle, intrinsics
from adfa.town.cars import Oncoming, parked_cars
from adfa.town.layout import District, Town, district, district_town
from adfa.town.profiles import GENERATOR_VERSION, TownConfig, town_config, traverse_spec
from adfa.town.trajectory import LANE_OFFSET, Trajectory, plan, random_route

MAX_CRUISE = 13.0


def _key(*parts) -> list[int]:
    return [zlib.crc32(str(p).encode()) for p in parts]


@lru_cache(maxsize=4)
def cached_town(place: District, seed: int) -> Town:
    """The static town of a district (the traverses of a district share it, whatever their image size)."""
    return district_town(place, seed)


def drive(config: TownConfig, seed: int, traverse: str) -> Trajectory:
    """The ego car's drive of `traverse`: its route through its region and the timed trajectory along it (no cars,
    no rendering: cheap)."""
    spec = traverse_spec(traverse)
    town = cached_town(district(config, spec.district), seed)
    n_frames = getattr(config, spec.frames_field)
    route_rng = np.random.default_rng(_key(seed, "route", spec.route))
    route = random_route(town, spec.region, route_rng, n_frames / config.fps * MAX_CRUISE + 60.0)
    rng = np.random.default_rng(_key(seed, "drive", spec.scene_key))  # a day twin drives as its night one
    cruise = rng.uniform(9.0, MAX_CRUISE)
    lane = LANE_OFFSET + rng.uniform(-0.3, 0.3)
    trajectory = plan(town, route, n_frames, config.fps, rng, spec.start_us, cruise, lane)
    if trajectory is None:  # cannot happen: the route is long enough at the highest cruise speed
        raise RuntimeError(f"route of {traverse} too short for {n_frames} frames")
    return trajectory


class Scene:
    """A traverse of the night town: geometry, cars and true camera poses."""

    def __init__(self, config: TownConfig, seed: int, traverse: str):
        spec = traverse_spec(traverse)
        self.config, self.seed, self.traverse, self.night = config, seed, traverse, spec.night
        self.town = cached_town(district(config, spec.district), seed)
        self.scene_key = key = spec.scene_key  # a day twin drives, meets the cars and has the GPS of its night one
        self.trajectory = drive(config, seed, traverse)
        self.timestamps = self.trajectory.timestamps
        parked = parked_cars(self.town, np.random.default_rng(_key(seed, "parked", key)))
        self.static = solids.Geometry(self.town.geometry.batches + parked)
        self.oncoming = Oncoming.sample(np.random.default_rng(_key(seed, "oncoming", key)),
                                        float(self.trajectory.frame_times[-1]), config.oncoming_interval_s)
        self.K = intrinsics(config.size)

    @property
    def far(self) -> float:
        return self.config.far

    def seconds(self, timestamp_us) -> float:
        return float(self.trajectory.seconds(timestamp_us))

    def vehicle_pose(self, timestamp_us) -> np.ndarray:
        """4x4 T_world_vehicle (ENU world; RobotCar vehicle axes x forward, y right, z down)."""
        return self.trajectory.vehicle_pose(self.seconds(timestamp_us))

    def camera_pose(self, timestamp_us) -> np.ndarray:
        """4x4 T_world_camera, camera axes x right, y down, z forward: the true pose at any time."""
        return camera_from_vehicle(self.vehicle_pose(timestamp_us))

    def moving_solids(self, timestamp_us) -> list[solids.SolidBatch]:
        return self.oncoming.solids(self.trajectory, self.seconds(timestamp_us), lit=self.night)

    def raycast(self, origins, directions, timestamp_us=None, max_distance: float = np.inf,
                return_class: bool = False):
        """Distance (N,) along unit rays to the nearest solid, inf on a miss; the oncoming cars are included
        where `timestamp_us` says when. With return_class, also the semantic class ids (255 on a miss)."""
        dist, cls = self.static.raycast(origins, directions, max_distance, return_class=True)
        if timestamp_us is not None:
            moving = self.moving_solids(timestamp_us)
            if moving:
                d2, c2 = solids.Geometry(moving).raycast(origins, directions, max_distance, return_class=True)
                closer = d2 < dist
                dist, cls = np.where(closer, d2, dist), np.where(closer, c2, cls)
        return (dist, cls) if return_class else dist


def build_scene(config: TownConfig, seed: int, traverse: str) -> Scene:
    return Scene(config, seed, traverse)


def load_scene(town_dir, traverse: str) -> Scene:
    """The scene of `traverse` in the town written at `town_dir`, rebuilt from its town.json."""
    path = Path(town_dir) / "town.json"
    info = read_json(path)
    if info.get("version") != GENERATOR_VERSION:
        raise UserError(f"{path}: made by generator {info.get('version')!r}; this code is {GENERATOR_VERSION!r} "
                        "and cannot rebuild its scene (remake the town with --overwrite)")
    traverse_spec(traverse)  # raises with the list of names
    return build_scene(town_config(info["profile"], info["size"]), int(info["seed"]), traverse)
