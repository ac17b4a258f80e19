"""Driving routes through the street graph, a speed profile with junction stops, and continuous true poses.

A route is a random walk over junctions of one region of a district (no U-turns). Its centreline gets circular
fillets at turns; the ego car drives at a lane offset to the left of it (UK left-hand traffic). Speed: cruise
speed, lateral-acceleration limit in turns, acceleration/braking limits, and stops (static frames) at some
junctions.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from adfa.town.camera import CAMERA_HEIGHT, camera_from_vehicle, vehicle_pose
from adfa.town.layout import Town

FILLET_RADIUS = 10.0
SAMPLE_STEP = 0.25
A_LAT, A_ACC, A_DEC = 3.0, 2.0, 3.0  # m/s^2
LANE_OFFSET = 1.65                   # nominal left offset of a lane centre from the street centre line


def region_columns(town: Town, region: str) -> list[int]:
    """North-south street indices a region may drive: in the main district the west half for train and the east
    half for test, a gap between; every street of the val district for val."""
    n = len(town.streets[1])
    split = n // 2
    return {"train": list(range(split)), "test": list(range(split + 1, n)), "val": list(range(n))}[region]


def random_route(town: Town, region: str, rng: np.random.Generator, min_length: float) -> list[tuple[int, int]]:
    """Junction indices (i, j) of a walk of at least `min_length` metres through the region."""
    cols = region_columns(town, region)
    rows = list(range(len(town.streets[0])))
    allowed = {(i, j) for i in cols for j in rows}
    centres = town.junctions

    def neighbours(node):
        i, j = node
        return [n for n in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)) if n in allowed]

    start = sorted(allowed)[rng.integers(len(allowed))]
    route = [start, neighbours(start)[rng.integers(len(neighbours(start)))]]
    length = float(np.linalg.norm(centres[route[1]] - centres[route[0]]))
    while length < min_length:
        prev, cur = route[-2], route[-1]
        options = [n for n in neighbours(cur) if n != prev] or [prev]
        heading = np.subtract(cur, prev)
        weights = np.array([0.6 if tuple(np.subtract(n, cur)) == tuple(heading) else 0.2 for n in options])
        nxt = options[rng.choice(len(options), p=weights / weights.sum())]
        length += float(np.linalg.norm(centres[nxt] - centres[cur]))
        route.append(nxt)
    return route


def _centreline(points: np.ndarray):
    """Dense samples (sigma, x, y, yaw) of a polyline with fillets, plus the sigma of each interior vertex."""
    xs, ys, yaws = [], [], []
    vertex_sigma = []
    cursor = points[0].astype(np.float64)
    sigma0 = 0.0

    def emit(px, py, yaw):
        xs.append(px)
        ys.append(py)
        yaws.append(yaw)

    def straight(p, q):
        nonlocal sigma0
        d = q - p
        length = float(np.linalg.norm(d))
        if length < 1e-9:
            return
        n = max(1, int(np.ceil(length / SAMPLE_STEP)))
        f = np.arange(n) / n
        emit(p[0] + f * d[0], p[1] + f * d[1], np.full(n, np.arctan2(d[0], d[1])))
        sigma0 += length

    for k in range(1, len(points) - 1):
        d_in = points[k] - points[k - 1]
        d_out = points[k + 1] - points[k]
        d_in, d_out = d_in / np.linalg.norm(d_in), d_out / np.linalg.norm(d_out)
        cross = d_in[0] * d_out[1] - d_in[1] * d_out[0]
        if abs(cross) < 1e-6:
            vertex_sigma.append(sigma0 + float(np.linalg.norm(points[k] - cursor)))
            continue
        t_in = points[k] - d_in * FILLET_RADIUS
        t_out = points[k] + d_out * FILLET_RADIUS
        straight(cursor, t_in)
        left = np.array([-d_in[1], d_in[0]]) * np.sign(cross)  # towards the arc centre
        centre = t_in + left * FILLET_RADIUS
        a0 = np.arctan2(*(t_in - centre)[::-1])
        turn = np.pi / 2 * np.sign(cross)
        n = max(2, int(np.ceil(FILLET_RADIUS * abs(turn) / SAMPLE_STEP)))
        ang = a0 + turn * np.arange(n) / n
        px, py = centre[0] + FILLET_RADIUS * np.cos(ang), centre[1] + FILLET_RADIUS * np.sin(ang)
        tangent = np.stack([-np.sin(ang), np.cos(ang)], axis=1) * np.sign(cross)
        emit(px, py, np.arctan2(tangent[:, 0], tangent[:, 1]))
        vertex_sigma.append(sigma0 + FILLET_RADIUS * abs(turn) / 2)
        sigma0 += FILLET_RADIUS * abs(turn)
        cursor = t_out
    straight(cursor, points[-1])
    emit(np.array([points[-1][0]]), np.array([points[-1][1]]), np.array([yaws[-1][-1]]))
    x, y, yaw = (np.concatenate(v) for v in (xs, ys, yaws))
    step = np.hypot(np.diff(x), np.diff(y))
    sigma = np.concatenate([[0.0], np.cumsum(step)])
    return sigma, x, y, np.unwrap(yaw), np.array(vertex_sigma)


@dataclasses.dataclass
class Trajectory:
    """The ego car's drive: dense centreline samples and a time -> arc-length table."""

    sigma: np.ndarray      # centreline arc length of the samples
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray        # heading, radians from north towards east (unwrapped)
    lane_offset: float     # metres to the left of the centreline
    t_table: np.ndarray    # seconds since the first frame ...
    s_table: np.ndarray    # ... and the centreline arc length reached then
    frame_times: np.ndarray
    start_us: int
    wobble: np.ndarray     # phases of the small pitch/roll/bounce motions
    route: list[tuple[int, int]]

    @property
    def timestamps(self) -> np.ndarray:
        return self.start_us + np.round(self.frame_times * 1e6).astype(np.int64)

    def seconds(self, timestamp_us) -> np.ndarray:
        return (np.asarray(timestamp_us, np.float64) - self.start_us) / 1e6

    def arc_at(self, t) -> np.ndarray:
        return np.interp(t, self.t_table, self.s_table)

    def centre_at(self, sigma):
        """Centreline (x, y, yaw) at arc lengths `sigma`."""
        return (np.interp(sigma, self.sigma, self.x), np.interp(sigma, self.sigma, self.y),
                np.interp(sigma, self.sigma, self.yaw))

    def vehicle_pose(self, t: float) -> np.ndarray:
        """4x4 T_world_vehicle (ENU) at `t` seconds since the first frame."""
        s = float(self.arc_at(t))
        cx, cy, yaw = (float(v) for v in self.centre_at(s))
        left = np.array([-np.cos(yaw), np.sin(yaw)])
        w = self.wobble
        pitch = 0.004 * np.sin(2 * np.pi * s / 9.1 + w[0]) + 0.002 * np.sin(2 * np.pi * s / 3.3 + w[1])
        roll = 0.003 * np.sin(2 * np.pi * s / 11.7 + w[2])
        bounce = 0.01 * np.sin(2 * np.pi * s / 5.3 + w[3])
        pos = (cx + self.lane_offset * left[0], cy + self.lane_offset * left[1], CAMERA_HEIGHT + bounce)
        return vehicle_pose(pos, yaw, pitch, roll)

    def camera_pose(self, t: float) -> np.ndarray:
        return camera_from_vehicle(self.vehicle_pose(t))

    def speed(self, t, dt: float = 0.05) -> np.ndarray:
        """Centreline speed (m/s) around times t."""
        return (self.arc_at(np.asarray(t) + dt) - self.arc_at(np.asarray(t) - dt)) / (2 * dt)


def plan(town: Town, route_nodes, n_frames: int, fps: float, rng: np.random.Generator, start_us: int,
         cruise: float, lane_offset: float, stop_share: float = 0.3):
    """The timed trajectory over `route_nodes`, or None if the route is too short for `n_frames`."""
    centres = town.junctions
    points = np.array([centres[n] for n in route_nodes])
    sigma, x, y, yaw, vsig = _centreline(points)
    ds = np.diff(sigma)
    curvature = -np.gradient(yaw, sigma)         # left turns positive
    ds_ego = ds * (1 - curvature[:-1] * lane_offset)
    vmax = np.minimum(cruise, np.sqrt(A_LAT / np.maximum(np.abs(curvature), 1e-6)))
    stops, dwell = [], []
    for k, sv in enumerate(vsig):
        if rng.random() < stop_share:
            i, j = route_nodes[k + 1]
            axis_in = 0 if route_nodes[k][1] == j else 1      # travelling along x (EW street) or y (NS)
            span = town.crossings[axis_in][i if axis_in == 0 else j]
            half = (span[1] - span[0]) / 2
            stop = min(sv - half - 3.0, sv - FILLET_RADIUS * np.pi / 4)
            if stop > 5.0:
                stops.append(int(np.searchsorted(sigma, stop)))
                dwell.append(rng.uniform(1.5, 4.0))
    v = vmax.copy()  # the recording starts while driving at cruise speed
    v[stops] = 0.0
    for i in range(len(ds)):
        v[i + 1] = min(v[i + 1], np.sqrt(v[i] ** 2 + 2 * A_ACC * ds_ego[i]))
    for i in range(len(ds) - 1, -1, -1):
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2 * A_DEC * ds_ego[i]))
    dt = 2 * ds_ego / np.maximum(v[:-1] + v[1:], 1e-3)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    t_tab, s_tab = list(t), list(sigma)
    for idx, d in sorted(zip(stops, dwell, strict=True), reverse=True):
        t_tab.insert(idx + 1, t_tab[idx] + d)
        s_tab.insert(idx + 1, s_tab[idx])
        t_tab[idx + 2:] = [tv + d for tv in t_tab[idx + 2:]]
    t_tab, s_tab = np.array(t_tab), np.array(s_tab)
    frame_times = np.arange(n_frames) / fps
    if t_tab[-1] < frame_times[-1] + 3.0:
        return None
    return Trajectory(sigma, x, y, yaw, lane_offset, t_tab, s_tab, frame_times, start_us,
                      rng.uniform(0, 2 * np.pi, 4), list(route_nodes))
