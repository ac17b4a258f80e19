"""`adfa compare` (Table 1, the day-twin bound, Fig. 4 and failure figures) and `adfa ablate-stages`
(Table 2) on tiny runs, and the figure helpers."""

import csv
import json
import shutil

import numpy as np
import pytest
from cli_fixtures import parse
from depth_fixtures import make_day_run, write_day_night, write_image_traverse

from adfa import api
from adfa.commands import ablate_stages, adabn, compare, train_night
from adfa.core.errors import UserError
from adfa.core.paths import portable
from adfa.data.layout import TraverseWriter
from adfa.evaluation.comparison import ceiling_bounds
from adfa.evaluation.figures import abs_rel_map, depth_rgb, image_grid, spread_indices
from adfa.evaluation.tables import open_test_set
from adfa.train_day.config import PROFILES as DAY_PROFILES
from baselines.depth.commands import train_cyclegan

PNG = b"\x89PNG\r\n\x1a\n"


pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A tiny day run, one-step night-encoder and CycleGAN runs from it, and a night-test traverse with depth/."""
    root = tmp_path_factory.mktemp("cmp")
    day, night = write_day_night(root, night_size=(32, 48))
    rng = np.random.default_rng(1)
    test = write_image_traverse(root / "night-test", {3000 + t: rng.integers(0, 50, (32, 48, 3), dtype=np.uint8)
                                                for t in range(5)})
    (test.path / "depth").mkdir()
    for k, t in enumerate(test.timestamps):
        gt = np.linspace(2, 30 + 5 * k, 32 * 48, dtype=np.float32).reshape(32, 48)
        gt[:3] = 0  # sky: no GT
        np.save(test.path / "depth" / f"{t}.npy", gt)
    day_run = make_day_run(root / "day-run", DAY_PROFILES["tiny"])
    common = ["--day-model", day_run, "--day", day.path, "--night", night.path, "--profile", "tiny", "--steps", 1]
    train_night.run(parse(train_night, *common, "--out", root / "adfa"))
    train_cyclegan.run(parse(train_cyclegan, *common, "--out", root / "cyclegan"))
    return root, day, night, test, day_run


def test_compare_writes_table1_bounds_and_figures(runs):
    root, _, _, test, day_run = runs
    out = root / "compare"
    compare.run(parse(compare, "--md2-day", day_run, "--md2-night", day_run, "--cyclegan", root / "cyclegan",
                      "--adfa", root / "adfa", "--test", test.path, "--figure-frames", 2, "--failure-frames", 3,
                      "--out", out))
    table = json.loads((out / "table1.json").read_text())
    assert table["caps"] == ["40", "60"]
    names = [r["name"] for r in table["rows"]]
    assert names == ["Monodepth2 (Day)", "Monodepth2 (Night)", "CycleGAN", "ADFA"]
    assert [r["kind"] for r in table["rows"]] == ["day-depth", "day-depth", "cyclegan", "night-encoder"]
    assert table["rows"][3]["run"] == "../adfa"             # relative to the table's folder
    assert all(r["counts"]["frames"] == 5 for r in table["rows"])
    day_row, night_row, cg_row, adfa_row = table["rows"]
    assert day_row["results"] == night_row["results"]  # the same run twice gives the same numbers
    assert adfa_row["results"]["40"]["abs_rel"] != day_row["results"]["40"]["abs_rel"]
    assert cg_row["results"]["40"]["abs_rel"] != day_row["results"]["40"]["abs_rel"]
    with open(out / "table1.csv") as f:
        lines = list(csv.DictReader(f))
    assert len(lines) == 8 and {line["run"] for line in lines} == {"../day-run", "../cyclegan", "../adfa"}
    md = (out / "table1.md").read_text()
    assert "**Max depth 40 m**" in md and "| ADFA |" in md
    assert "- ADFA: `../adfa` (night-encoder, step-00000001.pt)" in md
    assert json.loads((out / "bounds.json").read_text()) == {"cap": "40", "bounds": []}  # no day twin here
    assert "classes" not in table and "by semantic class" not in md  # a traverse without semantic labels
    assert (out / "gt_depths.npz").exists()
    for name in ("fig4_qualitative.png", "failure_cases.png"):
        assert (out / name).read_bytes()[:8] == PNG


def test_compare_refuses_wrong_runs(runs, tmp_path):
    root, _, _, test, day_run = runs
    with pytest.raises(UserError, match="the CycleGAN row needs a 'cyclegan' run, this is a 'day-depth' run"):
        compare.run(parse(compare, "--cyclegan", day_run, "--test", test.path, "--out", tmp_path))
    with pytest.raises(UserError, match="name at least one run"):
        compare.run(parse(compare, "--test", test.path, "--out", tmp_path))
    with pytest.raises(UserError, match="no depth/ folder; pass --gt-depths"):
        compare.run(parse(compare, "--adfa", root / "adfa", "--test", root / "night-train", "--out", tmp_path))


def test_compare_adds_the_paired_reference_and_the_day_twin_ceiling(runs, tmp_path):
    root, _, _, test, day_run = runs
    rng = np.random.default_rng(2)
    twin = write_image_traverse(tmp_path / "night-test-by-day", {
        int(t): rng.integers(100, 255, (32, 48, 3), dtype=np.uint8) for t in test.timestamps})
    (twin.path / "traverse.json").write_text(json.dumps({"day_twin_of": "night-test"}))
    train_night.run(parse(train_night, "--day-model", day_run, "--day", twin.path, "--night", test.path,
                          "--objective", "paired", "--profile", "tiny", "--steps", 1, "--out", tmp_path / "paired"))
    out = tmp_path / "cmp"
    common = ["--test", test.path, "--figure-frames", 0, "--failure-frames", 0, "--out", out]
    compare.run(parse(compare, "--md2-day", day_run, "--adfa", root / "adfa", "--paired", tmp_path / "paired",
                      "--day-twin", twin.path, *common))
    rows = json.loads((out / "table1.json").read_text())["rows"]
    assert [r["name"] for r in rows] == ["Monodepth2 (Day)", "ADFA", "Paired features (reference)",
                                         "Monodepth2 (Day) on the day twin (ceiling)"]
    assert [r["reference"] for r in rows] == [False, False, True, True]
    assert [r["id"] for r in rows] == ["md2_day", "adfa", "paired", "ceiling"]  # rows keyed by ids, not names
    assert "| *Monodepth2 (Day) on the day twin (ceiling)* |" in (out / "table1.md").read_text()
    day_row, ceiling = rows[0], rows[3]
    assert (ceiling["run"], ceiling["traverse"]) == (portable(day_run, out), portable(twin.path, out))
    assert ceiling["results"]["40"]["abs_rel"] != day_row["results"]["40"]["abs_rel"]  # other images, same GT
    ratio = ceiling["results"]["40"]["abs_rel"] / day_row["results"]["40"]["abs_rel"]
    bounds = json.loads((out / "bounds.json").read_text())["bounds"]
    assert len(bounds) == 1 and f"goes below {ratio:.3f} x Monodepth2 (Day)" in bounds[0]
    with pytest.raises(UserError, match="needs a train-night run with --objective adversarial, this one is paired"):
        compare.run(parse(compare, "--adfa", tmp_path / "paired", *common))
    with pytest.raises(UserError, match="--objective paired, this one is adversarial"):
        compare.run(parse(compare, "--paired", root / "adfa", *common))
    with pytest.raises(UserError, match="not a day twin"):
        compare.run(parse(compare, "--md2-day", day_run, "--day-twin", test.path, *common))
    with pytest.raises(UserError, match="pass --md2-day too"):
        compare.run(parse(compare, "--adfa", root / "adfa", "--day-twin", twin.path, *common))


def test_compare_gives_each_row_its_interval_and_its_paired_interval_against_adfa(runs, tmp_path):
    root, _, night, test, day_run = runs
    adabn.run(parse(adabn, "--day-model", day_run, "--traverse", night.path, "--out", tmp_path / "adabn"))
    out = tmp_path / "cmp"
    common = ["--test", test.path, "--figure-frames", 0, "--failure-frames", 0, "--out", out]
    compare.run(parse(compare, "--md2-day", day_run, "--adabn", tmp_path / "adabn", "--adfa", root / "adfa", *common))
    rows = {r["id"]: r for r in json.loads((out / "table1.json").read_text())["rows"]}
    assert [r["name"] for r in rows.values()] == ["Monodepth2 (Day)", "Monodepth2 (Day) + AdaBN", "ADFA"]
    for cap in ("40", "60"):
        adfa = rows["adfa"]["results"][cap]
        assert "abs_rel_minus_adfa_ci95" not in adfa  # ADFA is the reference of the differences
        for row in rows.values():
            results = row["results"][cap]
            low, high = results["abs_rel_ci95"]
            assert low <= results["abs_rel"] <= high and low < high
        for row in ("md2_day", "adabn"):
            low, high = rows[row]["results"][cap]["abs_rel_minus_adfa_ci95"]
            assert low <= rows[row]["results"][cap]["abs_rel"] - adfa["abs_rel"] <= high  # every frame in both
    # AdaBN changes the day model's depth: the statistics moved, the weights did not
    assert rows["adabn"]["results"]["40"]["abs_rel"] != rows["md2_day"]["results"]["40"]["abs_rel"]
    md = (out / "table1.md").read_text()
    assert "frame-bootstrap 95% intervals" in md and "| Monodepth2 (Day) + AdaBN |" in md
    adfa_line = next(line for line in md.splitlines() if line.startswith("| ADFA | ") and "[" in line)
    assert adfa_line.endswith("| — |")  # no difference of ADFA with itself
    with pytest.raises(UserError, match="needs a run of `adfa adabn`, this is a day model"):
        compare.run(parse(compare, "--adabn", day_run, *common))
    with pytest.raises(UserError, match="this is a run of `adfa adabn`: pass it as --adabn"):
        compare.run(parse(compare, "--md2-day", tmp_path / "adabn", *common))


def test_compare_scores_each_semantic_class_per_frame(runs, tmp_path):
    """Each frame labelled one class: car is frame 0's Abs Rel, pole (signs merged in) frame 1's, road the mean
    of frames 2-4's, so Table 1's mean over the five frames is (car + pole + 3 road) / 5; absent classes None."""
    root, _, _, test, day_run = runs
    labelled = tmp_path / "night-test"
    shutil.copytree(test.path, labelled)
    classes = {"sky": 0, "road": 1, "sidewalk": 2, "building": 4, "vegetation": 6, "pole": 7, "traffic-sign": 8,
               "car": 10}
    (labelled / "traverse.json").write_text(json.dumps({"semantic_classes": classes}))
    writer = TraverseWriter(labelled)
    for stamp, label in zip(test.timestamps, ("car", "traffic-sign", "road", "road", "road"), strict=True):
        writer.write_semantic(int(stamp), np.full((32, 48), classes[label], np.uint8))
    out = tmp_path / "cmp"
    found = api.compare(out, {"md2_day": day_run, "adfa": root / "adfa"}, test=str(labelled), figure_frames=0,
                        failure_frames=0)
    table = json.loads((out / "table1.json").read_text())
    assert table["classes"] == found["classes"]
    assert set(table["classes"]) == {"Monodepth2 (Day)", "ADFA"}  # keyed by row name
    for row in table["rows"]:
        by_class = table["classes"][row["name"]]
        assert (by_class["sidewalk"], by_class["building"], by_class["vegetation"]) == (None, None, None)
        mean = (by_class["car"] + by_class["pole"] + 3 * by_class["road"]) / 5
        assert mean == pytest.approx(row["results"]["40"]["abs_rel"], rel=1e-9)
    assert table["classes"]["ADFA"] != table["classes"]["Monodepth2 (Day)"]
    md = (out / "table1.md").read_text()
    assert "Abs Rel by semantic class" in md and "| road | sidewalk | building | car | pole | vegetation |" in md


def test_ablate_stages_trains_the_four_variants(runs):
    root, day, night, test, day_run = runs
    out = root / "ablation"
    argv = ["--day-model", day_run, "--day", day.path, "--night", night.path, "--test", test.path,
            "--profile", "tiny", "--steps", 1, "--out", out]
    ablate_stages.run(parse(ablate_stages, *argv))
    table = json.loads((out / "table2.json").read_text())
    assert table["caps"] == ["40"]
    assert [r["name"] for r in table["rows"]] == ["Full conv layers", "without cnv-1", "without cnv-1,2",
                                                   "without cnv-1,2,3"]
    stages = [json.loads((out / folder / "run.json").read_text())["config"]["adapt_stages"]
              for _, folder, _ in api.ABLATION_VARIANTS]
    assert stages == [[1, 2, 3, 4, 5], [2, 3, 4, 5], [3, 4, 5], [4, 5]]
    assert len({r["results"]["40"]["abs_rel"] for r in table["rows"]}) == 4  # four different encoders
    first = (out / "all-stages" / "checkpoints").iterdir().__next__().stat().st_mtime_ns
    ablate_stages.run(parse(ablate_stages, *argv))  # a rerun continues: nothing is trained again
    assert (out / "all-stages" / "checkpoints").iterdir().__next__().stat().st_mtime_ns == first


def test_gt_is_exported_once_per_test_traverse(tmp_path):
    def traverse(name, stamps, metres):
        t = write_image_traverse(tmp_path / name, {s: np.zeros((4, 6, 3), np.uint8) for s in stamps})
        (t.path / "depth").mkdir()
        for s in stamps:
            np.save(t.path / "depth" / f"{s}.npy", np.full((4, 6), metres, np.float32))
        return t.path

    out = tmp_path / "out"
    first = open_test_set(traverse("a", [1, 2], 5.0), "tiny", None, out)
    assert first.gt.depth.shape == (2, 4, 6) and (first.gt.depth == 5).all()
    again = open_test_set(traverse("b", [7, 8, 9], 9.0), "tiny", None, out)  # other frames: exported anew
    assert again.gt.timestamps.tolist() == [7, 8, 9] and (again.gt.depth == 9).all()


def test_ceiling_bounds():
    def row(name, abs_rel):
        return {"name": name, "results": {"40": {"abs_rel": abs_rel, "rmse": 9.0}}}

    day, twin = row("Monodepth2 (Day)", 0.5), row("Monodepth2 (Day) on the day twin (ceiling)", 0.2)
    assert ceiling_bounds(day, twin) == {"cap": "40", "bounds": [
        "the day twin gives Abs Rel 0.2000: no adaptation of the night encoder alone goes below 0.400 x "
        "Monodepth2 (Day) here"]}
    assert ceiling_bounds(day, None) == {"cap": "40", "bounds": []}


def test_abs_rel_map_and_figure_helpers(tmp_path):
    gt = np.array([[10.0, 20.0], [0.0, 50.0]], dtype=np.float32)
    pred = np.array([[5.0, 5.0], [5.0, 5.0]], dtype=np.float32)
    err = abs_rel_map(gt, pred, ratio=2.0, cap=40.0)
    np.testing.assert_allclose(err[0], [0.0, 0.5])
    assert np.isnan(err[1]).all()  # no GT, and GT beyond the cap
    rgb = depth_rgb(gt)
    assert rgb.shape == (2, 2, 3) and rgb.dtype == np.uint8 and (rgb[1, 0] == 0).all() and rgb[0, 0].any()
    assert spread_indices(10, 3) == [0, 4, 9] and spread_indices(2, 5) == [0, 1]
    image = np.zeros((8, 16, 3), np.uint8)
    path = image_grid([[image, err]], ["a", "b"], ["r"], tmp_path / "g.png")
    assert path.read_bytes()[:8] == PNG
    with pytest.raises(ValueError, match="row 0 has 1 cells for 2 columns"):
        image_grid([[image]], ["a", "b"], ["r"], tmp_path / "h.png")
