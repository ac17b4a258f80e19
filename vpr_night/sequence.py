"""SeqSLAM sequence matching over a descriptor-distance matrix (Milford & Wyeth, ICRA 2012, "SeqSLAM: Visual
route-based navigation for sunny summer days and stormy winter nights"), with the defaults of its open
implementation OpenSeqSLAM (Sünderhauf et al. 2013, `defaultParameters.m`).

D[q, r] is the Euclidean distance between the descriptors of query q and reference r, queries and references each
in timestamp order (`vpr_night.sequence_search` orders them and computes D in blocks).

1. Local contrast normalisation (the paper's Eq. 1, OpenSeqSLAM's `doContrastEnhancement`): D[q, r] minus the mean,
   over the sample standard deviation, of D[q, r-h .. r+h], h = R_window / 2, the window clipped at the ends of the
   database. R_window = 10 references as in the paper and `contrastEnhancement.R = 10`, kept in references at the
   town's 2 m sampling: the window is 2h + 1 = 11 references, 20 m of route (+-10 m around r), inside the 25 m
   positive radius, so a reference competes with the places around it rather than with the whole town.
2. Trajectories: query q scores reference r by the smallest, over its velocities, mean of the normalised
   differences D^[q - j, r - floor(j m / (L - 1))] over the L frames j = 0 .. L-1 ending at q (a reference before
   the first is clipped to the first, as OpenSeqSLAM clips at its database end). The moves m are the whole numbers
   of references with v_min <= m / (L - 1) <= v_max, as OpenSeqSLAM enumerates `move = vmin*ds : vmax*ds`
   (at least the one nearest the middle of the range). Unlike OpenSeqSLAM, whose sequence is centred on the
   query, only frames up to q are used: the matcher runs online.
3. A query with fewer than L frames before it (the first L - 1 of its traverse) is scored over the frames it has:
   the same trajectories, cut to those frames; recall still counts it.

Velocities are reference frames per query frame. OpenSeqSLAM's v_min 0.8, v_max 1.2 are taken around the
nominal velocity, the ratio of the two traverses' median GPS step between consecutive frames: both are sampled
every 2 m (`VPRConfig.spacing_m`) whatever the vehicle's speed, so it is 1 on the town, and 0.8-1.2 absorbs the
sampling's jitter (a frame lands up to one frame's travel past 2 m) and GPS drift.

The score of a trajectory is reported as its mean normalised difference plus `score_offset(R_window)`, the bound
2h / sqrt(2h + 1) of a z-score over 2h + 1 values, so that it is never negative (OpenSeqSLAM shifts its matrix to
a minimum of 0 for the same reason); ranks are unchanged by the shift.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np

from adfa.core.errors import UserError

WINDOW = 10                # R_window (the paper; OpenSeqSLAM's contrastEnhancement.R)
VELOCITY = (0.8, 1.2)      # OpenSeqSLAM's matching.vmin, matching.vmax, times the nominal velocity
STD_FLOOR = 1e-6           # a window's standard deviation is at least this share of its mean distance
_NAME = re.compile(r"^(?P<method>.+)\+seq(?P<length>[1-9]\d*)$")


@dataclasses.dataclass(frozen=True)
class SequenceParams:
    """L (`length`, query frames per sequence), the velocity range (reference frames per query frame) and
    R_window (`window`, references of the contrast normalisation)."""

    length: int
    v_min: float = VELOCITY[0]
    v_max: float = VELOCITY[1]
    window: int = WINDOW

    def validate(self) -> SequenceParams:
        """Self, after checking the settings; a UserError names the flag that does not fit."""
        if not isinstance(self.length, int) or self.length < 1:
            raise UserError(f"--sequence {self.length}: a sequence holds at least 1 query frame")
        if not (math.isfinite(self.v_min) and math.isfinite(self.v_max) and 0 < self.v_min <= self.v_max):
            raise UserError(f"--sequence-velocity {self.v_min:g} {self.v_max:g}: need 0 < VMIN <= VMAX "
                            "(reference frames per query frame)")
        if not isinstance(self.window, int) or self.window < 2:
            raise UserError(f"--sequence-window {self.window}: the contrast window needs at least 2 references")
        return self

    @property
    def half_window(self) -> int:
        return self.window // 2

    def moves(self) -> list[int]:
        """The distinct whole-reference moves over the L - 1 steps of a sequence within the velocity range."""
        steps = self.length - 1
        if steps == 0:
            return [0]
        low, high = math.ceil(self.v_min * steps - 1e-9), math.floor(self.v_max * steps + 1e-9)
        return list(range(low, high + 1)) or [round((self.v_min + self.v_max) / 2 * steps)]

    def offsets(self) -> np.ndarray:
        """(moves, L) int64: how many references before the end each frame j = 0 .. L-1 of a trajectory lies."""
        j = np.arange(self.length)
        return np.array([j * m // max(1, self.length - 1) for m in self.moves()], dtype=np.int64)

    def record(self) -> dict:
        return {"algorithm": "SeqSLAM (Milford & Wyeth 2012), OpenSeqSLAM defaults", "length": self.length,
                "velocity": [self.v_min, self.v_max], "moves": self.moves(), "window": self.window}


def sequence_name(method: str, length: int) -> str:
    """`METHOD+seqL`, the name of a method's sequence-matched results."""
    return f"{method}+seq{length}"


def single_image_name(name: str) -> str | None:
    """METHOD of a `METHOD+seqL` name, else None."""
    match = _NAME.match(name)
    return match["method"] if match else None


def score_offset(window: int) -> float:
    """2h / sqrt(2h + 1): no z-score over the 2h + 1 references of a window lies below minus this."""
    n = 2 * (window // 2) + 1
    return (n - 1) / math.sqrt(n)


def normalise_columns(dist, first: int, start: int, stop: int, n_refs: int, half: int) -> np.ndarray:
    """Contrast-normalised D^ (rows x (stop - start), float32) of references `start`..`stop` from `dist`, the
    distances to references `first` .. `first + dist.shape[1]`, which must hold every window (clipped to
    0 .. n_refs - 1) of those references."""
    shift = np.asarray(dist, dtype=np.float64).mean(axis=1, keepdims=True)
    d = np.asarray(dist, dtype=np.float64) - shift   # centred rows: the running sums lose nothing to cancellation
    zeros = np.zeros((len(d), 1))
    cs, cs2 = (np.concatenate([zeros, np.cumsum(x, axis=1)], axis=1) for x in (d, d * d))
    cols = np.arange(start, stop)
    lo, hi = np.maximum(cols - half, 0) - first, np.minimum(cols + half, n_refs - 1) - first + 1
    if lo.min(initial=0) < 0 or hi.max(initial=0) > d.shape[1]:
        raise ValueError("the distances do not cover the windows of the references asked for")
    total, total_sq, count = cs[:, hi] - cs[:, lo], cs2[:, hi] - cs2[:, lo], (hi - lo)[None].astype(np.float64)
    return _z(d[:, cols - first], total, total_sq, count, shift).astype(np.float32)


def _z(centre, total, total_sq, count, shift):
    """(centre - mean) / std of windows given by the sum, sum of squares and size of values moved by -`shift`
    (sample std, as MATLAB's; at least STD_FLOOR of the windows' true mean distance)."""
    mean = total / count
    var = np.maximum(total_sq - total * mean, 0.0) / np.maximum(count - 1, 1)
    return (centre - mean) / np.maximum(np.sqrt(var), STD_FLOOR * np.abs(mean + shift))


def window_z(dist_windows: np.ndarray, valid: np.ndarray, half: int) -> np.ndarray:
    """D^ at the centres of windows (..., 2h + 1) of distances, `valid` False beyond the database's ends."""
    d = np.where(valid, np.asarray(dist_windows, dtype=np.float64), 0.0)
    count = valid.sum(axis=-1).astype(np.float64)
    shift = d.sum(axis=-1) / count
    c = np.where(valid, d - shift[..., None], 0.0)
    return _z(c[..., half], c.sum(axis=-1), (c * c).sum(axis=-1), count, shift).astype(np.float32)


def trajectory_scores(dhat: np.ndarray, first: int, start: int, stop: int, offsets: np.ndarray) -> np.ndarray:
    """Mean D^ of the best trajectory ending at each reference `start`..`stop`, per query (rows x (stop - start));
    `dhat` (queries in time order) holds references `first` .. and reaches back `offsets.max()` references before
    `start` (or to reference 0)."""
    rows = dhat.shape[0]
    count = np.minimum(np.arange(1, rows + 1), offsets.shape[1]).astype(dhat.dtype)[:, None]
    best = None
    for row in offsets:
        acc = np.zeros((rows, stop - start), dtype=dhat.dtype)
        for j, off in enumerate(row[:rows].tolist()):
            if start - off >= first:
                cells = dhat[:rows - j, start - off - first:stop - off - first]
            else:   # before reference 0: clipped to it
                cells = dhat[:rows - j, np.maximum(np.arange(start, stop) - off, 0) - first]
            acc[j:] += cells
        acc /= count
        best = acc if best is None else np.minimum(best, acc)
    return best


def sequence_scores(dist: np.ndarray, params: SequenceParams) -> np.ndarray:
    """(queries x references) sequence scores of a whole difference matrix `dist`, rows and columns in time order:
    the mean normalised difference of each query's best trajectory ending at each reference (lower is better)."""
    params.validate()
    dist = np.asarray(dist)
    n_refs = dist.shape[1]
    dhat = normalise_columns(dist, 0, 0, n_refs, n_refs, params.half_window)
    return trajectory_scores(dhat, 0, 0, n_refs, params.offsets())


def sparse_scores(cells: np.ndarray, values: np.ndarray, penalty: np.ndarray, query: np.ndarray, ref: np.ndarray,
                  n_refs: int, offsets: np.ndarray) -> np.ndarray:
    """The `trajectory_scores` of the (query, ref) endpoints given, from D^ known only at `cells` (sorted keys
    query * n_refs + ref) with `values`; a cell not among them counts `penalty[query]`."""
    best = np.full(len(query), np.inf)
    count = np.minimum(query + 1, offsets.shape[1])
    for row in offsets:
        acc = np.zeros(len(query))
        for j, off in enumerate(row.tolist()):
            has = query >= j
            keys = (query[has] - j) * n_refs + np.maximum(ref[has] - off, 0)
            at = np.minimum(np.searchsorted(cells, keys), len(cells) - 1)
            acc[has] += np.where(cells[at] == keys, values[at], penalty[query[has] - j])
        best = np.minimum(best, acc / count)
    return best
