"""Cars: parked along kerbside strips (different for every traverse) and oncoming cars with headlights."""

from __future__ import annotations

import dataclasses

import numpy as np

from adfa.town import materials as mt
from adfa.town import solids
from adfa.town.classes import SEMANTIC_CLASSES as C
from adfa.town.layout import Town

PAINTS = np.array([[0.55, 0.56, 0.57], [0.03, 0.03, 0.035], [0.70, 0.70, 0.68], [0.45, 0.04, 0.03],
                   [0.05, 0.10, 0.30], [0.20, 0.21, 0.22], [0.35, 0.30, 0.22], [0.08, 0.20, 0.10]])
HEADLIGHT = np.array([1.0, 0.95, 0.85])
HEADLIGHT_INTENSITY = 1.0        # radiant intensity on the beam axis (scene radiance units x m^2)
HEADLIGHT_EXPONENT = 18.0        # beam falloff cos^p
HEADLIGHT_HEIGHT = 0.68


def car_solids(centre, heading, length, width, paint, lit) -> list[solids.SolidBatch]:
    """Body, cabin, wheels, head- and tail-lights of cars (arrays of P); `heading` radians from +x."""
    centre = np.asarray(centre, np.float64).reshape(-1, 2)
    n = len(centre)
    h = np.asarray(heading, np.float64).reshape(n)
    length = np.asarray(length, np.float64).reshape(n)
    width = np.asarray(width, np.float64).reshape(n)
    fwd = np.stack([np.cos(h), np.sin(h)], axis=1)
    side = np.stack([-np.sin(h), np.cos(h)], axis=1)
    seed = (np.arange(n) * 7919 % 65521).astype(np.float64)
    paint_a = np.concatenate([paint, seed[:, None]], axis=1)
    cls = C["car"]
    out = [
        solids.prisms(solids.rectangles(centre, length / 2, width / 2, h), 0.28, 0.95, mt.CAR, cls, paint_a,
                   (0.0, 0.0, 0.0, 0.0)),
        solids.prisms(solids.rectangles(centre - fwd * (0.08 * length)[:, None], 0.3 * length, width / 2 - 0.09, h),
                   0.95, 1.42, mt.CAR, cls, paint_a, (1.0, 0.0, 0.0, 0.0)),
    ]
    wheel_c, wheel_h = [], []
    for f in (-0.32, 0.32):
        for s in (-1, 1):
            wheel_c.append(centre + fwd * (f * length)[:, None] + side * (s * (width / 2 - 0.12))[:, None])
            wheel_h.append(h)
    out.append(solids.prisms(solids.rectangles(np.concatenate(wheel_c), 0.31, 0.11, np.concatenate(wheel_h)), 0.0, 0.62,
                          mt.PLAIN, cls, (0.02, 0.02, 0.02, 0.1)))
    lit = np.asarray(lit, np.float64).reshape(n)
    for end, rgb, day in ((1.0, HEADLIGHT * 1.5, (0.8, 0.8, 0.75, 0.0)), (-1.0, np.array([0.08, 0.003, 0.001]),
                                                                            (0.35, 0.02, 0.02, 0.0))):
        lc, lh, lb = [], [], []
        for s in (-1, 1):
            lc.append(centre + fwd * (end * (length / 2 - 0.02))[:, None] + side * (s * (width / 2 - 0.25))[:, None])
            lh.append(h)
            lb.append(np.concatenate([np.broadcast_to(rgb, (n, 3)), lit[:, None]], axis=1))
        z0, z1 = HEADLIGHT_HEIGHT - 0.06, HEADLIGHT_HEIGHT + 0.06
        out.append(solids.prisms(solids.rectangles(np.concatenate(lc), 0.03, 0.14, np.concatenate(lh)), z0, z1,
                              mt.EMITTER, cls, day, np.concatenate(lb)))
    return out


def parked_cars(town: Town, rng: np.random.Generator, occupancy: float = 0.55) -> list[solids.SolidBatch]:
    """Cars along every parking strip, placed at random: another rng gives other cars."""
    centre, heading, length = [], [], []
    for street in town.streets[0] + town.streets[1]:
        for side in (0, 1):
            if street.park[side] <= 0:
                continue
            across = street.kerbs[side] + (1.1 if side == 0 else -1.1)
            for s0, s1 in town.segments(street, margin=9.0):
                cursor = s0 + rng.uniform(0, 4)
                while True:
                    ln = rng.uniform(3.8, 4.8)
                    if cursor + ln > s1:
                        break
                    if rng.random() < occupancy:
                        centre.append(street.point(cursor + ln / 2, across))
                        facing = street.heading + (0.0 if side == 1 else np.pi)
                        heading.append(facing + (np.pi if rng.random() < 0.15 else 0.0))
                        length.append(ln)
                    cursor += ln + rng.uniform(0.6, 3.0)
    if not centre:
        return []
    n = len(centre)
    paint = PAINTS[rng.integers(0, len(PAINTS), n)] * rng.uniform(0.85, 1.15, (n, 1))
    return car_solids(np.array(centre), np.array(heading), np.array(length), rng.uniform(1.7, 1.9, n),
                      np.clip(paint, 0, 0.9), np.zeros(n))


@dataclasses.dataclass
class Oncoming:
    """Cars driving towards the ego car in the opposite lane of its route: car k meets the ego car at
    meet_t[k] seconds, driving at speed[k]."""

    meet_t: np.ndarray
    speed: np.ndarray
    paint: np.ndarray
    length: np.ndarray
    lane_offset: float = -1.65   # to the right of the centre line (left-hand traffic)
    window_s: float = 15.0
    _cache: dict = dataclasses.field(default_factory=dict, repr=False, compare=False)  # car solids at the origin

    @classmethod
    def sample(cls, rng: np.random.Generator, duration: float, interval: float) -> Oncoming:
        times = np.cumsum(rng.exponential(interval, int(duration / interval * 3) + 4)) - interval / 2
        times = times[times < duration + 5.0]
        n = len(times)
        paint = np.clip(PAINTS[rng.integers(0, len(PAINTS), n)] * rng.uniform(0.85, 1.15, (n, 1)), 0, 0.9)
        return cls(times, rng.uniform(7.0, 12.0, n), paint, rng.uniform(3.9, 4.7, n))

    def states(self, trajectory, t: float):
        """(centre (k, 2), heading from +x (k,), index (k,)) of the cars present at time t."""
        near = np.nonzero(np.abs(self.meet_t - t) < self.window_s)[0]
        if not len(near):
            return np.zeros((0, 2)), np.zeros(0), near
        sigma = trajectory.arc_at(self.meet_t[near]) + self.speed[near] * (self.meet_t[near] - t)
        ok = (sigma >= trajectory.sigma[0]) & (sigma <= trajectory.sigma[-1])
        near, sigma = near[ok], sigma[ok]
        x, y, yaw = trajectory.centre_at(sigma)
        left = np.stack([-np.cos(yaw), np.sin(yaw)], axis=1)
        centre = np.stack([x, y], axis=1) + self.lane_offset * left
        heading_from_x = np.pi / 2 - yaw + np.pi     # driving against the route
        return centre, heading_from_x, near

    def solids(self, trajectory, t: float, lit: bool) -> list[solids.SolidBatch]:
        """The cars present at time t: each car's solids, built once about the origin, moved into place."""
        centre, heading, idx = self.states(trajectory, t)
        return [solids.moved(batch, c, h) for k, c, h in zip(idx, centre, heading, strict=True)
                for batch in self._local(int(k), lit)]

    def _local(self, k: int, lit: bool) -> list[solids.SolidBatch]:
        key = (k, lit)
        if key not in self._cache:
            self._cache[key] = car_solids(np.zeros((1, 2)), 0.0, self.length[k:k + 1], 1.8, self.paint[k:k + 1],
                                          float(lit))
        return self._cache[key]

    def headlights(self, trajectory, t: float):
        """(positions (2k, 3), directions (2k, 3)) of the oncoming cars' headlights at time t."""
        centre, heading, idx = self.states(trajectory, t)
        fwd = np.stack([np.cos(heading), np.sin(heading)], axis=1)
        side = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
        pos, dirs = [], []
        for s in (-1, 1):
            xy = centre + fwd * (self.length[idx] / 2 + 0.05)[:, None] + side * (s * 0.65)
            pos.append(np.concatenate([xy, np.full((len(idx), 1), HEADLIGHT_HEIGHT)], axis=1))
            dirs.append(np.concatenate([fwd * 0.9986, np.full((len(idx), 1), -0.0523)], axis=1))
        return np.concatenate(pos).reshape(-1, 3), np.concatenate(dirs).reshape(-1, 3)
