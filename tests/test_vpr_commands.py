"""`vpr-night index`, `query` and `recall-curve` end to end on generated RobotCar-layout traverses."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest
from vpr_fixtures import write_street, write_traverse

from vpr_night.cli import main
from vpr_night.matches import COLUMNS

pytestmark = pytest.mark.usefixtures("one_thread")
COMMON = ["--profile", "tiny", "--size", "64", "64", "--method", "obj-c5"]


@pytest.fixture(scope="module")
def street(tmp_path_factory):
    return write_street(tmp_path_factory.mktemp("street"))


def test_index_query_and_recall_curve(street, tmp_path, capsys):
    work = ["--workdir", str(tmp_path)]
    assert main(["index", "--traverse", str(street / "day"), *COMMON, *work]) == 0
    folder = tmp_path / "obj-c5" / "index"
    info = json.loads((folder / "index.json").read_text())
    assert info["kind"] == "flat" and info["count"] == 20 and info["dim"] == 2048 * 4
    assert info["weights"].startswith("random init")
    assert len(pd.read_csv(folder / "frames.csv")) == 20
    capsys.readouterr()
    assert main(["query", "--traverse", str(street / "night"), *COMMON, *work, "--top-k", "50",
                 "--save-matches", "3"]) == 0
    assert "vpr-night query: warning: --top-k 50 exceeds the 20 references in the index; using 20" in \
        capsys.readouterr().err
    table = pd.read_csv(tmp_path / "obj-c5" / "matches.csv")
    assert list(table.columns) == list(COLUMNS) and len(table) == 8 * 20
    assert table.groupby("query_timestamp")["rank"].apply(list).map(lambda r: r == list(range(1, 21))).all()
    # the ranked list covers the whole database, so the nearest reference by GPS is in it
    assert table.groupby("query_timestamp")["gps_error_m"].min().max() <= 1.0 + 1e-6
    assert (tmp_path / "matches.png").stat().st_size > 10_000
    out = tmp_path / "curve"
    assert main(["recall-curve", *work, "--out", str(out)]) == 0
    curve = pd.read_csv(out / "recall_curve.csv")
    assert list(curve.columns) == ["method", "radius_m", "recall"] and len(curve) == 101
    assert curve["radius_m"].tolist() == list(range(101)) and curve["recall"].is_monotonic_increasing
    summary = json.loads((out / "recall_curve.json").read_text())["methods"]["obj-c5"]
    top1 = table[table["rank"] == 1]["gps_error_m"].to_numpy()
    assert summary["recall_at_25m"]["1"] == pytest.approx(np.mean(top1 <= 25))
    assert summary["recall_at_25m"]["20"] == 1.0 and summary["weights"] == info["weights"]
    # random retrieval: the share of the index's references within 25 m of each query
    ref_pos = pd.read_csv(folder / "frames.csv")[["northing", "easting"]].to_numpy()
    q_pos = table.drop_duplicates("query_timestamp")[["query_northing", "query_easting"]].to_numpy()
    within = np.linalg.norm(q_pos[:, None] - ref_pos[None], axis=2) <= 25
    assert summary["chance_recall_at_25m"] == pytest.approx(within.mean())
    low, high = summary["recall_at_25m_interval"]["1"]
    assert low <= summary["recall_at_25m"]["1"] <= high
    assert (out / "recall_curve.png").exists()
    # no record names this machine's folders: each names its inputs relative to itself
    for record in tmp_path.rglob("*.json"):
        text = record.read_text()
        assert str(tmp_path.resolve()) not in text and str(street.resolve()) not in text, record
    # so a workdir moved elsewhere still finds its index's references (the chance line)
    moved = tmp_path.parent / f"{tmp_path.name}-moved"
    shutil.copytree(tmp_path, moved)
    assert main(["recall-curve", "--workdir", str(moved), "--out", str(moved / "curve")]) == 0
    again = json.loads((moved / "curve" / "recall_curve.json").read_text())["methods"]["obj-c5"]
    assert again["chance_recall_at_25m"] == summary["chance_recall_at_25m"]
    capsys.readouterr()
    # a second index run reuses the cached descriptors and index
    assert main(["index", "--traverse", str(street / "day"), *COMMON, *work]) == 0
    assert "stale" not in capsys.readouterr().out


def test_city_index_and_query_print_the_recall_lost_against_exact(street, tmp_path, capsys):
    work = ["--workdir", str(tmp_path)]
    assert main(["index", "--traverse", str(street / "day"), *COMMON, *work, "--index", "city",
                 "--shard-size", "7"]) == 0
    out, err = capsys.readouterr()
    info = json.loads((tmp_path / "obj-c5" / "index" / "index.json").read_text())
    assert info["kind"] == "city" and info["factory"].startswith("PCA20,OPQ20_20,IVF1_HNSW32,PQ20x4")
    assert "city index PCA20,OPQ20_20" in out and "vpr-night index: warning: IVF lists: 1 instead of 18" in err
    assert not (tmp_path / "obj-c5" / "index" / "index.faiss.build").exists()
    assert main(["query", "--traverse", str(street / "night"), *COMMON, *work, "--nprobe", "4"]) == 0
    out = capsys.readouterr().out
    # re-ranking the whole (20-reference) database exactly loses nothing
    assert "with city, rerank 100; exact: " in out and "lost 0.0 points" in out
    assert json.loads((tmp_path / "obj-c5" / "matches.json").read_text())["rerank"] == 100
    assert main(["query", "--traverse", str(street / "night"), *COMMON, *work, "--rerank", "0",
                 "--skip-exact"]) == 0
    assert "with city)" in capsys.readouterr().out


def test_bad_input_is_refused_with_clear_errors(street, tmp_path, capsys):
    work = ["--workdir", str(tmp_path)]
    assert main(["query", "--traverse", str(street / "night"), *COMMON, *work]) == 2
    assert "index.json: file not found" in capsys.readouterr().err
    assert main(["index", "--traverse", str(street / "day"), *COMMON, *work]) == 0
    assert main(["query", "--traverse", str(street / "night"), "--profile", "tiny", "--size", "64", "96",
                 "--method", "obj-c5", *work]) == 2
    err = capsys.readouterr().err
    assert "used other preprocessing than the queries (size: [[64, 64]] vs [[64, 96]])" in err
    assert not (tmp_path / "obj-c5" / "query").exists()          # refused before describing anything
    assert main(["query", "--traverse", str(street / "night"), *COMMON, *work,
                 "--index-dir", str(tmp_path / "obj-c5" / "index"), "--method", "sem-c5"]) == 2
    assert "holds obj-c5 descriptors (8192 dimensions), but the queries are to be described with sem-c5" in \
        capsys.readouterr().err
    assert main(["query", "--traverse", str(street / "night"), *COMMON, *work, "--ef-search", "8"]) == 2
    assert "--ef-search 8: the index has no HNSW graph" in capsys.readouterr().err
    write_traverse(tmp_path / "nogps", 4, gps=False)
    assert main(["index", "--traverse", str(tmp_path / "nogps"), *COMMON, *work]) == 2
    assert "ins.csv: file not found" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("query_timestamp,rank\n1,1\n")
    assert main(["recall-curve", "--matches", str(bad), *work]) == 2
    assert "bad.csv: missing column(s) query_northing" in capsys.readouterr().err
    assert main(["index", "--traverse", "nowhere", *COMMON, *work, "--dataset", "robotcar",
                 "--data-root", str(tmp_path)]) == 2
    assert "nowhere" in capsys.readouterr().err


def test_day_and_night_name_the_vpr_traverses(tmp_path):
    from adfa.core.errors import UserError
    from adfa.data.resolve import resolve_traverse

    for name in ("day-ref", "night-query", "2014-12-09-13-21-02"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "stereo.timestamps").write_text("1 1\n")
    assert resolve_traverse("day", data_root=tmp_path) == tmp_path / "day-ref"
    assert resolve_traverse("night", data_root=tmp_path, dataset="nighttown") == tmp_path / "night-query"
    assert resolve_traverse("day", data_root=tmp_path, dataset="robotcar") == tmp_path / "2014-12-09-13-21-02"
    with pytest.raises(UserError, match="2014-12-10-18-10-50 is not a traverse folder"):
        resolve_traverse("night", data_root=tmp_path, dataset="robotcar")
    with pytest.raises(UserError, match="--dataset robotcar needs --data-root"):
        resolve_traverse("night", dataset="robotcar")


def test_a_query_with_another_model_than_the_index_is_refused():
    from adfa.core.errors import UserError
    from vpr_night.index_folder import check_compatible, check_dimensions

    pre = {"size": [64, 64], "normalize": "l2", "conf": {"method": "obj-c5"}}
    index_info = {"method": "obj-c5", "dim": 8192, "weights": "torchvision file a.pth",
                  "model": {"id": "a.pth:123"}, "preprocessing": {**pre, "domain": "day"}}
    with pytest.raises(UserError, match="built with obj-c5 weights 'torchvision file a.pth', the queries use "
                                        "'torchvision file b.pth'.*rerun `vpr-night index`"):
        check_compatible(index_info, "idx", "obj-c5", {"id": "b.pth:456"}, "torchvision file b.pth",
                         {**pre, "domain": "night"})
    check_compatible(index_info, "idx", "obj-c5", {"id": "a.pth:123"}, "same", {**pre, "domain": "night"})
    with pytest.raises(UserError, match="8192 dimensions, but the queries are obj-c5 descriptors of 4096"):
        check_dimensions("idx", index_info, {"method": "obj-c5", "dim": 4096})


def test_recall_curve_from_matches_files_names_methods_by_stem(tmp_path, capsys):
    from vpr_night.matches import matches_table

    q_pos = np.array([[0.0, 0.0], [50.0, 0.0], [100.0, 0.0]])
    r_pos = np.array([[0.0, 3.0], [50.0, 40.0], [0.0, 0.0]])
    table = matches_table(np.arange(3), q_pos, np.arange(3), r_pos, np.array([[0], [1], [0]]),
                          np.zeros((3, 1)))
    table.to_csv(tmp_path / "mine.csv", index=False)
    assert main(["recall-curve", "--matches", str(tmp_path / "mine.csv"), "--max-radius", "50",
                 "--out", str(tmp_path / "out")]) == 0
    assert "mine.csv: only 1 ranks per query; recall@5 left out" in capsys.readouterr().err
    summary = json.loads((tmp_path / "out" / "recall_curve.json").read_text())["methods"]["mine"]
    assert summary["recall_at_25m"] == {"1": pytest.approx(1 / 3), "5": None, "10": None, "20": None}
    curve = pd.read_csv(tmp_path / "out" / "recall_curve.csv")
    assert len(curve) == 51 and set(curve["method"]) == {"mine"}
    assert curve.set_index("radius_m")["recall"][[2, 3, 40, 50]].tolist() == pytest.approx([0, 1 / 3, 2 / 3, 2 / 3])


def test_recall_curve_compares_each_method_with_the_baseline_on_the_same_queries(tmp_path, capsys):
    from vpr_night.matches import matches_table

    q_pos = np.stack([np.arange(40) * 10.0, np.zeros(40)], axis=1)
    refs = q_pos + [0.0, 2.0]

    def write(name, top1, queries=40):
        table = matches_table(np.arange(queries), q_pos[:queries], np.arange(40), refs,
                              np.asarray(top1)[:queries, None], np.zeros((queries, 1)))
        table.to_csv(tmp_path / f"{name}.csv", index=False)
        return str(tmp_path / f"{name}.csv")

    right = np.arange(40)
    wrong = (right + 20) % 40                             # 200 m away
    md2 = write("md2-c5", np.where(right < 10, right, wrong))       # 10 of 40 recalled
    ours = write("ours", np.where(right < 30, right, wrong))         # the same 10 and 20 more
    out = ["--out", str(tmp_path / "out"), "--bootstrap", "500"]
    assert main(["recall-curve", "--matches", md2, ours, *out]) == 0
    printed = capsys.readouterr().out
    assert "ours - md2-c5: R@1 at 25 m +50.0 points" in printed and ": separated" in printed
    summary = json.loads((tmp_path / "out" / "recall_curve.json").read_text())["methods"]
    versus = summary["ours"]["versus"]
    assert versus["baseline"] == "md2-c5" and versus["difference"] == pytest.approx(0.5) and versus["separated"]
    assert "versus" not in summary["md2-c5"]
    low, high = summary["md2-c5"]["recall_at_25m_interval"]["1"]
    assert low < 0.25 < high
    # the other way round, with --baseline
    assert main(["recall-curve", "--matches", md2, ours, "--baseline", "ours", *out]) == 0
    summary = json.loads((tmp_path / "out" / "recall_curve.json").read_text())["methods"]
    assert summary["md2-c5"]["versus"]["difference"] == pytest.approx(-0.5)
    assert main(["recall-curve", "--matches", md2, ours, "--baseline", "nv", *out]) == 2
    assert "--baseline nv: not among the methods (md2-c5, ours)" in capsys.readouterr().err
    fewer = write("fewer", right, queries=30)
    assert main(["recall-curve", "--matches", md2, fewer, *out]) == 2
    assert "fewer.csv and" in capsys.readouterr().err
