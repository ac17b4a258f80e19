"""Fault suite, inputs: binary text files, malformed matches tables and out-of-range numeric arguments all end
in a clear error (exit 2, the file or flag named), never a traceback or a silently changed result."""

import numpy as np
import pandas as pd
import pytest
from test_data_fixtures import write_traverse

from adfa.cli import main as adfa_main
from adfa.cli_tools import UserError
from adfa.data import Traverse
from vpr_night.cli import main as vpr_main
from vpr_night.matches import COLUMNS, matches_table, read_matches

BINARY = b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe binary"


@pytest.mark.parametrize("name", ["stereo.timestamps", "gps/ins.csv", "vo/vo.csv"])
@pytest.mark.parametrize("content", [BINARY, "timestamp,caf\xe9\n".encode("latin-1")])
def test_binary_or_mis_encoded_text_files_are_named(tmp_path, name, content):
    folder, *_ = write_traverse(tmp_path / "t", n=4)
    (folder / name).write_bytes(content)
    with pytest.raises(UserError, match=rf"{name}: line \d+: (binary content|not UTF-8 text)"):
        Traverse(folder).pose_table("vo")


def _matches(tmp_path, n_query=3, k=2, seed=0):
    rng = np.random.default_rng(seed)
    table = matches_table(np.arange(n_query) + 100, rng.uniform(0, 50, (n_query, 2)), np.arange(10),
                          rng.uniform(0, 50, (10, 2)), rng.integers(0, 10, (n_query, k)),
                          rng.uniform(0, 2, (n_query, k)))
    return table, tmp_path / "m.csv"


@pytest.mark.parametrize(("column", "row", "value", "message"), [
    ("rank", 1, "1.5", "line 3: rank must be an integer, got '1.5'"),
    ("rank", 0, "one", "line 2: rank must be an integer, got 'one'"),
    ("distance", 2, "far", "line 4: distance must be a finite number >= 0, got 'far'"),
    ("distance", 0, "-0.5", "line 2: distance must be a finite number >= 0, got '-0.5'"),
    ("gps_error_m", 3, "nan", "line 5: gps_error_m must be a finite number >= 0, got 'nan'"),
    ("query_northing", 0, "", "line 2: query_northing must be a finite number, got ''"),
    ("rank", 1, "1", "line 3: query 100 has rank 1 twice"),
    ("rank", 0, "3", "query 100 lacks rank 1"),
    ("rank", 1, "3", "query 100 lacks a rank between 1 and 3"),
    ("rank", 0, "-1", "line 2: ranks start at 1"),
])
def test_malformed_matches_name_the_line_and_problem(tmp_path, column, row, value, message):
    table, path = _matches(tmp_path)
    text = table.astype(str)
    text.loc[row, column] = value
    text.to_csv(path, index=False)
    with pytest.raises(UserError, match=f"m.csv: {message}"):
        read_matches(path)


def test_binary_matches_file_is_named(tmp_path):
    (tmp_path / "m.csv").write_bytes(BINARY)
    with pytest.raises(UserError, match=r"m.csv: line \d+: binary content"):
        read_matches(tmp_path / "m.csv")


@pytest.mark.parametrize("seed", range(12))
def test_matches_reader_round_trips_and_flags_any_corrupted_cell(tmp_path, seed):
    """Property test over random tables: a written table reads back equal; one corrupted cell is an error
    naming its line and column."""
    rng = np.random.default_rng(seed)
    table, path = _matches(tmp_path, n_query=int(rng.integers(1, 6)), k=int(rng.integers(1, 4)), seed=seed)
    table.to_csv(path, index=False)
    pd.testing.assert_frame_equal(read_matches(path), table, check_dtype=False)
    row, column = int(rng.integers(len(table))), str(rng.choice(COLUMNS))
    bad = table.astype(str)
    bad.loc[row, column] = str(rng.choice(["x", "inf", "1e", "-", "--3"]))
    bad.to_csv(path, index=False)
    with pytest.raises(UserError, match=f"line {row + 2}: {column} must be"):
        read_matches(path)


@pytest.mark.parametrize(("main", "argv", "flag"), [
    (vpr_main, ["recall-curve", "--max-radius", "nan"], "--max-radius"),
    (vpr_main, ["recall-curve", "--max-radius", "1e9"], "--max-radius"),
    (vpr_main, ["recall-curve", "--bootstrap", "10"], "--bootstrap"),
    (vpr_main, ["index", "--traverse", "day", "--spacing", "-2"], "--spacing"),
    (vpr_main, ["index", "--traverse", "day", "--batch-size", "0"], "--batch-size"),
    (vpr_main, ["index", "--traverse", "day", "--first-n", "-5"], "--first-n"),
    (vpr_main, ["index", "--traverse", "day", "--size", "0", "64"], "--size"),
    (vpr_main, ["query", "--traverse", "night", "--top-k", "0"], "--top-k"),
    (vpr_main, ["export-vpr-folder", "--as", "queries", "--out", "x", "--quality", "101"], "--quality"),
    (adfa_main, ["eval-depth", "--pred-depths", "p.npy", "--gt-depths", "g.npz", "--max-depth", "nan"],
     "--max-depth"),
    (adfa_main, ["export-gt", "--window-us", "-1"], "--window-us"),
    (adfa_main, ["predict", "--model", "m", "--images", "i", "--out", "o", "--batch-size", "0"], "--batch-size"),
    (adfa_main, ["train-day", "--out", "r", "--batch-size", "0"], "--batch-size"),
    (adfa_main, ["train-day", "--out", "r", "--learning-rate", "nan"], "--learning-rate"),
    (adfa_main, ["train-day", "--out", "r", "--steps", "-3"], "--steps"),
    (adfa_main, ["train-day", "--out", "r", "--val-every", "0"], "--val-every"),
    (adfa_main, ["train-night", "--out", "r", "--night-learning-rate", "-1"], "--night-learning-rate"),
    (adfa_main, ["train-cyclegan", "--out", "r", "--steps", "0"], "--steps"),
    (vpr_main, ["train-baseline", "--method", "obj-c5", "--out", "r", "--steps", "0"], "--steps"),
])
def test_numeric_arguments_out_of_range_exit_2_naming_the_flag(capsys, main, argv, flag):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {flag}" in err and "expected" in err and "Traceback" not in err
