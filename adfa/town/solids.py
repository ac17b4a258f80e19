"""Convex solids of the night town, their triangle meshes, and exact ray casting against the same solids.

Every object is a convex polyhedron: a vertical prism over a convex polygon (buildings, roads, poles, cars,
signs) or a scaled icosphere (tree crowns). The renderer draws exactly the triangles built here and
`Geometry.raycast` intersects the same planes (Cyrus-Beck clipping), so rendered depth and analytic ray
distances agree to float precision.

Vertex layout (float32, `VERTEX_FLOATS` per vertex): position 3, normal 3, uv 2, material parameters a 4 and
b 4 (meaning per material, see shaders.py), material id 1, semantic class 1.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import numpy as np

VERTEX_FLOATS = 18
CELL_SIZE = 40.0  # metres; the renderer culls whole cells against the view frustum


@dataclasses.dataclass
class SolidBatch:
    """P convex solids with the same plane count K: triangles (P, V, 18), planes (P, K, 4) as n.x <= d."""

    vertices: np.ndarray
    planes: np.ndarray
    cls: np.ndarray

    def __len__(self) -> int:
        return len(self.planes)

    @property
    def aabb(self) -> np.ndarray:
        pos = self.vertices[:, :, :3].astype(np.float64)
        return np.stack([pos.min(axis=1), pos.max(axis=1)], axis=1)


def _per_solid(value, count: int, width: int) -> np.ndarray:
    """A scalar, one row of `width`, or one value/row per solid -> (count, width)."""
    return np.broadcast_to(np.asarray(value, np.float64).reshape(-1, width), (count, width))


def _vertex_block(pos, nrm, uv, a, b, mat, cls) -> np.ndarray:
    """Assemble (P, V, 18) vertices; per-solid a, b, mat, cls are broadcast over V."""
    p, v = pos.shape[:2]
    out = np.empty((p, v, VERTEX_FLOATS), np.float32)
    out[..., 0:3] = pos
    out[..., 3:6] = nrm
    out[..., 6:8] = uv
    out[..., 8:12] = a[:, None, :]
    out[..., 12:16] = b[:, None, :]
    out[..., 16] = mat[:, None, 0]
    out[..., 17] = cls[:, None, 0]
    return out


def prisms(polygons, z0, z1, mat, cls, a=(0.5, 0.5, 0.5, 0.0), b=(0.0, 0.0, 0.0, 0.0), top_frame=None) -> SolidBatch:
    """Vertical prisms over convex polygons (P, n, 2) given counter-clockwise seen from above.

    Side faces get uv = (distance along the perimeter, height above z0); top and bottom faces get world
    (x, y), or with `top_frame` (P, 4) = (ox, oy, ax, ay) the coordinates along the unit axis a and across it.
    """
    poly = np.asarray(polygons, np.float64)
    count, n = poly.shape[:2]
    z0 = _per_solid(z0, count, 1)[:, 0]
    z1 = _per_solid(z1, count, 1)[:, 0]
    a, b = _per_solid(a, count, 4), _per_solid(b, count, 4)
    mat, cls = _per_solid(mat, count, 1), _per_solid(cls, count, 1)
    nxt = np.roll(poly, -1, axis=1)
    edge = nxt - poly
    length = np.linalg.norm(edge, axis=2)
    normal2 = np.stack([edge[..., 1], -edge[..., 0]], axis=2) / length[..., None]
    perim = np.concatenate([np.zeros((count, 1)), np.cumsum(length, axis=1)[:, :-1]], axis=1)

    # Side quads (p_k, z0) (p_k+1, z0) (p_k+1, z1) (p_k, z1) as triangles (0,1,2) (0,2,3).
    corner_xy = np.stack([poly, nxt, nxt, poly], axis=2)  # (P, n, 4, 2)
    corner_z = np.stack([z0, z0, z1, z1], axis=1)[:, None, :].repeat(n, axis=1)
    corner_u = np.stack([perim, perim + length, perim + length, perim], axis=2)
    corner_v = (corner_z - z0[:, None, None])
    tri = np.array([0, 1, 2, 0, 2, 3])
    side_pos = np.concatenate([corner_xy, corner_z[..., None]], axis=3)[:, :, tri].reshape(count, 6 * n, 3)
    side_uv = np.stack([corner_u, corner_v], axis=3)[:, :, tri].reshape(count, 6 * n, 2)
    side_nrm = np.concatenate([normal2, np.zeros((count, n, 1))], axis=2)[:, :, None].repeat(6, axis=2)
    side_nrm = side_nrm.reshape(count, 6 * n, 3)

    fan = np.stack([np.zeros(n - 2, int), np.arange(1, n - 1), np.arange(2, n)], axis=1).reshape(-1)
    cap_xy = poly[:, fan]  # top: counter-clockwise from above
    bot_xy = poly[:, fan.reshape(-1, 3)[:, ::-1].reshape(-1)]
    m = len(fan)

    def cap_uv(xy):
        if top_frame is None:
            return xy
        f = _per_solid(top_frame, count, 4)
        rel = xy - f[:, None, 0:2]
        ax, ay = f[:, None, 2], f[:, None, 3]
        return np.stack([rel[..., 0] * ax + rel[..., 1] * ay, -rel[..., 0] * ay + rel[..., 1] * ax], axis=2)

    top_pos = np.concatenate([cap_xy, np.repeat(z1[:, None, None], m, axis=1)], axis=2)
    bot_pos = np.concatenate([bot_xy, np.repeat(z0[:, None, None], m, axis=1)], axis=2)
    up = np.broadcast_to([0.0, 0.0, 1.0], (count, m, 3))
    pos = np.concatenate([side_pos, top_pos, bot_pos], axis=1)
    nrm = np.concatenate([side_nrm, up, -up], axis=1)
    uv = np.concatenate([side_uv, cap_uv(cap_xy), cap_uv(bot_xy)], axis=1)

    planes = np.empty((count, n + 2, 4))
    planes[:, :n, 0:2] = normal2
    planes[:, :n, 2] = 0.0
    planes[:, :n, 3] = np.einsum("pkc,pkc->pk", normal2, poly)
    planes[:, n] = np.stack([np.zeros(count), np.zeros(count), np.ones(count), z1], axis=1)
    planes[:, n + 1] = np.stack([np.zeros(count), np.zeros(count), -np.ones(count), -z0], axis=1)
    return SolidBatch(_vertex_block(pos, nrm, uv, a, b, mat, cls), planes, cls[:, 0].astype(np.uint8))


def rectangles(centre, half_length, half_width, heading) -> np.ndarray:
    """(P, 4, 2) counter-clockwise rectangles: `heading` is the direction of the length axis (radians from +x)."""
    c = np.asarray(centre, np.float64).reshape(-1, 2)
    count = len(c)
    hl = _per_solid(half_length, count, 1)
    hw = _per_solid(half_width, count, 1)
    h = _per_solid(heading, count, 1)
    ax = np.concatenate([np.cos(h), np.sin(h)], axis=1)
    ay = np.concatenate([-np.sin(h), np.cos(h)], axis=1)
    signs = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], np.float64)
    return c[:, None] + signs[None, :, 0:1] * (hl * ax)[:, None] + signs[None, :, 1:2] * (hw * ay)[:, None]


def boxes(x0, y0, x1, y1, z0, z1, mat, cls, a=(0.5, 0.5, 0.5, 0.0), b=(0.0, 0.0, 0.0, 0.0), top_frame=None):
    """Axis-aligned boxes [x0, x1] x [y0, y1] x [z0, z1] (arrays of P)."""
    x0, y0, x1, y1 = (np.asarray(v, np.float64).reshape(-1) for v in (x0, y0, x1, y1))
    poly = np.stack([np.stack([x0, y0], 1), np.stack([x1, y0], 1), np.stack([x1, y1], 1), np.stack([x0, y1], 1)], 1)
    return prisms(poly, z0, z1, mat, cls, a, b, top_frame)


def regular_polygons(centre, radius, sides: int, phase=0.0) -> np.ndarray:
    c = np.asarray(centre, np.float64).reshape(-1, 2)
    r = _per_solid(radius, len(c), 1)
    ang = np.asarray(phase, np.float64).reshape(-1, 1) + np.arange(sides) * (2 * np.pi / sides)
    return c[:, None] + r[:, :, None] * np.stack([np.cos(ang), np.sin(ang)], axis=2)


@lru_cache(maxsize=1)
def _icosphere() -> tuple[np.ndarray, np.ndarray]:
    """Unit icosphere subdivided once: 42 vertices, 80 faces counter-clockwise from outside."""
    t = (1 + 5**0.5) / 2
    verts = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
             (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
             (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11),
             (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    verts = [np.array(v, np.float64) / np.linalg.norm(v) for v in verts]
    mids: dict[tuple[int, int], int] = {}

    def mid(i, j):
        key = (min(i, j), max(i, j))
        if key not in mids:
            m = verts[i] + verts[j]
            verts.append(m / np.linalg.norm(m))
            mids[key] = len(verts) - 1
        return mids[key]

    out = []
    for i, j, k in faces:
        a, b, c = mid(i, j), mid(j, k), mid(k, i)
        out += [(i, a, c), (j, b, a), (k, c, b), (a, b, c)]
    return np.array(verts), np.array(out)


def crowns(centre, radii, mat, cls, a=(0.2, 0.3, 0.1, 0.0), b=(0.0, 0.0, 0.0, 0.0)) -> SolidBatch:
    """Tree crowns: icospheres scaled by radii (P, 3) about centres (P, 3); flat-shaded, 80 faces each."""
    verts, faces = _icosphere()
    c = np.asarray(centre, np.float64).reshape(-1, 3)
    r = np.asarray(radii, np.float64).reshape(-1, 3)
    count = len(c)
    a, b = _per_solid(a, count, 4), _per_solid(b, count, 4)
    mat, cls = _per_solid(mat, count, 1), _per_solid(cls, count, 1)
    world = c[:, None] + verts[None] * r[:, None]          # (P, 42, 3)
    tri = world[:, faces]                                  # (P, 80, 3, 3)
    nrm = np.cross(tri[:, :, 1] - tri[:, :, 0], tri[:, :, 2] - tri[:, :, 0])
    nrm /= np.linalg.norm(nrm, axis=2, keepdims=True)
    planes = np.concatenate([nrm, np.einsum("pfc,pfc->pf", nrm, tri[:, :, 0])[..., None]], axis=2)
    pos = tri.reshape(count, -1, 3)
    nrm_v = np.repeat(nrm, 3, axis=1)
    uv = np.zeros(pos.shape[:2] + (2,))
    return SolidBatch(_vertex_block(pos, nrm_v, uv, a, b, mat, cls), planes, cls[:, 0].astype(np.uint8))


def moved(batch: SolidBatch, centre, heading: float) -> SolidBatch:
    """`batch` turned by `heading` (radians) about the z axis through the origin, then shifted by `centre` (x, y):
    vertices, normals and planes (n.x <= d becomes (Rn).x <= d + (Rn).c). Texture coordinates stay put."""
    c, s = np.cos(heading), np.sin(heading)
    rot = np.array([[c, -s], [s, c]])
    centre = np.asarray(centre, np.float64)
    verts = batch.vertices.astype(np.float64)
    verts[..., 0:2] = verts[..., 0:2] @ rot.T + centre
    verts[..., 3:5] = verts[..., 3:5] @ rot.T
    planes = batch.planes.copy()
    planes[..., 0:2] = planes[..., 0:2] @ rot.T
    planes[..., 3] += planes[..., 0:2] @ centre
    return SolidBatch(verts.astype(np.float32), planes, batch.cls)


def concat(batches: list[SolidBatch]) -> list[SolidBatch]:
    """Merge batches of equal vertex and plane counts (fewer, larger numpy operations later)."""
    groups: dict[tuple[int, int], list[SolidBatch]] = {}
    for batch in batches:
        if len(batch):
            groups.setdefault((batch.vertices.shape[1], batch.planes.shape[1]), []).append(batch)
    return [SolidBatch(np.concatenate([g.vertices for g in grp]), np.concatenate([g.planes for g in grp]),
                       np.concatenate([g.cls for g in grp])) for grp in groups.values()]


class Geometry:
    """A set of convex solids: cell-sorted triangles for the renderer and planes for `raycast`."""

    def __init__(self, batches: list[SolidBatch]):
        self.batches = concat(batches)
        self._aabbs = [bt.aabb for bt in self.batches]

    @property
    def solid_count(self) -> int:
        return sum(len(bt) for bt in self.batches)

    def cells(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Triangles sorted by material, then ground cell: (vertices (T*3, 18), ranges (C, 2) first/count,
        aabbs (C, 2, 3), material id (C,)) for the C (material, cell) groups."""
        verts, key_of_vertex, aabb_of_vertex = [], [], []
        for bt, box in zip(self.batches, self._aabbs, strict=True):
            centre = box.mean(axis=1)[:, :2]
            cell = np.floor(centre / CELL_SIZE).astype(np.int64)
            mat = np.rint(bt.vertices[:, 0, 16]).astype(np.int64)
            key = (mat * 100_000 + cell[:, 0] + 10_000) * 100_000 + (cell[:, 1] + 10_000)
            nv = bt.vertices.shape[1]
            verts.append(bt.vertices.reshape(-1, VERTEX_FLOATS))
            key_of_vertex.append(np.repeat(key, nv))
            aabb_of_vertex.append(np.repeat(box, nv, axis=0))
        if not verts:
            return (np.zeros((0, VERTEX_FLOATS), np.float32), np.zeros((0, 2), np.int64), np.zeros((0, 2, 3)),
                    np.zeros(0, np.int64))
        verts = np.concatenate(verts)
        keys = np.concatenate(key_of_vertex)
        boxes_v = np.concatenate(aabb_of_vertex)
        order = np.argsort(keys, kind="stable")
        verts, keys, boxes_v = verts[order], keys[order], boxes_v[order]
        uniq, first, counts = np.unique(keys, return_index=True, return_counts=True)
        lo = np.minimum.reduceat(boxes_v[:, 0], first, axis=0)
        hi = np.maximum.reduceat(boxes_v[:, 1], first, axis=0)
        return verts, np.stack([first, counts], axis=1), np.stack([lo, hi], axis=1), uniq // 10_000_000_000

    def raycast(self, origins, directions, max_distance: float = np.inf, return_class: bool = False):
        """Distance along each ray (N, 3) to the nearest solid (inf on a miss); with return_class also the
        semantic class of the hit (255 on a miss). Directions must be unit vectors for metric distances."""
        o = np.asarray(origins, np.float64).reshape(-1, 3)
        d = np.asarray(directions, np.float64).reshape(-1, 3)
        best = np.full(len(o), np.inf)
        best_cls = np.full(len(o), 255, np.uint8)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.where(np.abs(d) > 1e-12, 1.0 / d, 1e12)
        for bt, box in zip(self.batches, self._aabbs, strict=True):
            keep = np.arange(len(bt))
            if np.isfinite(max_distance):  # only solids near the ray segments
                lo = np.minimum(o, o + d * max_distance).min(axis=0)
                hi = np.maximum(o, o + d * max_distance).max(axis=0)
                keep = np.nonzero(np.all(box[:, 1] >= lo, axis=1) & np.all(box[:, 0] <= hi, axis=1))[0]
            if not len(keep):
                continue
            chunk = max(1, 400_000 // len(keep))
            for s in range(0, len(o), chunk):
                sl = slice(s, s + chunk)
                self._cast_chunk(bt, box[keep], keep, o[sl], d[sl], inv[sl], best[sl], best_cls[sl], max_distance)
        return (best, best_cls) if return_class else best

    @staticmethod
    def _cast_chunk(bt, box, keep, o, d, inv, best, best_cls, max_distance):
        t1 = (box[None, :, 0] - o[:, None]) * inv[:, None]
        t2 = (box[None, :, 1] - o[:, None]) * inv[:, None]
        tmin = np.minimum(t1, t2).max(axis=2)
        tmax = np.maximum(t1, t2).min(axis=2)
        cand = (tmax >= np.maximum(tmin, 0.0)) & (tmin < np.minimum(best, max_distance)[:, None])
        ri, pi = np.nonzero(cand)
        if not len(ri):
            return
        pl = bt.planes[keep[pi]]
        den = np.einsum("mkc,mc->mk", pl[..., :3], d[ri])
        num = pl[..., 3] - np.einsum("mkc,mc->mk", pl[..., :3], o[ri])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / den
        t_in = np.where(den < 0, t, -np.inf).max(axis=1)
        t_out = np.where(den > 0, t, np.inf).min(axis=1)
        outside_parallel = np.any((den == 0) & (num < 0), axis=1)
        hit = (t_in <= t_out) & (t_in > 0) & ~outside_parallel & (t_in <= max_distance)
        ri, t_in, cls = ri[hit], t_in[hit], bt.cls[keep[pi[hit]]]
        order = np.lexsort((t_in, ri))
        ri, t_in, cls = ri[order], t_in[order], cls[order]
        first = np.ones(len(ri), bool)
        first[1:] = ri[1:] != ri[:-1]
        ri, t_in, cls = ri[first], t_in[first], cls[first]
        better = t_in < best[ri]
        best[ri[better]] = t_in[better]
        best_cls[ri[better]] = cls[better]
