"""Sequence matching (`vpr_night.sequence`) between query descriptors and a reference store (N x d, memory-mapped):
frames put in timestamp order, then either every reference scored (exhaustive: the difference matrix built one
block of references at a time, never queries x N at once) or only the trajectories through each query frame's
top-K candidates (`with_candidates`)."""

from __future__ import annotations

import numpy as np

from adfa.core.errors import UserError
from vpr_night.sequence import (
    SequenceParams,
    normalise_columns,
    score_offset,
    sparse_scores,
    trajectory_scores,
    window_z,
)

EXHAUSTIVE_MAX = 20_000         # references searched exhaustively by default; above, each frame's top CANDIDATES
CANDIDATES = 50
BLOCK_ELEMENTS = 1 << 22        # queries x references of one block of the difference matrix (16 MiB of float32)
MIN_BLOCK = 64


def time_order(timestamps, what: str) -> np.ndarray:
    """The order that sorts `timestamps`; a repeated timestamp leaves the order unknown and is refused."""
    stamps = np.asarray(timestamps, dtype=np.int64)
    order = np.argsort(stamps, kind="stable")
    repeated = np.flatnonzero(stamps[order][1:] == stamps[order][:-1])
    if repeated.size:
        raise UserError(f"{what}: timestamp {stamps[order][repeated[0]]} appears twice; sequence matching orders "
                        "the frames by time")
    return order


def candidate_count(candidates: int | None, n_refs: int, top_k: int) -> int:
    """Candidates per query frame, 0 for the exhaustive search: `candidates` (None: 0 up to EXHAUSTIVE_MAX
    references, else CANDIDATES) clamped to the database with a warning; fewer than `top_k` is refused."""
    import warnings

    if candidates is not None and candidates < 0:
        raise UserError(f"--sequence-candidates {candidates}: a count of references (0: exhaustive)")
    if candidates is None:
        candidates = 0 if n_refs <= EXHAUSTIVE_MAX else max(CANDIDATES, top_k)
    if candidates > n_refs:
        warnings.warn(f"--sequence-candidates {candidates} exceeds the {n_refs} references in the index; using "
                      f"{n_refs}", stacklevel=2)
        candidates = n_refs
    if 0 < candidates < top_k:
        raise UserError(f"--sequence-candidates {candidates}: fewer than the {top_k} references ranked per query "
                        "(--top-k); the ranks come from the candidates' trajectories")
    return candidates


def nominal_velocity(query_positions, ref_positions) -> float:
    """Reference frames per query frame: the ratio of the median GPS steps between consecutive frames (1 for two
    traverses sampled at the same spacing); 1 where the references give no step."""
    def step(positions):
        moves = np.linalg.norm(np.diff(np.asarray(positions, dtype=np.float64), axis=0), axis=1)
        moves = moves[np.isfinite(moves) & (moves > 0)]
        return float(np.median(moves)) if moves.size else None

    query, ref = step(query_positions), step(ref_positions)
    return query / ref if query and ref else 1.0


def _distances(queries: np.ndarray, refs: np.ndarray) -> np.ndarray:
    """Euclidean distances (queries x refs) of float32 rows, through one matrix product."""
    sq = np.einsum("ij,ij->i", queries, queries)[:, None] + np.einsum("ij,ij->i", refs, refs)[None] \
        - 2 * queries @ refs.T
    return np.sqrt(np.maximum(sq, 0))


def _rows(store, order, lo: int, hi: int) -> np.ndarray:
    rows = store[lo:hi] if order is None else store[order[lo:hi]]
    return np.ascontiguousarray(rows, dtype=np.float32)


def _best_k(scores: np.ndarray, refs: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Per row, the k smallest scores with their references, ordered by score then reference."""
    if scores.shape[1] > k:
        keep = np.argpartition(scores, k - 1, axis=1)[:, :k]
        scores, refs = np.take_along_axis(scores, keep, 1), np.take_along_axis(refs, keep, 1)
    order = np.lexsort((refs, scores), axis=1)
    return np.take_along_axis(scores, order, 1), np.take_along_axis(refs, order, 1)


def exhaustive(store, queries: np.ndarray, params: SequenceParams, k: int, order: np.ndarray | None = None):
    """(scores, references), queries x k: every reference's sequence score, queries in time order and the store
    read in `order` (None: as it is), which the returned references index."""
    n_refs, rows = len(store), len(queries)
    half, offsets = params.half_window, params.offsets()
    reach = int(offsets.max())
    width = max(MIN_BLOCK, BLOCK_ELEMENTS // max(1, rows))
    queries = np.ascontiguousarray(queries, dtype=np.float32)
    best = (np.zeros((rows, 0)), np.zeros((rows, 0), dtype=np.int64))
    for start in range(0, n_refs, width):
        stop = min(n_refs, start + width)
        first, last = max(0, start - reach - half), min(n_refs, stop + half)
        dist = _distances(queries, _rows(store, order, first, last))
        near = max(0, start - reach)
        dhat = normalise_columns(dist, first, near, stop, n_refs, half)
        scores = trajectory_scores(dhat, near, start, stop, offsets).astype(np.float64)
        refs = np.broadcast_to(np.arange(start, stop), scores.shape)
        best = _best_k(np.concatenate([best[0], scores], 1), np.concatenate([best[1], refs], 1), k)
    return best


def _candidate_cells(store, queries, candidates, n_refs, half, order):
    """(keys query * n_refs + ref, D^ there, each frame's largest D^): each query frame's candidates, normalised
    over their windows, whose distances are computed frame by frame (a product over several frames' references
    would compute mostly distances no window needs)."""
    span = np.arange(-half, half + 1)
    values = np.empty(candidates.shape, dtype=np.float32)
    for row, near in enumerate(candidates):
        cells = near[:, None] + span                                      # (K, 2h + 1)
        valid = (cells >= 0) & (cells < n_refs)
        unique, where = np.unique(cells[valid], return_inverse=True)
        refs = np.ascontiguousarray(store[unique] if order is None else store[order[unique]], dtype=np.float32)
        windows = np.zeros(cells.shape, dtype=np.float32)
        windows[valid] = _distances(np.ascontiguousarray(queries[row:row + 1], dtype=np.float32), refs)[0, where]
        values[row] = window_z(windows, valid, half)
    keys = np.arange(len(queries))[:, None] * n_refs + candidates
    flat = np.argsort(keys, axis=None)
    return keys.reshape(-1)[flat], values.reshape(-1)[flat], values.max(axis=1)


def _endpoints(candidates, offsets, n_refs) -> tuple[np.ndarray, np.ndarray]:
    """(query, reference) pairs, each once: the ends of the trajectories through a candidate of any frame of a
    query's sequence."""
    rows = len(candidates)
    keys = []
    for j in range(min(offsets.shape[1], rows)):
        ends = candidates[:rows - j, :, None] + np.unique(offsets[:, j])   # frame q - j's candidates, moved on
        query = np.broadcast_to(np.arange(j, rows)[:, None, None], ends.shape)
        inside = ends < n_refs
        keys.append(query[inside] * n_refs + ends[inside])
    keys = np.unique(np.concatenate(keys))
    return keys // n_refs, keys % n_refs


def with_candidates(store, queries: np.ndarray, candidates: np.ndarray, params: SequenceParams, k: int,
                    order: np.ndarray | None = None):
    """(scores, references), queries x k, from `candidates` (queries x K references, K >= k), queries in time
    order and references as the store read in `order` indexes them: D^ is computed only at each frame's
    candidates (over their windows) and a frame's other references count as its worst candidate; the trajectories
    scored are those through any candidate of the sequence. With K = N it is the exhaustive search."""
    n_refs, half, offsets = len(store), params.half_window, params.offsets()
    cells, values, penalty = _candidate_cells(store, queries, candidates, n_refs, half, order)
    query, ref = _endpoints(candidates, offsets, n_refs)
    scores = sparse_scores(cells, values, penalty, query, ref, n_refs, offsets)
    rank = np.lexsort((ref, scores, query))
    query, ref, scores = query[rank], ref[rank], scores[rank]
    start = np.searchsorted(query, np.arange(len(queries)))
    pick = start[:, None] + np.arange(k)
    return scores[pick], ref[pick]


def search_sequences(store, ref_timestamps, queries: np.ndarray, query_timestamps, params: SequenceParams, k: int,
                     candidates: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(distances, reference indices), queries x k in the queries' own order, references as the store holds them:
    each query's k best sequence matches, exhaustive or through `candidates` (queries x K store rows, K >= k).
    The distances are the sequence scores plus `score_offset`, never negative."""
    params.validate()
    ref_order = time_order(ref_timestamps, "the references")
    query_order = time_order(query_timestamps, "the queries")
    if len(ref_timestamps) != len(store):
        raise UserError(f"{len(ref_timestamps)} reference timestamps for a store of {len(store)} descriptors")
    inverse = np.empty_like(ref_order)
    inverse[ref_order] = np.arange(len(ref_order))
    order = None if (ref_order == np.arange(len(ref_order))).all() else ref_order
    sorted_queries = np.asarray(queries)[query_order]
    if candidates is None:
        scores, refs = exhaustive(store, sorted_queries, params, k, order)
    else:
        scores, refs = with_candidates(store, sorted_queries, inverse[np.asarray(candidates)[query_order]], params,
                                       k, order)
    distances, neighbours = np.empty(scores.shape), np.empty(refs.shape, dtype=np.int64)
    distances[query_order] = np.maximum(scores + score_offset(params.window), 0.0)
    neighbours[query_order] = ref_order[refs]
    return distances, neighbours
