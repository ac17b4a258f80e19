"""What `vpr-night query` prints beside each method's matches: their recall and what a compressed index or
the search through candidates loses."""

from __future__ import annotations

from vpr_night.exact import exact_search


def compression_note(index, queries, matches, skip_exact: bool) -> str:
    """The query command's note: recall@1 at 25 m of `matches` and, for a compressed index, what exact search
    gives and it loses."""
    from vpr_night.recall import top1_recall

    info, rerank = index.info, matches.record["rerank"]
    if not matches.record["labelled"]:
        return f"no positions (--no-labels): no recall; {info['kind']}" + (f", rerank {rerank}" if rerank else "")
    ref_pos = index.refs[["northing", "easting"]].to_numpy()
    r1 = top1_recall(queries.frames.positions, ref_pos, matches.neighbours)
    note = f"recall@1 at 25 m: {100 * r1:.1f}% with {info['kind']}" + (f", rerank {rerank}" if rerank else "")
    if info["factory"] != "Flat" and not skip_exact:
        exact = top1_recall(queries.frames.positions, ref_pos, exact_search(index.store, queries.array, 1)[1])
        note += f"; exact: {100 * exact:.1f}%, lost {100 * (exact - r1):.1f} points"
    return note


def sequence_note(index, queries, sequences, skip_exact: bool) -> str:
    """The query command's note for sequence matches: recall@1 at 25 m, their settings and, searched through
    candidates, what the exhaustive sequence search gives and they lose."""
    from vpr_night import api
    from vpr_night.recall import top1_recall

    seq = sequences.record["sequence"]
    note = (f"SeqSLAM L={seq['length']}, velocity {seq['velocity'][0]:.2f}-{seq['velocity'][1]:.2f} (moves "
            f"{', '.join(map(str, seq['moves']))}), window {seq['window']}, candidates {seq['candidates']}")
    if not sequences.record["labelled"]:
        return f"no positions (--no-labels): no recall; {note}"
    ref_pos = index.refs[["northing", "easting"]].to_numpy()
    r1 = top1_recall(queries.frames.positions, ref_pos, sequences.neighbours)
    note = f"recall@1 at 25 m: {100 * r1:.1f}% with {note}"
    if seq["candidates"] != "all" and not skip_exact:
        exhaustive = api.search_sequences(index, queries, seq["length"], 1, 0, tuple(seq["velocity"]), seq["window"])
        exact = top1_recall(queries.frames.positions, ref_pos, exhaustive.neighbours)
        note += f"; exhaustive: {100 * exact:.1f}%, lost {100 * (exact - r1):.1f} points"
    return note
