"""The static night town from a seed: a street grid, blocks of buildings, pavements, lamps, trees, signs, poles.

Streets run east-west or north-south between blocks; UK-style left-hand traffic with two driving lanes, kerbside
parking strips on some streets, pavements with kerbs. Every object is a convex solid (solids.py).
A street's local frame: `along` its direction (+x or +y), `across` to its left (so +y or -x).

A town has two districts, each its own street grid with its own buildings and backdrop: the main one (train and
test regions) at the origin, and the val district, drawn under its own key, DISTRICT_GAP north of the main one's
farthest possible edge, so that no street of one is near a street of the other.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from adfa.town import materials as mt
from adfa.town import solids
from adfa.town.classes import SEMANTIC_CLASSES as C
from adfa.town.profiles import TownConfig

CURB_HEIGHT = 0.15
MAX_ROAD_WIDTH = 12.0  # kerb to kerb: two lanes of at most 3.5 m and two parking strips of 2.2 m
DISTRICT_GAP = 150.0   # metres of open land at least between the main district and the val district
DISTRICTS = ("main", "val")
LAMP_REACH = 1.4  # lamp arm length over the road
WALL_COLOURS = np.array([  # linear RGB albedos: brick, sandstone, render, concrete, ochre, slate, cream, dark brick
    [0.28, 0.10, 0.06], [0.42, 0.33, 0.21], [0.60, 0.58, 0.52], [0.33, 0.33, 0.32],
    [0.50, 0.38, 0.16], [0.22, 0.26, 0.30], [0.62, 0.54, 0.40], [0.17, 0.07, 0.05]])
LAMP_COLOURS = np.array([[1.0, 0.52, 0.18], [0.78, 0.87, 1.0]])  # warm sodium, cold LED


@dataclasses.dataclass(frozen=True)
class Street:
    axis: int                      # 0: runs east-west (along +x), 1: north-south (along +y)
    coord: float                   # centreline y (axis 0) or x (axis 1)
    lane: float                    # driving lane width; the centre line is the lane divide
    park: tuple[float, float]      # parking strip width on the right (-across) and left (+across) side
    sidewalk: tuple[float, float]  # pavement width right, left
    lamp_kind: int                 # 0 warm, 1 cold

    @property
    def kerbs(self) -> tuple[float, float]:
        """Across offsets of the right and left kerb."""
        return -(self.lane + self.park[0]), self.lane + self.park[1]

    def point(self, along, across) -> np.ndarray:
        along, across = np.broadcast_arrays(np.asarray(along, np.float64), np.asarray(across, np.float64))
        if self.axis == 0:
            return np.stack([along, self.coord + across], axis=-1)
        return np.stack([self.coord - across, along], axis=-1)

    @property
    def heading(self) -> float:
        """Direction of +along, radians from +x."""
        return 0.0 if self.axis == 0 else np.pi / 2


@dataclasses.dataclass
class Town:
    geometry: solids.Geometry
    streets: tuple[list[Street], list[Street]]  # (east-west streets by y, north-south streets by x)
    extent: tuple[float, float, float, float]   # x0, y0, x1, y1 of the blocks
    lamps: np.ndarray          # (L, 3) light positions
    lamp_colour: np.ndarray    # (L, 3) radiant intensity per colour channel
    footprints: np.ndarray     # (B, 4) building rectangles x0, y0, x1, y1 (for maps)
    crossings: tuple[list[tuple[float, float]], list[tuple[float, float]]]  # road spans of each street

    @property
    def junctions(self) -> np.ndarray:
        """(nx, ny, 2) centres: nx north-south streets by ny east-west streets."""
        xs = [s.coord for s in self.streets[1]]
        ys = [s.coord for s in self.streets[0]]
        return np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1)

    def segments(self, street: Street, margin: float = 0.0) -> list[tuple[float, float]]:
        """Along-intervals of a street between crossing roads (and the town edge), shrunk by `margin`."""
        spans = self.crossings[street.axis]
        lo = self.extent[street.axis]
        hi = self.extent[street.axis + 2]
        cuts = [lo, *[v for span in spans for v in span], hi]
        out = []
        for a, b in zip(cuts[0::2], cuts[1::2], strict=True):
            if b - a > 2 * margin:
                out.append((a + margin, b - margin))
        return out


class _Builder:
    """Accumulates solids by kind and builds the Geometry at the end."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self.batches: list[solids.SolidBatch] = []
        self.lamps: list[np.ndarray] = []
        self.lamp_colour: list[np.ndarray] = []
        self.footprints: list[tuple[float, float, float, float]] = []
        self.lamp_parts: list[tuple] = []

    def seed(self, n: int = 1) -> np.ndarray:
        return self.rng.integers(0, 1 << 20, n).astype(np.float64)


def _block_sizes(rng, count: int, lo: float, hi: float) -> np.ndarray:
    return rng.uniform(lo, hi, count)


def _make_streets(rng, axis: int, count: int) -> list[Street]:
    out = []
    for _ in range(count):
        park_choice = rng.random()
        park = (2.2, 2.2) if park_choice < 0.45 else (2.2, 0.0) if park_choice < 0.6 else (0.0, 2.2) \
            if park_choice < 0.75 else (0.0, 0.0)
        out.append(Street(axis, 0.0, float(rng.uniform(3.0, 3.5)), park,
                          (float(rng.uniform(2.5, 4.5)), float(rng.uniform(2.5, 4.5))), int(rng.random() < 0.4)))
    return out


def _place_streets(streets: list[Street], blocks: np.ndarray, start: float):
    """Lay blocks and streets alternately from `start`; returns placed streets and block intervals."""
    placed, intervals, cursor = [], [], start
    for i, size in enumerate(blocks):
        intervals.append((cursor, cursor + size))
        cursor += size
        if i < len(streets):
            s = streets[i]
            lo, hi = s.kerbs
            # Road occupies [cursor, cursor + width]; the centre sits |lower kerb| past it in the +coord direction.
            width = hi - lo
            if s.axis == 0:   # across = +y: right kerb (lo) is the south edge
                centre = cursor - lo
            else:             # across = -x: left kerb (hi) is the west edge
                centre = cursor + hi
            placed.append(dataclasses.replace(s, coord=float(centre)))
            cursor += width
    return placed, intervals


@dataclasses.dataclass(frozen=True)
class District:
    """What a district's town is generated from: its blocks, their side range, its south-west corner and the key
    of its random draws."""

    blocks: tuple[int, int]
    block_size: tuple[float, float]
    origin: tuple[float, float]
    key: tuple[int, ...]


def district(config: TownConfig, name: str = "main") -> District:
    """The main district (config.blocks at the origin) or the val district (config.val_blocks, north of it)."""
    if name == "main":
        return District(config.blocks, config.block_size, (0.0, 0.0), (0x70D,))
    if name != "val":
        raise ValueError(f"unknown district {name!r}; a town has {', '.join(DISTRICTS)}")
    north = config.blocks[1] * (config.block_size[1] + MAX_ROAD_WIDTH) + DISTRICT_GAP
    return District(config.val_blocks, config.block_size, (0.0, north), (0x70D, 0x7A1))


def generate_town(config: TownConfig, seed: int, name: str = "main") -> Town:
    """The static town of district `name` (DISTRICTS) of `seed`: deterministic for a given config and seed."""
    return district_town(district(config, name), seed)


def district_town(place: District, seed: int) -> Town:
    """The static town of a district of `seed`."""
    rng = np.random.default_rng([seed, *place.key])
    nbx, nby = place.blocks
    bx = _block_sizes(rng, nbx, *place.block_size)
    by = _block_sizes(rng, nby, *place.block_size)
    ns_streets, x_blocks = _place_streets(_make_streets(rng, 1, nbx - 1), bx, place.origin[0])
    ew_streets, y_blocks = _place_streets(_make_streets(rng, 0, nby - 1), by, place.origin[1])
    extent = (*place.origin, x_blocks[-1][1], y_blocks[-1][1])

    def span(s: Street):  # road interval in world coordinates perpendicular to the street
        a, b = s.point(0.0, s.kerbs[0]), s.point(0.0, s.kerbs[1])
        v = (a[1], b[1]) if s.axis == 0 else (a[0], b[0])
        return (min(v), max(v))

    # crossings[axis] = road spans met by a street of that axis: EW streets cross NS roads (x spans) and v.v.
    crossings = ([span(s) for s in ns_streets], [span(s) for s in ew_streets])
    town = Town(solids.Geometry([]), (ew_streets, ns_streets), extent, np.zeros((0, 3)), np.zeros((0, 3)),
                np.zeros((0, 4)), crossings)
    b = _Builder(rng)
    _ground(b, extent)
    _roads(b, town)
    _blocks(b, town, x_blocks, y_blocks)
    for street in ew_streets + ns_streets:
        _street_furniture(b, town, street)
    _lamp_solids(b)
    _backdrop(b, extent)
    town.geometry = solids.Geometry(b.batches)
    town.lamps = np.array(b.lamps).reshape(-1, 3)
    town.lamp_colour = np.array(b.lamp_colour).reshape(-1, 3)
    town.footprints = np.array(b.footprints).reshape(-1, 4)
    return town


def _ground(b: _Builder, extent):
    x0, y0, x1, y1 = extent
    m = 400.0
    b.batches.append(solids.boxes([x0 - m], [y0 - m], [x1 + m], [y1 + m], -1.0, -0.02, mt.GROUND, C["road"],
                               a=(0.10, 0, 0, *b.seed())))


def _roads(b: _Builder, town: Town):
    """Road pieces between junctions (with markings) and junction squares (without)."""
    polys, a, bp, frames = [], [], [], []
    for street in town.streets[0] + town.streets[1]:
        lo_k, hi_k = street.kerbs
        for s0, s1 in town.segments(street):
            at_edge0 = s0 <= town.extent[street.axis] + 1e-6
            at_edge1 = s1 >= town.extent[street.axis + 2] - 1e-6
            corners = [street.point(s0, lo_k), street.point(s1, lo_k), street.point(s1, hi_k), street.point(s0, hi_k)]
            polys.append(_ccw(np.array(corners)))
            zebra = b.rng.random(2) < 0.35
            a.append((b.rng.uniform(0.8, 1.2), float(zebra[0] and not at_edge0), float(zebra[1] and not at_edge1),
                      *b.seed()))
            bp.append((street.lane, street.park[0], street.park[1], s1 - s0))
            o = street.point(s0, 0.0)
            d = (1.0, 0.0) if street.axis == 0 else (0.0, 1.0)
            frames.append((o[0], o[1], *d))
    b.batches.append(solids.prisms(np.array(polys), -0.3, 0.0, mt.ROAD, C["road"], np.array(a), np.array(bp),
                                np.array(frames)))
    xs = town.crossings[0]
    ys = town.crossings[1]
    jx0, jy0, jx1, jy1 = [], [], [], []
    for x_span in xs:
        for y_span in ys:
            jx0.append(x_span[0])
            jx1.append(x_span[1])
            jy0.append(y_span[0])
            jy1.append(y_span[1])
    n = len(jx0)
    a = np.stack([b.rng.uniform(0.8, 1.2, n), np.zeros(n), np.zeros(n), b.seed(n)], axis=1)
    b.batches.append(solids.boxes(jx0, jy0, jx1, jy1, -0.3, 0.0, mt.ROAD, C["road"], a, (0.0, 0.0, 0.0, 0.0)))


def _ccw(poly: np.ndarray) -> np.ndarray:
    x, y = poly[:, 0], poly[:, 1]
    area = np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    return poly if area > 0 else poly[::-1]


def _blocks(b: _Builder, town: Town, x_blocks, y_blocks):
    ew, ns = town.streets
    pave = []
    for i, (x0, x1) in enumerate(x_blocks):
        for j, (y0, y1) in enumerate(y_blocks):
            pave.append((x0, y0, x1, y1))
            # Pavement widths from the adjacent streets (1.5 m at the town edge).
            west = ns[i - 1].sidewalk[1] if i > 0 else 1.5
            east = ns[i].sidewalk[0] if i < len(ns) else 1.5
            south = ew[j - 1].sidewalk[1] if j > 0 else 1.5
            north = ew[j].sidewalk[0] if j < len(ew) else 1.5
            _lots(b, (x0 + west, y0 + south, x1 - east, y1 - north))
    pave = np.array(pave)
    n = len(pave)
    a = np.stack([b.rng.uniform(0.85, 1.15, n), np.zeros(n), np.zeros(n), b.seed(n)], axis=1)
    b.batches.append(solids.boxes(pave[:, 0], pave[:, 1], pave[:, 2], pave[:, 3], -0.3, CURB_HEIGHT, mt.PAVEMENT,
                               C["sidewalk"], a))


def _frontages(rng, length: float) -> list[tuple[float, float]]:
    out, pos = [], 0.0
    while length - pos > 0.5:
        f = rng.uniform(8.0, 22.0)
        if length - pos - f < 7.0:
            f = length - pos
        out.append((pos, pos + f))
        pos += f
    return out


def _lots(b: _Builder, rect):
    """Buildings along the four sides of a block interior; north/south rows span the corners."""
    x0, y0, x1, y1 = rect
    rng = b.rng
    depth = min(rng.uniform(10.0, 20.0), (y1 - y0) / 2 - 0.5, (x1 - x0) / 2 - 0.5)
    boxes, gaps = [], []
    for side in ("north", "south", "west", "east"):
        if side in ("north", "south"):
            lots = _frontages(rng, x1 - x0)
        else:
            lots = _frontages(rng, (y1 - y0) - 2 * depth)
        for a, c in lots:
            d = depth * rng.uniform(0.75, 1.0)
            setback = 0.0 if rng.random() < 0.8 else rng.uniform(0.5, 2.5)
            if side == "north":
                box = (x0 + a, y1 - setback - d, x0 + c, y1 - setback)
            elif side == "south":
                box = (x0 + a, y0 + setback, x0 + c, y0 + setback + d)
            elif side == "west":
                box = (x0 + setback, y0 + depth + a, x0 + setback + d, y0 + depth + c)
            else:
                box = (x1 - setback - d, y0 + depth + a, x1 - setback, y0 + depth + c)
            if rng.random() < 0.07 and c - a < 16:
                gaps.append(box)
                continue
            boxes.append(box)
    if not boxes:
        return
    boxes = np.array(boxes)
    n = len(boxes)
    floor_h = rng.uniform(2.9, 3.6, n)
    floors = np.clip(rng.poisson(2.2, n) + 2, 2, 9)
    height = floors * floor_h + rng.uniform(0.3, 1.5, n)
    colour = WALL_COLOURS[rng.integers(0, len(WALL_COLOURS), n)] * rng.uniform(0.8, 1.2, (n, 1))
    a = np.concatenate([np.clip(colour, 0.02, 0.9), b.seed(n)[:, None]], axis=1)
    bparams = np.stack([floor_h, rng.uniform(2.2, 3.4, n), (rng.random(n) < 0.45).astype(float),
                        rng.integers(0, 4, n).astype(float)], axis=1)
    b.batches.append(solids.boxes(boxes[:, 0], boxes[:, 1], boxes[:, 2], boxes[:, 3], 0.0, height, mt.FACADE,
                               C["building"], a, bparams))
    b.footprints.extend(map(tuple, boxes))
    # Varied silhouettes: a recessed upper volume on some buildings.
    tall = rng.random(n) < 0.3
    if tall.any():
        bx = boxes[tall]
        w, h = bx[:, 2] - bx[:, 0], bx[:, 3] - bx[:, 1]
        ix = np.stack([bx[:, 0] + 0.2 * w, bx[:, 1] + 0.2 * h, bx[:, 2] - 0.2 * w, bx[:, 3] - 0.2 * h], axis=1)
        extra = rng.integers(1, 4, tall.sum()) * floor_h[tall]
        b2 = bparams[tall].copy()
        b2[:, 2] = 0.0
        b.batches.append(solids.boxes(ix[:, 0], ix[:, 1], ix[:, 2], ix[:, 3], 0.0, height[tall] + extra, mt.FACADE,
                                   C["building"], a[tall], b2))
    for gx0, gy0, gx1, gy1 in gaps:
        _trees(b, np.array([[(gx0 + gx1) / 2, (gy0 + gy1) / 2]]))


def _trees(b: _Builder, xy: np.ndarray):
    rng, n = b.rng, len(xy)
    trunk_h = rng.uniform(2.2, 3.2, n)
    r_trunk = rng.uniform(0.14, 0.24, n)
    bark = np.array([0.10, 0.07, 0.05]) * rng.uniform(0.8, 1.2, (n, 1))
    b.batches.append(solids.prisms(solids.regular_polygons(xy, r_trunk, 6, rng.uniform(0, 1, n)), 0.0, trunk_h + 0.8,
                                mt.PLAIN, C["vegetation"], np.concatenate([bark, np.full((n, 1), 0.3)], 1)))
    radii = np.stack([rng.uniform(1.8, 3.0, n), rng.uniform(1.8, 3.0, n), rng.uniform(1.8, 2.8, n)], axis=1)
    centre = np.concatenate([xy, (trunk_h + radii[:, 2] * 0.85)[:, None]], axis=1)
    leaf = np.array([0.07, 0.14, 0.035]) * rng.uniform(0.7, 1.3, (n, 1)) * rng.uniform(0.85, 1.15, (n, 3))
    b.batches.append(solids.crowns(centre, radii, mt.FOLIAGE, C["vegetation"],
                                np.concatenate([leaf, b.seed(n)[:, None]], 1)))


def _street_furniture(b: _Builder, town: Town, street: Street):
    """Lamps every 20-35 m, trees, sign posts near junctions and poles along both pavements."""
    rng = b.rng
    trees, signs, poles = [], [], []
    lamp_side = rng.integers(0, 3)  # 0 right, 1 left, 2 staggered on both
    spacing = rng.uniform(20.0, 35.0)
    has_trees = rng.random() < 0.55
    for side in (0, 1):
        kerb = street.kerbs[side]
        inward = 1.0 if side == 1 else -1.0     # +across points away from the road on the left side
        sw = street.sidewalk[side]
        for k, (s0, s1) in enumerate(town.segments(street, margin=2.0)):
            taken: list[float] = []
            if lamp_side == side or lamp_side == 2:
                offset = spacing / 2 if (lamp_side == 2 and side == 1) else 0.0
                for s in np.arange(s0 + 3.0 + offset, s1 - 3.0, spacing):
                    _lamp(b, street, s, kerb + inward * 0.5, -inward)
                    taken.append(s)
            if has_trees and sw >= 3.0:
                for s in np.arange(s0 + rng.uniform(4, 9), s1 - 4.0, rng.uniform(9.0, 16.0)):
                    if all(abs(s - t) > 3.0 for t in taken):
                        trees.append(street.point(s, kerb + inward * 1.3))
                        taken.append(s)
            for end, toward in ((s0 + 2.5, 1.0), (s1 - 2.5, -1.0)):
                if rng.random() < 0.45 and all(abs(end - t) > 1.5 for t in taken) and k + 1 and s1 - s0 > 12:
                    signs.append((street.point(end, kerb + inward * 0.4), toward))
                    taken.append(end)
            for s in np.arange(s0 + rng.uniform(5, 20), s1 - 5.0, rng.uniform(25.0, 45.0)):
                if rng.random() < 0.5 and all(abs(s - t) > 1.5 for t in taken):
                    poles.append(street.point(s, kerb + inward * 0.35))
                    taken.append(s)
    if trees:
        _trees(b, np.array(trees))
    if signs:
        _signs(b, street, signs)
    if poles:
        _poles(b, np.array(poles))


def _lamp(b: _Builder, street: Street, along: float, across: float, to_road: float):
    """Record one lamp: pole on the pavement, an arm over the road, an emitting head; see `_lamp_solids`."""
    rng = b.rng
    height = rng.uniform(6.0, 8.0)
    base = street.point(along, across)
    head = street.point(along, across + to_road * LAMP_REACH)
    kind = street.lamp_kind if rng.random() < 0.85 else 1 - street.lamp_kind
    intensity = rng.uniform(0.8, 1.2) * (0.2 if kind == 0 else 0.17)
    b.lamp_parts.append((*base, *head, height, street.heading + np.pi / 2, kind))
    b.lamps.append(np.array([head[0], head[1], height - 0.36]))
    b.lamp_colour.append(LAMP_COLOURS[kind] * intensity)


def _lamp_solids(b: _Builder):
    if not b.lamp_parts:
        return
    p = np.array(b.lamp_parts)
    base, head, height, ang, kind = p[:, 0:2], p[:, 2:4], p[:, 4], p[:, 5], p[:, 6].astype(int)
    cls, grey = C["street-lamp"], (0.18, 0.18, 0.19, 0.2)
    b.batches.append(solids.prisms(solids.regular_polygons(base, 0.09, 6), 0.0, height, mt.PLAIN, cls, grey))
    b.batches.append(solids.prisms(solids.rectangles((base + head) / 2, LAMP_REACH / 2, 0.04, ang), height - 0.12,
                                height - 0.04, mt.PLAIN, cls, grey))
    glow = np.concatenate([LAMP_COLOURS[kind] * 0.4, np.ones((len(p), 1))], axis=1)
    b.batches.append(solids.prisms(solids.rectangles(head, 0.32, 0.16, ang), height - 0.3, height - 0.1, mt.EMITTER,
                                cls, (0.3, 0.3, 0.3, 0.0), glow))


def _signs(b: _Builder, street: Street, signs):
    rng, n = b.rng, len(signs)
    xy = np.array([s[0] for s in signs])
    toward = np.array([s[1] for s in signs])  # plate faces traffic arriving along -toward... i.e. facing +toward
    b.batches.append(solids.prisms(solids.regular_polygons(xy, 0.035, 6), 0.0, 2.45, mt.PLAIN, C["pole"],
                                (0.35, 0.35, 0.36, 0.1)))
    half = 0.3
    centre_z = 2.1
    d = np.array([np.cos(street.heading), np.sin(street.heading)])
    normals = toward[:, None] * d[None]
    plate_xy = xy + normals * 0.06
    a = np.concatenate([plate_xy, np.full((n, 1), centre_z), b.seed(n)[:, None]], axis=1)
    bp = np.stack([rng.integers(0, 4, n).astype(float), normals[:, 0], normals[:, 1], np.full(n, half)], axis=1)
    b.batches.append(solids.prisms(solids.rectangles(plate_xy, 0.02, half, street.heading), centre_z - half,
                                centre_z + half, mt.SIGN, C["traffic-sign"], a, bp))


def _poles(b: _Builder, xy: np.ndarray):
    rng, n = b.rng, len(xy)
    tall = rng.random(n) < 0.5
    height = np.where(tall, rng.uniform(5.0, 8.5, n), rng.uniform(0.9, 1.2, n))
    radius = np.where(tall, rng.uniform(0.08, 0.13, n), rng.uniform(0.07, 0.1, n))
    colour = np.where(tall[:, None], [0.16, 0.12, 0.08], [0.08, 0.08, 0.08])
    b.batches.append(solids.prisms(solids.regular_polygons(xy, radius, 6), 0.0, height, mt.PLAIN, C["pole"],
                                np.concatenate([colour, np.full((n, 1), 0.25)], 1)))


def _backdrop(b: _Builder, extent):
    """Tall buildings just outside the blocks close off the view down every street."""
    x0, y0, x1, y1 = extent
    m, t = 2.0, 14.0
    rects = np.array([[x0 - m - t, y0 - m - t, x1 + m + t, y0 - m], [x0 - m - t, y1 + m, x1 + m + t, y1 + m + t],
                      [x0 - m - t, y0 - m, x0 - m, y1 + m], [x1 + m, y0 - m, x1 + m + t, y1 + m]])
    n = len(rects)
    colour = WALL_COLOURS[b.rng.integers(0, len(WALL_COLOURS), n)]
    a = np.concatenate([colour, b.seed(n)[:, None]], axis=1)
    bp = np.stack([np.full(n, 3.2), np.full(n, 2.8), np.ones(n), np.zeros(n)], axis=1)
    b.batches.append(solids.boxes(rects[:, 0], rects[:, 1], rects[:, 2], rects[:, 3], 0.0, 24.0, mt.FACADE,
                               C["building"], a, bp))
