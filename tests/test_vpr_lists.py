"""VPR-methods-evaluation's conventions on a generated VPR folder (issue 24, item 3): the image lists
(`<role>_images_paths.txt`), `--no-labels`, the strips of `--save-preds` / `--only-wrong`, the npy export."""

import shutil

import cv2
import numpy as np
import pandas as pd
import pytest
from vpr_fixtures import street_image

from vpr_night.cli import main
from vpr_night.preds import BORDER, COLOURS, GAP, PANEL_HEIGHT

pytestmark = pytest.mark.usefixtures("one_thread")
COMMON = ["--profile", "tiny", "--size", "64", "64", "--method", "obj-c5"]
ALONG = np.arange(0, 48, 3.0)   # the database's 16 places along the street, metres


def utm_name(y: float, k: int) -> str:
    return f"@{589000 + y * 0.6:.2f}@{4477000 + y * 0.8:.2f}@17@T@@@pano{k}@@@@@@@@.jpg"


def write_dataset(root, labels=True):
    """database/ of 16 street views (in two subfolders) and queries/: copies of database images 3 and 11, the
    first at its own place, the second 300 m from every reference (a known wrong top-1), and a night view."""
    names = []
    for k, y in enumerate(ALONG):
        name = f"part{k % 2}/" + (utm_name(y, k) if labels else f"view_{k:02d}.jpg")
        (root / "database" / name).parent.mkdir(parents=True, exist_ok=True)
        assert cv2.imwrite(str(root / "database" / name), street_image(y, (48, 64))[:, :, ::-1])
        names.append(name)
    (root / "queries").mkdir(parents=True)
    queries = [utm_name(ALONG[3], 90) if labels else "q_a.jpg", utm_name(400.0, 91) if labels else "q_b.jpg",
               utm_name(20.0, 92) if labels else "q_c.jpg"]
    shutil.copy(root / "database" / names[3], root / "queries" / queries[0])
    shutil.copy(root / "database" / names[11], root / "queries" / queries[1])
    assert cv2.imwrite(str(root / "queries" / queries[2]), street_image(20.0, (48, 64), night=True)[:, :, ::-1])
    return names, queries


def run(root, work, *extra, role="both", query=()):
    """index and/or query the dataset (`extra` flags for both, `query` flags for query): the exit codes."""
    argv = ["--dataset", "vpr-folder", "--data-root", str(root), *COMMON, "--workdir", str(work), *extra]
    commands = {"index": [["index", *argv]], "query": [["query", *argv, "--top-k", "4", *query]]}
    codes = []
    for command in commands.get(role, [*commands["index"], *commands["query"]]):
        codes.append(main(command))
        if codes[-1]:
            break
    return codes


def test_the_database_list_is_read_in_its_order_instead_of_globbing(tmp_path):
    root, work = tmp_path / "data", tmp_path / "work"
    names, _ = write_dataset(root)
    order = [7, 3, 15, 0, 12, 9, 1, 14, 5, 11, 2, 10]   # 12 of the 16, neither sorted nor the glob's order
    (root / "database_images_paths.txt").write_text("".join(f"{names[i]}\n" for i in order))
    assert run(root, work, "--save-descriptors") == [0, 0]
    refs = pd.read_csv(work / "obj-c5" / "index" / "frames.csv")
    assert refs["image"].tolist() == [names[i] for i in order]
    np.testing.assert_allclose(refs["easting"], [589000 + ALONG[i] * 0.6 for i in order], atol=0.01)
    # the descriptor rows are the listed images': the copy of database image 3 finds its own row first
    first = pd.read_csv(work / "obj-c5" / "matches.csv").query("rank == 1").iloc[0]   # the first query: a copy
    assert first["ref_timestamp"] == refs["timestamp"].iloc[order.index(3)] and first["distance"] < 1e-3
    saved = np.load(work / "obj-c5" / "database_descriptors.npy")   # VPR-methods-evaluation's files: float32 rows
    assert saved.dtype == np.float32 and len(saved) == 12
    np.testing.assert_array_equal(saved, np.load(work / "obj-c5" / "index" / "descriptors.npy"))


def test_a_bad_list_line_is_named_or_skipped_and_an_empty_list_refused(tmp_path, capsys):
    root, work = tmp_path / "data", tmp_path / "work"
    names, _ = write_dataset(root)
    listing = root / "database_images_paths.txt"
    gone = f"part0/{utm_name(99.0, 99)}"
    listing.write_text(f"{names[0]}\n{names[1]}\n{gone}\n{names[2]}\n")
    assert run(root, work, role="index") == [2]
    assert f"{listing}: line 3: {root / 'database' / gone}: image listed but missing" in capsys.readouterr().err
    (root / "database" / names[1]).write_bytes((root / "database" / names[1]).read_bytes()[:200])   # truncated
    assert run(root, work, "--skip-bad", role="index") == [0]
    out = capsys.readouterr()
    assert f"{listing}: line 2: " in out.err and f"{listing}: line 3: " in out.err
    assert pd.read_csv(work / "obj-c5" / "index" / "frames.csv")["image"].tolist() == [names[0], names[2]]
    listing.write_text(f"{names[0]}\n../elsewhere.jpg\n")
    assert run(root, work, role="index") == [2]
    assert f"{listing}: line 2: '../elsewhere.jpg' is not a path inside" in capsys.readouterr().err
    listing.write_text("")
    assert run(root, work, role="index") == [2]
    assert f"{listing}: lists no images" in capsys.readouterr().err


def panels(path, n):
    """The N+1 panels of a strip, left to right (RGB)."""
    image = cv2.imread(str(path))[:, :, ::-1]
    width = (image.shape[1] - n * GAP) // (n + 1)
    assert image.shape[0] == PANEL_HEIGHT and image.shape[1] == (n + 1) * width + n * GAP
    return [image[:, k * (width + GAP):k * (width + GAP) + width] for k in range(n + 1)]


def frame_colour(panel):
    """The colour of a panel's frame, where all four sides share one; None where it has none."""
    sides = [panel[:BORDER], panel[-BORDER:], panel[:, :BORDER], panel[:, -BORDER:]]
    colours = {tuple(int(v) for v in np.median(side.reshape(-1, 3), axis=0)) for side in sides}
    spread = max(int(np.abs(side.reshape(-1, 3).astype(int) - side.reshape(-1, 3).mean(0)).max()) for side in sides)
    return colours.pop() if len(colours) == 1 and spread <= 2 else None


def test_strips_frame_each_reference_green_within_25_m_and_red_beyond(tmp_path):
    root, work = tmp_path / "data", tmp_path / "work"
    names, queries = write_dataset(root)
    assert run(root, work, query=["--save-preds", "3"]) == [0, 0]
    table = pd.read_csv(work / "obj-c5" / "matches.csv")
    refs = pd.read_csv(work / "obj-c5" / "index" / "frames.csv").set_index("timestamp")["image"]
    index = pd.read_csv(work / "obj-c5" / "preds" / "index.csv")
    assert sorted(index["query"].str.rsplit("/", n=1).str[1]) == sorted(queries)
    for q, row in index.iterrows():   # one strip per query, in the queries' order (their timestamps: row numbers)
        ranked = table[table["query_timestamp"] == q].sort_values("rank")[:3]
        errors = ranked["gps_error_m"].to_numpy()
        assert [row[f"correct_{k}"] for k in (1, 2, 3)] == list(errors <= 25)
        shown = panels(work / "obj-c5" / "preds" / row["strip"], 3)
        assert frame_colour(shown[0]) is None                                     # the query: unframed
        assert [frame_colour(p) for p in shown[1:]] == [COLOURS[bool(e <= 25)] for e in errors]
        assert [row[f"ref_{k}"].split("database/")[1] for k in (1, 2, 3)] == refs[ranked["ref_timestamp"]].tolist()
    # the copies: database image 3 at its place (green), image 11 far from every reference (red)
    by_query = index.set_index(index["query"].str.rsplit("/", n=1).str[1])
    assert by_query.loc[queries[0], "ref_1"].endswith(names[3]) and by_query.loc[queries[0], "correct_1"]
    assert by_query.loc[queries[1], "ref_1"].endswith(names[11]) and not by_query.loc[queries[1], "correct_1"]
    first = panels(work / "obj-c5" / "preds" / by_query.loc[queries[0], "strip"], 3)
    inner = (slice(BORDER, -BORDER), slice(BORDER, -BORDER))
    assert np.abs(first[0][inner].astype(int) - first[1][inner].astype(int)).mean() < 2   # the same image
    assert first[0].shape[1] / first[0].shape[0] == pytest.approx(64 / 48, abs=0.01)      # the query's aspect
    assert run(root, work, role="query", query=["--save-preds", "2", "--only-wrong"]) == [0]
    wrong = pd.read_csv(work / "obj-c5" / "preds" / "index.csv")
    assert wrong["query"].tolist() == index.loc[~index["correct_1"], "query"].tolist()
    assert queries[1] in wrong["query"].iloc[-1] and len(wrong) < len(index)
    assert sorted(p.name for p in (work / "obj-c5" / "preds").glob("*.png")) == sorted(wrong["strip"])


def test_no_labels_retrieves_between_folders_without_positions(tmp_path, capsys):
    root, work = tmp_path / "data", tmp_path / "work"
    names, queries = write_dataset(root, labels=False)
    assert run(root, work) == [2]                                     # names without UTM need --no-labels
    assert "not a VPR-dataset image name" in capsys.readouterr().err
    assert run(root, work, "--no-labels") == [0, 0]
    table = pd.read_csv(work / "obj-c5" / "matches.csv")
    assert list(table.columns) == ["query_timestamp", "query_image", "rank", "ref_timestamp", "ref_image", "distance"]
    assert table["rank"].tolist() == [1, 2, 3, 4] * 3
    assert table.query("rank == 1")["ref_image"].tolist()[:2] == [names[3], names[11]]
    index = pd.read_csv(work / "obj-c5" / "preds" / "index.csv")   # strips by default, 3 references, grey frames
    assert index[["correct_1", "correct_2", "correct_3"]].isna().all().all()
    for strip in index["strip"]:
        assert [frame_colour(p) for p in panels(work / "obj-c5" / "preds" / strip, 3)[1:]] == [COLOURS[None]] * 3
    capsys.readouterr()
    assert main(["recall-curve", "--workdir", str(work)]) == 2
    assert "matches.csv: matches of unlabelled frames (`vpr-night query --no-labels`): no GPS positions, so no " \
        "recall to compute" in capsys.readouterr().err
    assert run(root, work, "--no-labels", role="query", query=["--save-preds", "2", "--only-wrong"]) == [2]
    assert "--only-wrong needs positions" in capsys.readouterr().err
    assert main(["index", "--traverse", "day", *COMMON, "--no-labels"]) == 2
    assert "--no-labels is for --dataset vpr-folder" in capsys.readouterr().err


def test_float16_descriptors_are_exported_as_float32_rows_in_frame_order(tmp_path):
    root, work = tmp_path / "data", tmp_path / "work"
    names, _ = write_dataset(root)
    assert run(root, work, "--save-descriptors", "--float16", role="index") == [0]
    stored = np.load(work / "obj-c5" / "index" / "descriptors.npy")
    saved = np.load(work / "obj-c5" / "database_descriptors.npy")
    assert stored.dtype == np.float16 and saved.dtype == np.float32
    np.testing.assert_array_equal(saved, stored.astype(np.float32))
    assert pd.read_csv(work / "obj-c5" / "index" / "frames.csv")["image"].tolist() == sorted(names)
