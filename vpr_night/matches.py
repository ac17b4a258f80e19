"""The matches table written by `vpr-night query` and read by `vpr-night recall-curve`.

One row per (query, rank): `query_timestamp, query_northing, query_easting, rank, ref_timestamp,
ref_northing, ref_easting, distance, gps_error_m`. `rank` starts at 1; `distance` is the Euclidean
descriptor distance (for sequence matches, `METHOD+seqL`, the best trajectory's mean contrast-normalised
difference plus `vpr_night.sequence.score_offset`); `gps_error_m` the planar distance between the two GPS (UTM)
positions. Matches of unlabelled frames (`--no-labels` on either side) have no positions and no GPS error:
`query_timestamp, query_image, rank, ref_timestamp, ref_image, distance` (`UNLABELLED_COLUMNS`), the image files
relative to their folders; recall-curve refuses them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from adfa.core.errors import UserError

COLUMNS = ("query_timestamp", "query_northing", "query_easting", "rank", "ref_timestamp", "ref_northing",
           "ref_easting", "distance", "gps_error_m")
UNLABELLED_COLUMNS = ("query_timestamp", "query_image", "rank", "ref_timestamp", "ref_image", "distance")


def matches_table(query_timestamps: np.ndarray, query_positions: np.ndarray | None, ref_timestamps: np.ndarray,
                  ref_positions: np.ndarray | None, neighbours: np.ndarray, distances: np.ndarray,
                  query_images=None, ref_images=None):
    """A DataFrame of the ranked references `neighbours` (queries x k indices into the references): `COLUMNS`, or
    `UNLABELLED_COLUMNS` (with the images given) where either side has no positions."""
    import pandas as pd

    n_query, k = neighbours.shape
    q = np.repeat(np.arange(n_query), k)
    r = neighbours.reshape(-1)
    columns = {"query_timestamp": np.asarray(query_timestamps, dtype=np.int64)[q],
               "rank": np.tile(np.arange(1, k + 1), n_query),
               "ref_timestamp": np.asarray(ref_timestamps, dtype=np.int64)[r],
               "distance": distances.reshape(-1).astype(np.float64)}
    if query_positions is None or ref_positions is None:
        images = {"query_image": query_images, "ref_image": ref_images}
        columns.update({name: np.asarray(files)[q if name == "query_image" else r]
                        for name, files in images.items() if files is not None})
        return pd.DataFrame(columns, columns=[c for c in UNLABELLED_COLUMNS if c in columns])
    q_pos, r_pos = query_positions[q], ref_positions[r]
    columns.update({"query_northing": q_pos[:, 0], "query_easting": q_pos[:, 1], "ref_northing": r_pos[:, 0],
                    "ref_easting": r_pos[:, 1], "gps_error_m": np.linalg.norm(q_pos - r_pos, axis=1)})
    return pd.DataFrame(columns, columns=list(COLUMNS))


TYPES = {name: "int" if name in ("query_timestamp", "rank", "ref_timestamp") else
         "nonnegative" if name in ("distance", "gps_error_m") else "float" for name in COLUMNS}


def read_matches(path: str | Path):
    """Read a matches CSV, type-checking its columns and ranks (integers; each query ranked 1, 2, ... once;
    distances finite and non-negative); a UserError names the file, the line and the problem."""
    from adfa.data.csv_table import read_typed_csv

    path = Path(path)
    try:
        table = read_typed_csv(path, TYPES, "matches file not found (run `vpr-night query` first)", "matches")
    except UserError:
        if path.is_file() and _unlabelled(path):
            raise UserError(f"{path}: matches of unlabelled frames (`vpr-night query --no-labels`): no GPS "
                            "positions, so no recall to compute; `query --save-preds N` draws them") from None
        raise
    _check_ranks(path, table)
    return table


def _unlabelled(path: Path) -> bool:
    """Whether a matches file's header is that of unlabelled matches (`UNLABELLED_COLUMNS`)."""
    with path.open(errors="replace") as f:
        header = f.readline().strip().split(",")
    return "ref_image" in header and "gps_error_m" not in header


def _check_ranks(path: Path, table) -> None:
    """Every query ranked 1, 2, ..., k: no rank below 1, repeated or missing."""
    if (table["rank"] < 1).any():
        row = int(np.flatnonzero(table["rank"].to_numpy() < 1)[0])
        raise UserError(f"{path}: line {row + 2}: ranks start at 1, got {table['rank'].iloc[row]}")
    repeated = table.duplicated(["query_timestamp", "rank"])
    if repeated.any():
        row = int(np.flatnonzero(repeated.to_numpy())[0])
        raise UserError(f"{path}: line {row + 2}: query {table['query_timestamp'].iloc[row]} has rank "
                        f"{table['rank'].iloc[row]} twice")
    ranks = table.groupby("query_timestamp", sort=False)["rank"].agg(["min", "max", "count"])
    gaps = ranks[(ranks["min"] != 1) | (ranks["max"] != ranks["count"])]
    if len(gaps):
        low, high = int(gaps["min"].iloc[0]), int(gaps["max"].iloc[0])
        lacks = "rank 1" if low != 1 else f"a rank between 1 and {high}"
        raise UserError(f"{path}: query {gaps.index[0]} lacks {lacks} (ranks must run 1, 2, ... without gaps)")


def query_timestamps(table) -> np.ndarray:
    """The queries of a matches table, in file order (the rows of `error_matrix`)."""
    return table["query_timestamp"].drop_duplicates().to_numpy()


def error_matrix(table) -> np.ndarray:
    """GPS errors as (queries x ranks), queries in file order; NaN where a query has fewer ranks."""
    queries = query_timestamps(table)
    row = {ts: i for i, ts in enumerate(queries)}
    errors = np.full((len(queries), int(table["rank"].max())), np.nan)
    errors[table["query_timestamp"].map(row).to_numpy(), table["rank"].to_numpy() - 1] = table["gps_error_m"]
    return errors
