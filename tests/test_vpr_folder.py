"""VPR-dataset folders: `export-vpr-folder`, `--dataset vpr-folder`, `--save-descriptors`, foreign folders."""

import glob
import json

import cv2
import numpy as np
import pandas as pd
import pytest
from vpr_fixtures import street_image, write_traverse

from vpr_night.cli import main
from vpr_night.recall import recall_at_n

pytestmark = pytest.mark.usefixtures("one_thread")
COMMON = ["--profile", "tiny", "--size", "64", "64", "--method", "obj-c5"]


def errors(workdir):
    table = pd.read_csv(workdir / "obj-c5" / "matches.csv")
    return table["gps_error_m"].to_numpy().reshape(table["query_timestamp"].nunique(), -1)


def test_export_and_read_back_give_the_robotcar_layout_recall(tmp_path, capsys):
    write_traverse(tmp_path / "day", 20, spacing_m=2.0)
    write_traverse(tmp_path / "night", 8, spacing_m=4.0, night=True, offset_m=1.0)
    direct, vpr, root = tmp_path / "direct", tmp_path / "vpr", tmp_path / "dataset"
    assert main(["index", "--traverse", str(tmp_path / "day"), *COMMON, "--workdir", str(direct)]) == 0
    assert main(["query", "--traverse", str(tmp_path / "night"), *COMMON, "--workdir", str(direct)]) == 0
    for traverse, role in (("day", "database"), ("night", "queries")):
        assert main(["export-vpr-folder", "--traverse", str(tmp_path / traverse), "--as", role,
                     "--out", str(root), "--profile", "tiny"]) == 0
    names = sorted(p.name for p in (root / "database").iterdir())
    assert len(names) == 20 and names[0] == "@620000.00@5735000.00@30@U@51.7530296@-1.2615051@@@@@@@" \
                                            "1418000000000000@@.jpg"
    for role in ("index", "query"):
        assert main([role, "--dataset", "vpr-folder", "--data-root", str(root), *COMMON, "--workdir", str(vpr),
                     "--save-descriptors"]) == 0
    a, b = pd.read_csv(direct / "obj-c5" / "matches.csv"), pd.read_csv(vpr / "obj-c5" / "matches.csv")
    for column in ("query_timestamp", "query_northing", "query_easting"):
        np.testing.assert_allclose(a[column], b[column])
    assert recall_at_n(errors(direct)) == recall_at_n(errors(vpr))
    # --save-descriptors: the rows of the cached descriptors, in the image list's order
    refs = pd.read_csv(vpr / "obj-c5" / "index" / "frames.csv")
    assert refs["image"].tolist() == names
    saved = np.load(vpr / "obj-c5" / "database_descriptors.npy")
    assert saved.dtype == np.float32 and saved.shape == (20, 8192)
    np.testing.assert_array_equal(saved, np.load(vpr / "obj-c5" / "index" / "descriptors.npy"))
    assert np.load(vpr / "obj-c5" / "queries_descriptors.npy").shape == (8, 8192)
    # a second export into the same folder rewrites the same names; one from elsewhere is refused
    capsys.readouterr()
    assert main(["export-vpr-folder", "--traverse", str(tmp_path / "day"), "--as", "database",
                 "--out", str(root)]) == 0
    assert main(["export-vpr-folder", "--traverse", str(tmp_path / "night"), "--as", "database",
                 "--out", str(root)]) == 2
    assert "database: already holds 20 other image(s), first @620000.00@5735000.00" in capsys.readouterr().err


def write_foreign_dataset(root):
    """A dataset as other tools ship it: Pitts30k-style names with empty fields, nested folders, .jpg only."""
    along = {"database": np.arange(0, 60, 3.0), "queries": np.array([1.0, 20.0, 41.0, 55.0])}
    for role, positions in along.items():
        for k, y in enumerate(positions):
            folder = root / role / f"part{k % 2}"
            folder.mkdir(parents=True, exist_ok=True)
            name = f"@{589000 + y * 0.6:.2f}@{4477000 + y * 0.8:.2f}@17@T@40.44@-79.99@pano{k}@@@@@@@@.jpg"
            image = street_image(y, (48, 64), night=role == "queries")
            assert cv2.imwrite(str(folder / name), image[:, :, ::-1])
    (root / "database" / "notes.txt").write_text("not an image\n")
    return along


def test_a_folder_written_by_another_program_indexes_and_queries(tmp_path):
    root, work = tmp_path / "pitts", tmp_path / "work"
    along = write_foreign_dataset(root)
    assert main(["index", "--dataset", "vpr-folder", "--data-root", str(root), *COMMON, "--workdir", str(work),
                 "--save-descriptors"]) == 0
    assert main(["query", "--dataset", "vpr-folder", "--data-root", str(root), *COMMON, "--workdir", str(work),
                 "--top-k", "5"]) == 0
    refs = pd.read_csv(work / "obj-c5" / "index" / "frames.csv")
    listed = sorted(glob.glob(f"{root / 'database'}/**/*.jpg", recursive=True))   # VPR-methods-evaluation's order
    assert refs["image"].tolist() == [str(p)[len(str(root / "database")) + 1:] for p in listed]
    assert refs["timestamp"].tolist() == list(range(20))                           # no timestamp field: row numbers
    east = np.array([float(p.split("@")[1]) for p in listed])
    np.testing.assert_allclose(refs["easting"], east)
    table = pd.read_csv(work / "obj-c5" / "matches.csv")
    assert len(table) == 4 * 5
    q = table[table["rank"] == 1]
    np.testing.assert_allclose(sorted(q["query_northing"]), 4477000 + along["queries"] * 0.8)
    # the GPS error is the UTM distance (0.6, 0.8 per metre along the street: 1 m per metre)
    np.testing.assert_allclose(q["gps_error_m"], np.hypot(q["query_northing"] - q["ref_northing"],
                                                          q["query_easting"] - q["ref_easting"]))
    assert main(["recall-curve", "--workdir", str(work), "--out", str(tmp_path / "curve")]) == 0
    summary = json.loads((tmp_path / "curve" / "recall_curve.json").read_text())["methods"]["obj-c5"]
    assert summary["recall_at_25m"]["1"] == pytest.approx(recall_at_n(errors(work), (1,))[1])


def test_bad_vpr_folders_are_refused_naming_the_file(tmp_path, capsys):
    root = tmp_path / "bad"
    (root / "database").mkdir(parents=True)
    args = ["index", "--dataset", "vpr-folder", "--data-root", str(root), *COMMON, "--workdir", str(tmp_path / "w")]
    assert main(args) == 2
    assert "database: holds no .jpg images" in capsys.readouterr().err
    image = street_image(0.0, (48, 64))[:, :, ::-1]
    cv2.imwrite(str(root / "database" / "holiday.jpg"), image)
    assert main(args) == 2
    assert "holiday.jpg: not a VPR-dataset image name (expected @UTM_east@UTM_north@...@.jpg)" in \
        capsys.readouterr().err
    (root / "database" / "holiday.jpg").unlink()
    cv2.imwrite(str(root / "database" / "@500.0@100.0@30@U@@@@@@@@@@@.jpg"), image)
    cv2.imwrite(str(root / "database" / "@501.0@100.0@31@U@@@@@@@@@@@.jpg"), image)
    assert main(args) == 2
    assert "images in several UTM zones (30U: @500.0@100.0@30@U" in capsys.readouterr().err
    assert main(["index", "--dataset", "vpr-folder", *COMMON]) == 2
    assert "--dataset vpr-folder needs --data-root DIR" in capsys.readouterr().err
    assert main(["index", "--dataset", "vpr-folder", "--traverse", "day", "--data-root", str(root), *COMMON]) == 2
    assert "name the frames once: --traverse or --dataset vpr-folder" in capsys.readouterr().err
    assert main(["index", *COMMON]) == 2
    assert "name the frames: --traverse NAME, --images DIR --gps CSV or --dataset vpr-folder" in \
        capsys.readouterr().err


def test_a_night_town_run_gives_the_same_recall_through_a_vpr_folder(tiny_town, tmp_path):
    """The issue's round trip on rendered night-town traverses: day-ref / night-query as the RobotCar layout,
    and the same traverses exported as a VPR-dataset folder."""
    common = ["--profile", "tiny", "--method", "obj-c5"]
    direct, vpr, root = tmp_path / "direct", tmp_path / "vpr", tmp_path / "dataset"
    for role, traverse in (("index", "day-ref"), ("query", "night-query")):
        assert main([role, "--traverse", str(tiny_town / traverse), *common, "--workdir", str(direct)]) == 0
    for traverse, role in (("day-ref", "database"), ("night-query", "queries")):
        assert main(["export-vpr-folder", "--traverse", str(tiny_town / traverse), "--as", role,
                     "--out", str(root), "--profile", "tiny", "--quality", "100"]) == 0
    for role in ("index", "query"):
        assert main([role, "--dataset", "vpr-folder", "--data-root", str(root), *common,
                     "--workdir", str(vpr)]) == 0
    assert recall_at_n(errors(direct)) == recall_at_n(errors(vpr))


def test_a_full_disk_during_an_export_names_the_reason_and_leaves_no_partial_dataset(tmp_path, capsys,
                                                                                     monkeypatch):
    import errno
    import pathlib

    write_traverse(tmp_path / "day", 12, spacing_m=2.0)
    out = tmp_path / "dataset"
    args = ["export-vpr-folder", "--traverse", str(tmp_path / "day"), "--as", "database", "--out", str(out),
            "--profile", "tiny"]
    write_bytes, written = pathlib.Path.write_bytes, []

    def fill_up(path, data):
        if len(written) == 4:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        written.append(path)
        return write_bytes(path, data)

    monkeypatch.setattr(pathlib.Path, "write_bytes", fill_up)
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "database/@" in err and "could not be written (No space left on device)" in err
    assert "Traceback" not in err
    assert not out.exists()                                   # neither images nor their hidden sibling left
    monkeypatch.setattr(pathlib.Path, "write_bytes", write_bytes)
    assert main(args) == 0
    before = {p.name: p.read_bytes() for p in (out / "database").iterdir()}
    written.clear()
    monkeypatch.setattr(pathlib.Path, "write_bytes", fill_up)
    assert main(args) == 2                                                  # a failed rewrite keeps the old one
    assert {p.name: p.read_bytes() for p in (out / "database").iterdir()} == before
