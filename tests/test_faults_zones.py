"""Positions carry their UTM zone: queries in another zone than the references are converted to theirs (with a
warning naming both), zone labels are parsed strictly, and an export never writes a zone it cannot read."""

import cv2
import numpy as np
import pandas as pd
import pytest
from test_vpr_folder import COMMON, errors, write_foreign_dataset
from vpr_fixtures import street_image, write_traverse

from vpr_night.cli import main

pytestmark = pytest.mark.usefixtures("one_thread")


def write_geo_folder(folder, along_m, lon, night=False):
    """Street images `along_m` metres north of 48 N at longitude `lon` (degrees), with their gps.csv."""
    folder.mkdir(parents=True)
    lat = 48.0 + np.asarray(along_m) / 111_200.0
    rows = []
    for k, y in enumerate(along_m):
        cv2.imwrite(str(folder / f"img{k:03d}.png"), street_image(y, (48, 64), night)[:, :, ::-1])
        rows.append({"image": f"img{k:03d}.png", "latitude": f"{lat[k]:.9f}", "longitude": f"{lon:.9f}"})
    pd.DataFrame(rows).to_csv(folder / "gps.csv", index=False)
    return ["--images", str(folder), "--gps", str(folder / "gps.csv")]


def test_image_folders_either_side_of_a_zone_boundary_are_compared_in_one_zone(tmp_path, capsys):
    work = ["--workdir", str(tmp_path / "w")]
    day = write_geo_folder(tmp_path / "day", np.arange(0, 50, 2.5), lon=5.99995)     # zone 31U
    night = write_geo_folder(tmp_path / "night", [1.0, 13.0, 29.0], lon=6.00005, night=True)   # 32U, 7 m east
    assert main(["index", *day, *COMMON, *work]) == 0
    assert pd.read_csv(tmp_path / "w" / "obj-c5" / "index" / "frames.csv")["zone"].unique().tolist() == ["31U"]
    capsys.readouterr()
    assert main(["query", *night, *COMMON, *work]) == 0
    err = capsys.readouterr().err
    assert "lie in UTM zone 32U, the references" in err and "converted to zone 31U" in err
    best = errors(tmp_path / "w").min(axis=1)
    assert best.max() < 10.0                                   # metres, not the 447 km of comparing raw UTM
    assert pd.read_csv(tmp_path / "w" / "obj-c5" / "query" / "frames.csv")["zone"].unique().tolist() == ["31U"]


def test_vpr_folder_queries_named_in_the_next_zone_are_far_away(tmp_path, capsys):
    root, work = tmp_path / "pitts", ["--workdir", str(tmp_path / "w")]
    write_foreign_dataset(root)
    for path in (root / "queries").rglob("*.jpg"):
        path.rename(path.with_name(path.name.replace("@17@T@", "@18@T@")))
    args = ["--dataset", "vpr-folder", "--data-root", str(root), *COMMON, *work]
    assert main(["index", *args]) == 0 and main(["query", *args]) == 0
    assert "lie in UTM zone 18T, the references" in capsys.readouterr().err
    assert errors(tmp_path / "w").min() > 400_000             # one zone (6 degrees) apart: no query is found


def test_zones_without_a_band_letter_or_out_of_range_are_refused_naming_the_file(tmp_path, capsys):
    write_traverse(tmp_path / "day", 6)
    ins = tmp_path / "day" / "gps" / "ins.csv"
    ins.write_text(ins.read_text().replace(",30U,", ",3,"))
    out = tmp_path / "dataset"
    assert main(["export-vpr-folder", "--traverse", str(tmp_path / "day"), "--as", "database", "--out", str(out),
                 "--profile", "tiny"]) == 2
    err = capsys.readouterr().err
    assert f"{ins}: UTM zone '3' is not a zone number 1-60 followed by a latitude band letter" in err
    assert not (out / "database").exists()
    root = tmp_path / "bad"
    (root / "database").mkdir(parents=True)
    image = street_image(0.0, (48, 64))[:, :, ::-1]
    for zone in ("@61@U@", "@30@@", "@30@I@"):
        for old in (root / "database").iterdir():
            old.unlink()
        cv2.imwrite(str(root / "database" / f"@500.0@100.0{zone}@@@@@@@@@@.jpg"), image)
        assert main(["index", "--dataset", "vpr-folder", "--data-root", str(root), *COMMON,
                     "--workdir", str(tmp_path / "w")]) == 2
        assert "@500.0@100.0" in (err := capsys.readouterr().err) and "is not a zone number 1-60" in err


def test_one_traverse_in_two_zones_is_refused(tmp_path, capsys):
    write_traverse(tmp_path / "day", 6)
    ins = tmp_path / "day" / "gps" / "ins.csv"
    lines = ins.read_text().splitlines()
    lines[-1] = lines[-1].replace(",30U,", ",31U,")
    ins.write_text("\n".join(lines) + "\n")
    assert main(["index", "--traverse", str(tmp_path / "day"), *COMMON, "--workdir", str(tmp_path / "w")]) == 2
    assert f"{ins}: rows in several UTM zones (30U, 31U)" in capsys.readouterr().err

