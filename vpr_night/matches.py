"""The matches table written by `vpr-night query` and read by `vpr-night recall-curve`.

One row per (query, rank): `query_timestamp, query_northing, query_easting, rank, ref_timestamp,
ref_northing, ref_easting, distance, gps_error_m`. `rank` starts at 1; `distance` is the Euclidean
descriptor distance; `gps_error_m` the planar distance between the two GPS (UTM) positions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from adfa.cli_tools import UserError

COLUMNS = ("query_timestamp", "query_northing", "query_easting", "rank", "ref_timestamp", "ref_northing",
           "ref_easting", "distance", "gps_error_m")


def matches_table(query_timestamps: np.ndarray, query_positions: np.ndarray, ref_timestamps: np.ndarray,
                  ref_positions: np.ndarray, neighbours: np.ndarray, distances: np.ndarray):
    """A DataFrame of the ranked references `neighbours` (queries x k indices into the references)."""
    import pandas as pd

    n_query, k = neighbours.shape
    q = np.repeat(np.arange(n_query), k)
    r = neighbours.reshape(-1)
    q_pos, r_pos = query_positions[q], ref_positions[r]
    return pd.DataFrame({
        "query_timestamp": np.asarray(query_timestamps, dtype=np.int64)[q],
        "query_northing": q_pos[:, 0], "query_easting": q_pos[:, 1],
        "rank": np.tile(np.arange(1, k + 1), n_query),
        "ref_timestamp": np.asarray(ref_timestamps, dtype=np.int64)[r],
        "ref_northing": r_pos[:, 0], "ref_easting": r_pos[:, 1],
        "distance": distances.reshape(-1).astype(np.float64),
        "gps_error_m": np.linalg.norm(q_pos - r_pos, axis=1),
    }, columns=list(COLUMNS))


def read_matches(path: str | Path):
    """Read a matches CSV, checking its columns and ranks; a UserError names the file and the problem."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: matches file not found (run `vpr-night query` first)")
    try:
        table = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as err:
        raise UserError(f"{path}: not a readable CSV ({err})") from None
    missing = [c for c in COLUMNS if c not in table.columns]
    if missing:
        raise UserError(f"{path}: missing column(s) {', '.join(missing)}; expected {', '.join(COLUMNS)}")
    if table.empty:
        raise UserError(f"{path}: holds no matches")
    if table[list(COLUMNS)].isna().any().any():
        raise UserError(f"{path}: has empty cells")
    if (table["rank"] < 1).any():
        raise UserError(f"{path}: ranks start at 1")
    return table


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
