"""Fault suite, numbers out of range: integers beyond int64 (or below 0 where they count time) in timestamps
files, CSV tables, split files, GPS tables and VPR image names are errors naming the file, line and field,
never an OverflowError, nor a value rounded through float64."""

import cv2
import numpy as np
import pytest
from data_fixtures import write_traverse

from adfa.core.errors import UserError
from adfa.data import Traverse
from adfa.data.csv_table import read_typed_csv
from adfa.data.gps_table import read_gps_table
from adfa.data.splits import read_split
from vpr_night.vpr_folder import format_name, vpr_folder_frames

HUGE = str(2**63)  # one past int64's maximum
MAX = str(2**63 - 1)


def _edit_line(path, index, field, value, sep):
    lines = path.read_text().splitlines()
    parts = lines[index].split(sep)
    parts[field] = value
    lines[index] = sep.join(parts)
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize(("file", "index", "field", "sep", "value", "message"), [
    ("stereo.timestamps", 4, 0, " ", HUGE, f"stereo.timestamps: line 5: timestamp {HUGE} lies outside 0 to {MAX}"),
    ("stereo.timestamps", 0, 1, " ", "1" + "0" * 30, "stereo.timestamps: line 1: chunk 1000"),
    ("stereo.timestamps", 0, 0, " ", "-5", "stereo.timestamps: line 1: timestamp -5 lies outside 0 to"),
    ("gps/ins.csv", -1, 0, ",", "9" * 25, "ins.csv: line 32: timestamp 9999999999999999999999999 lies outside"),
    ("vo/vo.csv", -1, 1, ",", HUGE, f"vo.csv: line 12: destination_timestamp {HUGE} lies outside"),
])
def test_integers_beyond_int64_in_a_traverse_are_named(tmp_path, file, index, field, sep, value, message):
    folder, *_ = write_traverse(tmp_path / "t", n=5 if file != "vo/vo.csv" else 12)
    _edit_line(folder / file, index, field, value, sep)
    with pytest.raises(UserError, match=message):
        Traverse(folder).pose_table("vo") if file == "vo/vo.csv" else Traverse(folder)
    if file == "stereo.timestamps" and index == 4:  # with --skip-bad the line is left out and counted
        skipping = Traverse(folder, skip_bad=True)
        assert len(skipping) == 4 and skipping.skipped[0][0] == -1


def test_split_and_gps_tables_refuse_timestamps_beyond_int64(tmp_path):
    (tmp_path / "split.txt").write_text(f"5\n{HUGE}\n")
    with pytest.raises(UserError, match=f"split.txt: line 2: timestamp {HUGE} lies outside 0 to {MAX}"):
        read_split(tmp_path / "split.txt")
    (tmp_path / "split.txt").write_text("5\n\u00b2\n")  # str.isdigit() says yes, int() says no
    with pytest.raises(UserError, match="split.txt: line 2: expected one timestamp in microseconds"):
        read_split(tmp_path / "split.txt")
    images = tmp_path / "images"
    images.mkdir()
    for name in ("a.png", "b.png"):
        cv2.imwrite(str(images / name), np.zeros((8, 8, 3), np.uint8))
    table = tmp_path / "gps.csv"
    table.write_text(f"image,latitude,longitude,timestamp\na.png,51.7,-1.2,5\nb.png,51.7,-1.2,{HUGE}\n")
    with pytest.raises(UserError, match=f"gps.csv: line 3: timestamp {HUGE} lies outside 0 to {MAX}"):
        read_gps_table(images, table)
    table.write_text(f"image,latitude,longitude,timestamp\na.png,51.7,-1.2,5\nb.png,51.7,-1.2,{MAX}\n")
    assert read_gps_table(images, table).timestamps.tolist() == [5, 2**63 - 1]


def test_typed_csv_integers_are_exact_and_in_range(tmp_path):
    path = tmp_path / "m.csv"
    path.write_text(f"timestamp,northing,easting\n{2**53 + 1},1,2\n{MAX},1,2\n5.0,1,2\n")
    table = read_typed_csv(path, {"timestamp": "int", "northing": "float", "easting": "float"})
    assert table["timestamp"].tolist() == [2**53 + 1, 2**63 - 1, 5]  # not rounded through float64
    path.write_text(f"timestamp,northing,easting\n1,1,2\n{HUGE},1,2\n")
    with pytest.raises(UserError, match=f"m.csv: line 3: timestamp {HUGE} lies outside"):
        read_typed_csv(path, {"timestamp": "int", "northing": "float", "easting": "float"})


def test_a_vpr_image_name_with_a_timestamp_beyond_int64_is_named(tmp_path):
    folder = tmp_path / "ds" / "queries"
    folder.mkdir(parents=True)
    for i, stamp in enumerate(("7", HUGE)):
        name = format_name({"utm_east": f"{i}.0", "utm_north": "5.0", "timestamp": stamp})
        cv2.imwrite(str(folder / name), np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(UserError, match=f"@{HUGE}@@.jpg: timestamp {HUGE} lies outside 0 to"):
        vpr_folder_frames(tmp_path / "ds", "queries")
