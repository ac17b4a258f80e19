"""A plain image folder with a GPS table: the reader's checks, place recognition, prediction and evaluation."""

import cv2
import numpy as np
import pandas as pd
import pytest
from test_predict import FakePredictor
from vpr_fixtures import street_image

import adfa.inference.predict as p
from adfa.cli import main as adfa_main
from adfa.core.errors import UserError
from adfa.data.gps_table import read_gps_table
from adfa.geometry.utm import latlon_to_utm, utm_to_latlon
from vpr_night.cli import main as vpr_main

pytestmark = pytest.mark.usefixtures("one_thread")
NORTH0, EAST0 = 5_735_000.0, 620_000.0   # Oxford, zone 30U


def write_folder(folder, along_m, night=False, timestamps=None):
    """Street images at `along_m` metres north of (NORTH0, EAST0), with their WGS84 positions in gps.csv."""
    folder.mkdir(parents=True)
    lat, lon = utm_to_latlon(NORTH0 + np.asarray(along_m), np.full(len(along_m), EAST0), 30)
    rows = []
    for k, y in enumerate(along_m):
        name = f"img{k:03d}.png"
        cv2.imwrite(str(folder / name), street_image(y, (48, 64), night)[:, :, ::-1])
        rows.append({"image": name, "latitude": f"{lat[k]:.9f}", "longitude": f"{lon[k]:.9f}"}
                    | ({} if timestamps is None else {"timestamp": timestamps[k]}))
    pd.DataFrame(rows).to_csv(folder / "gps.csv", index=False)
    return folder / "gps.csv"


def test_the_table_gives_utm_positions_in_timestamp_order(tmp_path):
    gps = write_folder(tmp_path / "imgs", [0.0, 5.0, 10.0], timestamps=[300, 100, 200])
    table = read_gps_table(tmp_path / "imgs", gps)
    assert table.timestamps.tolist() == [100, 200, 300] and table.has_timestamps
    assert [path.name for path in table.paths] == ["img001.png", "img002.png", "img000.png"]
    assert table.zone == (30, "U")
    np.testing.assert_allclose(table.positions(), [[NORTH0 + 5, EAST0], [NORTH0 + 10, EAST0], [NORTH0, EAST0]],
                               atol=1e-3)
    np.testing.assert_allclose(latlon_to_utm(table.latitude, table.longitude, 30)[0], table.positions()[:, 0])


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: t.drop(index=1), "1 image\\(s\\) of .*imgs have no row, first 'img001.png'"),
    (lambda t: pd.concat([t, pd.DataFrame([{"image": "gone.png", "latitude": 51.7, "longitude": -1.2}])]),
     "gps.csv: line 5: image 'gone.png' not found in"),
    (lambda t: t.assign(latitude=[51.7, 91.0, 51.7]), "gps.csv: line 3: latitude 91.0 lies outside the WGS84 range"),
    (lambda t: t.assign(longitude=[-1.2, -1.2, 181.0]), "line 4: longitude 181.0 lies outside the WGS84 range -180"),
    (lambda t: t.assign(longitude=["-1.2", "west", "-1.2"]), "line 3: longitude is not a number: 'west'"),
    (lambda t: t.assign(image=["img000.png", "img000.png", "img002.png"]), "line 3: image 'img000.png' is listed "
                                                                           "again \\(first on line 2\\)"),
    (lambda t: t.drop(columns="longitude"), "line 1: no longitude column"),
    (lambda t: t.assign(timestamp=[5, 5, 6]), "timestamp 5 is given to more than one image"),
    (lambda t: t.assign(timestamp=[5, -1, 6]), "line 3: timestamp is not a non-negative integer: '-1'"),
])
def test_bad_tables_name_the_file_line_and_problem(tmp_path, edit, message):
    gps = write_folder(tmp_path / "imgs", [0.0, 5.0, 10.0])
    edit(pd.read_csv(gps)).to_csv(gps, index=False)
    with pytest.raises(UserError, match=message):
        read_gps_table(tmp_path / "imgs", gps)


def test_place_recognition_on_image_folders(tmp_path, capsys):
    day = write_folder(tmp_path / "day", np.arange(0, 50, 2.5))
    night = write_folder(tmp_path / "night", np.array([1.0, 13.0, 29.0]), night=True)
    common = ["--profile", "tiny", "--size", "64", "64", "--method", "obj-c5", "--workdir", str(tmp_path / "w")]
    assert vpr_main(["index", "--images", str(tmp_path / "day"), "--gps", str(day), *common]) == 0
    assert vpr_main(["query", "--images", str(tmp_path / "night"), "--gps", str(night), *common]) == 0
    refs = pd.read_csv(tmp_path / "w" / "obj-c5" / "index" / "frames.csv")
    assert refs["image"].tolist() == [f"img{k:03d}.png" for k in range(20)]
    np.testing.assert_allclose(refs["northing"], NORTH0 + np.arange(0, 50, 2.5), atol=1e-3)
    table = pd.read_csv(tmp_path / "w" / "obj-c5" / "matches.csv")
    assert table.groupby("query_timestamp")["gps_error_m"].min().max() <= 1.25 + 1e-3
    assert vpr_main(["index", "--images", str(tmp_path / "day"), *common]) == 2
    assert "--images DIR and --gps CSV go together" in capsys.readouterr().err


def test_predict_names_outputs_by_timestamp_and_eval_depth_reads_the_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(p, "load_model", lambda run, device: FakePredictor())
    gps = write_folder(tmp_path / "imgs", [0.0, 5.0, 10.0], timestamps=[300, 100, 200])
    out = tmp_path / "depth"
    assert adfa_main(["predict", "--model", "run", "--images", str(tmp_path / "imgs"), "--gps", str(gps),
                      "--out", str(out)]) == 0
    assert sorted(f.name for f in out.glob("*.npy")) == ["100.npy", "200.npy", "300.npy"]
    pred = {t: np.load(out / f"{t}.npy") for t in (100, 200, 300)}
    assert pred[100].shape == (48, 64)
    gt = np.stack([pred[200] * 2, pred[300] * 2])      # twice the prediction: perfect after median scaling
    np.savez(tmp_path / "gt.npz", depth=gt, timestamps=np.array([200, 300]))
    assert adfa_main(["eval-depth", "--pred-depths", str(out), "--gt-depths", str(tmp_path / "gt.npz"),
                      "--max-depth", "40", "--json", str(tmp_path / "r.json")]) == 0
    assert "| 0.0000 |" in capsys.readouterr().out
    np.savez(tmp_path / "gt.npz", depth=gt, timestamps=np.array([200, 400]))
    assert adfa_main(["eval-depth", "--pred-depths", str(out), "--gt-depths", str(tmp_path / "gt.npz")]) == 2
    assert "depth: no prediction for 1 ground-truth frame(s), first 400.npy" in capsys.readouterr().err
    assert adfa_main(["predict", "--model", "run", "--traverse", "x", "--gps", str(gps), "--out", str(out)]) == 2
    assert "--gps goes with --images" in capsys.readouterr().err
