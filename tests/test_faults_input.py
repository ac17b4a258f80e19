"""Fault suite, inputs: binary text files, malformed matches tables and out-of-range numeric arguments all end
in a clear error (exit 2, the file or flag named), never a traceback or a silently changed result."""

import numpy as np
import pandas as pd
import pytest
from data_fixtures import write_traverse
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from adfa.cli import main as adfa_main
from adfa.core.errors import UserError
from adfa.data import Traverse
from adfa.data.bad_input import Problems
from adfa.data.csv_table import read_typed_csv
from adfa.data.ins import read_ins
from adfa.data.layout import INS_COLUMNS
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



@pytest.mark.parametrize(("edit", "message", "frames_skipping"), [
    (lambda lines: [], "stereo.timestamps: no timestamps", None),
    (lambda lines: lines[:2] + lines[1:], "stereo.timestamps: line 3: duplicated timestamp", 3),
])
def test_an_empty_or_repeating_timestamps_file_is_named(tmp_path, capsys, edit, message, frames_skipping):
    folder, *_ = write_traverse(tmp_path / "t", n=4, scene_boxes=True)
    path, out = folder / "stereo.timestamps", tmp_path / "gt.npz"
    path.write_text("".join(edit(path.read_text().splitlines(keepends=True))))
    argv = ["export-gt", "--traverse", str(folder), "--out", str(out)]
    assert adfa_main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and not out.exists()
    assert adfa_main([*argv, "--skip-bad"]) == (2 if frames_skipping is None else 0)
    if frames_skipping is not None:  # the repeated line is left out, its frame kept once
        assert len(np.load(out)["timestamps"]) == 4 and "1 unreadable line" in capsys.readouterr().out


def test_a_gps_table_with_nan_or_out_of_range_positions_is_named(tmp_path, capsys):
    images = tmp_path / "images"
    images.mkdir()
    for name in "abc":
        (images / f"{name}.png").write_bytes(b"")  # the table is read before any image
    for latitude, longitude, message in (("nan", "-1.2", "line 3: latitude nan lies outside the WGS84 range"),
                                         ("51.7", "-200", "line 3: longitude -200 lies outside the WGS84 range"),
                                         ("51.7", "", "line 3: longitude is not a number: ''")):
        (tmp_path / "gps.csv").write_text(f"image,latitude,longitude\na.png,51.7,-1.2\nb.png,{latitude},{longitude}"
                                          "\nc.png,51.7,-1.2\n")
        assert vpr_main(["index", "--images", str(images), "--gps", str(tmp_path / "gps.csv"), "--workdir",
                         str(tmp_path / "w"), "--profile", "tiny", "--method", "obj-c5"]) == 2
        err = capsys.readouterr().err
        assert f"gps.csv: {message}" in err and "Traceback" not in err


def test_matches_of_other_queries_are_not_compared(tmp_path, capsys):
    """Two methods' matches of as many queries but other ones (other timestamps) are no paired comparison."""
    for name, first in (("md2-c5", 100), ("ours", 200)):
        table, _ = _matches(tmp_path)
        table["query_timestamp"] += first - 100
        table.to_csv(tmp_path / f"{name}.csv", index=False)
    assert vpr_main(["recall-curve", "--matches", str(tmp_path / "md2-c5.csv"), str(tmp_path / "ours.csv"),
                     "--out", str(tmp_path / "out"), "--bootstrap", "100"]) == 2
    err = capsys.readouterr().err
    assert "ours.csv and" in err and "md2-c5.csv hold other queries (3 and 3, 0 shared)" in err
    assert not (tmp_path / "out" / "recall_curve.json").exists()


@pytest.mark.parametrize(("sidecar", "message"), [
    ("[1, 2]", "m.json: not a JSON object"),
    ('{"index_dir": 5}', "m.json: index_dir must be text, got 5"),
    ('{"database_size": "20"}', "m.json: database_size must be an integer, got '20'"),
    ('{"weights": ', "m.json: not valid JSON"),
])
def test_a_malformed_record_beside_a_matches_file_is_named(tmp_path, capsys, sidecar, message):
    table, path = _matches(tmp_path)
    table.to_csv(path, index=False)
    path.with_suffix(".json").write_text(sidecar)
    assert vpr_main(["recall-curve", "--matches", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err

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


PROPERTY = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
TEXT_CELL = st.text(st.characters(blacklist_categories=("Cc", "Cs", "Zl", "Zp")), max_size=6)  # text, one line
NOT_A_NUMBER = st.sampled_from(["x", "inf", "-inf", "nan", "1e", "-", "--3", "1,5", "0x10", ""])


@st.composite
def matches_tables(draw):
    """A matches table of 1-5 queries with 1-3 ranks each, positions and distances drawn by hypothesis."""
    n_query, k = draw(st.integers(1, 5)), draw(st.integers(1, 3))
    coordinate = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
    positions = draw(arrays(np.float64, (n_query + 10, 2), elements=coordinate))
    neighbours = draw(arrays(np.int64, (n_query, k), elements=st.integers(0, 9)))
    distances = draw(arrays(np.float64, (n_query, k), elements=st.floats(0, 1e6)))
    return matches_table(np.arange(n_query) + 100, positions[:n_query], np.arange(10), positions[n_query:],
                         neighbours, distances)


@PROPERTY
@given(table=matches_tables(), data=st.data())
def test_matches_reader_round_trips_and_flags_any_corrupted_cell(tmp_path, table, data):
    """A written table reads back equal; one cell made non-numeric or non-finite is an error naming its line
    and column."""
    path = tmp_path / "m.csv"
    table.to_csv(path, index=False)
    pd.testing.assert_frame_equal(read_matches(path), table, check_dtype=False)
    row, column = data.draw(st.integers(0, len(table) - 1)), data.draw(st.sampled_from(COLUMNS))
    bad = table.astype(str)
    bad.loc[row, column] = data.draw(NOT_A_NUMBER)
    bad.to_csv(path, index=False)
    with pytest.raises(UserError, match=f"m.csv: line {row + 2}: {column} must be"):
        read_matches(path)


@PROPERTY
@given(table=matches_tables(), data=st.data())
def test_matches_reader_refuses_any_broken_ranking(tmp_path, table, data):
    """A rank moved below 1, onto another rank of its query or past the last one is an error naming the query."""
    row = data.draw(st.integers(0, len(table) - 1))
    query, k = table["query_timestamp"].iloc[row], int(table["rank"].max())
    table.loc[row, "rank"] = data.draw(st.sampled_from([0, -3, k + 1, k + 5] + [r for r in range(1, k + 1)
                                                                                if r != table["rank"].iloc[row]]))
    table.to_csv(tmp_path / "m.csv", index=False)
    with pytest.raises(UserError, match=f"m.csv: (line {row + 2}: ranks start at 1|.*query {query} (has rank|lacks))"):
        read_matches(tmp_path / "m.csv")


@PROPERTY
@given(content=st.binary(max_size=300) | st.text(max_size=300).map(str.encode))
def test_any_bytes_as_a_csv_input_end_in_a_clear_error_or_a_table(tmp_path, content):
    """Whatever the bytes, the matches reader and the INS reader (with and without skipping) raise only
    UserErrors naming the file."""
    path = tmp_path / "t.csv"
    path.write_bytes(content)
    for read in (read_matches, lambda p: read_ins(p, Problems(False)), lambda p: read_ins(p, Problems(True))):
        try:
            read(path)
        except UserError as err:
            assert str(err).startswith(str(path))


@PROPERTY
@given(values=st.lists(st.floats(allow_nan=False, allow_infinity=False) | st.integers(-2**53, 2**53)
                       | NOT_A_NUMBER | TEXT_CELL, min_size=1,
                       max_size=8))
def test_typed_csv_columns_read_exactly_the_finite_numbers(tmp_path, values):
    """A "float" column reads back the numbers written, or names the line of the first cell that is none."""
    path = tmp_path / "t.csv"
    pd.DataFrame({"x": [str(v) for v in values]}).to_csv(path, index=False)
    cells = pd.read_csv(path, dtype=str, keep_default_na=False)["x"].str.strip()
    numbers = pd.to_numeric(cells, errors="coerce").to_numpy(dtype=np.float64)
    finite = np.isfinite(numbers)
    if finite.all():
        np.testing.assert_array_equal(read_typed_csv(path, {"x": "float"})["x"].to_numpy(), numbers)
    else:
        with pytest.raises(UserError, match=f"t.csv: line {int(np.argmin(finite)) + 2}: x must be a finite number"):
            read_typed_csv(path, {"x": "float"})


@PROPERTY
@given(n_rows=st.integers(2, 8), data=st.data())
def test_ins_rows_with_a_bad_field_are_skipped_by_line_or_named(tmp_path, n_rows, data):
    """An ins.csv row whose numeric field is not a finite number is named with its line, or with skipping
    left out while every other row reads back."""
    rows = [[str(1000 * (i + 1)), *["1.5"] * (len(INS_COLUMNS) - 1)] for i in range(n_rows)]
    for row in rows:
        row[INS_COLUMNS.index("ins_status")], row[INS_COLUMNS.index("utm_zone")] = "INS_SOLUTION_GOOD", "30U"
    bad_row = data.draw(st.integers(0, n_rows - 1))
    numeric = [c for c in INS_COLUMNS[1:] if c not in ("ins_status", "utm_zone")]
    column = data.draw(st.sampled_from(numeric))
    rows[bad_row][INS_COLUMNS.index(column)] = data.draw(NOT_A_NUMBER)
    path = tmp_path / "ins.csv"
    path.write_text(",".join(INS_COLUMNS) + "\n" + "".join(",".join(r) + "\n" for r in rows))
    with pytest.raises(UserError, match=f"ins.csv: line {bad_row + 2}: ({column} is not|expected 15 fields)"):
        read_ins(path, Problems(False))
    problems = Problems(True)
    table, lines = read_ins(path, problems)
    assert list(lines) == [i + 2 for i in range(n_rows) if i != bad_row]
    assert len(problems.items) == 1 and problems.items[0][1].startswith(f"{path}: line {bad_row + 2}: ")
    assert len(table) == n_rows - 1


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
