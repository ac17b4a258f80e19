"""`--normalize center` / `center-queries`, the ceiling of day-image queries (`--day-queries`), hubness and the recall
table of `vpr-night recall-curve` (issue 23, items 5 and 7)."""

import json

import numpy as np
import pandas as pd
import pytest
from vpr_fixtures import write_street, write_traverse

from adfa.core.config import override
from adfa.core.errors import UserError
from vpr_night import api
from vpr_night.cli import main
from vpr_night.frames import traverse_frames
from vpr_night.recall import hubness
from vpr_night.settings import PROFILES
from vpr_night.significance import paired_difference

pytestmark = pytest.mark.usefixtures("one_thread")
SETTINGS = override(PROFILES["tiny"], height=64, width=64)


@pytest.fixture(scope="module")
def street(tmp_path_factory):
    root = write_street(tmp_path_factory.mktemp("street"))
    write_traverse(root / "day-train", 10, spacing_m=3.0, offset_m=0.5)
    write_traverse(root / "night-train", 10, spacing_m=3.0, night=True, offset_m=0.7)
    write_traverse(root / "night-by-day", 8, spacing_m=4.0, offset_m=1.0)   # the night pass's day twin
    return root


@pytest.fixture(scope="module")
def workdir(street, tmp_path_factory):
    """obj-c5 indexed under l2 and center, queried under l2, center, center-queries and with the day twins."""
    work = tmp_path_factory.mktemp("work")
    flags = ["--profile", "tiny", "--size", "64", "64", "--method", "obj-c5", "--workdir", str(work)]
    day, night = (["--traverse", str(street / name)] for name in ("day", "night"))
    query = ["query", *night, *flags, "--top-k", "5"]
    for argv in (["index", *day, *flags], ["index", *day, *flags, "--normalize", "center", "--mean-traverse",
                                           str(street / "day-train")],
                 query, [*query, "--normalize", "center", "--mean-traverse", str(street / "night-train")],
                 [*query, "--normalize", "center-queries"],
                 ["query", "--traverse", str(street / "night-by-day"), *flags, "--top-k", "5", "--day-queries"],
                 ["recall-curve", "--workdir", str(work)]):
        assert main(argv) == 0, argv
    return work


def _side(work, name):
    return json.loads((work / name / "matches.json").read_text())


def test_each_domain_is_centred_on_its_training_frames_mean_and_normalised_again(street, workdir):
    conf = api.method_conf("obj-c5")
    raw, _ = (np.load(workdir / "obj-c5" / side / "descriptors.npy") for side in ("query", "index"))
    night_train = np.load(workdir / "obj-c5" / "mean-night-train" / "descriptors.npy")
    mean = night_train.mean(axis=0)
    assert np.load(workdir / "obj-c5+center" / "query" / "mean.npy") == pytest.approx(mean, abs=1e-6)
    expected = (raw - mean) / np.linalg.norm(raw - mean, axis=1, keepdims=True)
    assert np.load(workdir / "obj-c5+center" / "query" / "descriptors.npy") == pytest.approx(expected, abs=1e-5)
    day_mean = np.load(workdir / "obj-c5+center" / "index" / "mean.npy")
    refs = api.describe(conf, traverse_frames(street / "day-train", SETTINGS.spacing_m), workdir / "check",
                        settings=SETTINGS)
    assert day_mean == pytest.approx(refs.array.mean(axis=0), abs=1e-6)   # day-train's, through the day domain
    index = json.loads((workdir / "obj-c5+center" / "index" / "index.json").read_text())["normalize"]
    assert (index["mode"], index["mean_traverse"], index["mean_frames"]) == ("center", "day-train", 10)


def test_the_sidecars_record_the_means_and_mark_the_transductive_variant(workdir):
    center, queries = _side(workdir, "obj-c5+center"), _side(workdir, "obj-c5+center-queries")
    assert center["normalize"]["mean_traverse"] == "night-train" and not center["normalize"]["transductive"]
    assert center["normalize"]["reference_mean_traverse"] == "day-train"
    assert center["label"] == "Obj-C5 (center on day-train / night-train)"
    assert queries["normalize"]["transductive"] and queries["normalize"]["mean_traverse"] == "night"
    assert "transductive" in queries["label"]
    assert _side(workdir, "obj-c5")["normalize"] == {"mode": "l2"}
    assert _side(workdir, "obj-c5+day")["query_traverse"].endswith("night-by-day")


def test_recall_curve_nests_the_variants_with_hubness_and_the_ceiling(workdir):
    methods = json.loads((workdir / "recall_curve.json").read_text())["methods"]
    assert list(methods) == ["obj-c5"]
    row = methods["obj-c5"]
    assert row["center"]["normalize"]["mode"] == "center" and row["center-queries"]["normalize"]["transductive"]
    ceiling = pd.read_csv(workdir / "obj-c5+day" / "matches.csv")
    assert row["ceiling"]["recall_at_25m"]["1"] == pytest.approx((ceiling.query("rank == 1")["gps_error_m"]
                                                                  <= 25).mean())
    top1 = pd.read_csv(workdir / "obj-c5" / "matches.csv").query("rank == 1")["ref_timestamp"]
    counts = top1.value_counts()
    assert row["distinct_top1"] == len(counts)
    assert row["top5_hub_share"] == pytest.approx(100 * counts.iloc[:5].sum() / len(top1), abs=0.01)
    table = (workdir / "recall_curve.md").read_text()
    assert "| obj-c5 | center on day-train / night-train |" in table
    assert "| obj-c5 | center-queries: transductive, day-train / the queries' own mean |" in table


def test_hubness_counts_the_five_most_returned_references():
    top1 = np.array([3] * 10 + [4] * 5 + [5, 6, 7, 8, 9])   # 20 queries, 7 references returned first
    assert hubness(top1) == {"top5_hub_share": 90.0, "distinct_top1": 7}


def test_queries_normalised_otherwise_than_their_index_are_refused(street, workdir, capsys):
    flags = ["--profile", "tiny", "--size", "64", "64", "--method", "obj-c5", "--workdir", str(workdir)]
    night = ["query", "--traverse", str(street / "night"), *flags]
    l2_index = workdir / "obj-c5" / "index"
    assert main([*night, "--index-dir", str(l2_index), "--normalize", "center-queries"]) == 2
    assert f"{l2_index / 'index.json'}: references normalised 'l2', queries 'center-queries'" in capsys.readouterr().err
    centred = api.open_index(workdir / "obj-c5+center" / "index")
    queries = api.describe(api.method_conf("obj-c5"), traverse_frames(street / "night", SETTINGS.spacing_m),
                           workdir / "obj-c5" / "query", domain="night", settings=SETTINGS)
    with pytest.raises(UserError, match="references normalised 'center', queries 'l2'"):
        api.search(centred, queries)
    assert main([*night, "--mean-traverse", "night-train"]) == 2
    assert "--mean-traverse goes with --normalize center" in capsys.readouterr().err
    assert main([*night, "--day-queries", "--normalize", "center"]) == 2
    assert "--day-queries measures the ceiling under l2" in capsys.readouterr().err


def test_a_mean_that_does_not_fit_is_refused_by_name(street, workdir, tmp_path):
    conf = api.method_conf("obj-c5")
    night = api.describe(conf, traverse_frames(street / "night", SETTINGS.spacing_m), workdir / "obj-c5" / "query",
                         domain="night", settings=SETTINGS)
    wrong = tmp_path / "mean.npy"
    np.save(wrong, np.zeros(7, np.float32))
    with pytest.raises(UserError, match=f"{wrong}: a mean of 7 dimensions for descriptors of 8192"):
        api.center(night, wrong, tmp_path / "c")
    with pytest.raises(UserError, match="the very frames it centres"):
        api.center(night, night, tmp_path / "c")
    day_train = api.describe(conf, traverse_frames(street / "day-train", SETTINGS.spacing_m), workdir / "check",
                             settings=SETTINGS)
    with pytest.raises(UserError, match="day descriptors cannot centre night ones"):
        api.center(night, day_train, tmp_path / "c")
    with pytest.raises(UserError, match="own mean is for queries"):
        api.center(day_train, None, tmp_path / "c")
    folder = tmp_path / "index"   # a centred index whose mean.npy was replaced
    refs = api.describe(conf, traverse_frames(street / "day", SETTINGS.spacing_m), workdir / "obj-c5" / "index",
                        settings=SETTINGS)
    api.build_index(api.center(refs, day_train, folder))
    np.save(folder / "mean.npy", np.zeros(16, np.float32))
    with pytest.raises(UserError, match=f"{folder / 'mean.npy'}: a mean of 16 dimensions for descriptors of 8192"):
        api.open_index(folder)


def _write(tmp_path, name, top1, normalize=None):
    from vpr_night.matches import matches_table

    q_pos = np.stack([np.arange(40) * 10.0, np.zeros(40)], axis=1)
    table = matches_table(np.arange(40), q_pos, np.arange(40), q_pos + [0.0, 2.0], np.asarray(top1)[:, None],
                          np.zeros((40, 1)))
    table.to_csv(tmp_path / f"{name}.csv", index=False)
    if normalize:
        (tmp_path / f"{name}.json").write_text(json.dumps({"normalize": normalize}))
    return str(tmp_path / f"{name}.csv")


def test_the_recall_table_pairs_every_row_with_ours_and_centred_rows_with_md2(tmp_path):
    from vpr_night.studies.reference_results import vpr_variants

    right = np.arange(40)
    wrong = (right + 20) % 40                                  # 200 m away
    hits = {"md2-c5": 10, "ours-c5": 30, "md2-c5+center": 20, "ours-c5+center": 35, "ours-c5+day": 38}
    centred = {"mode": "center", "transductive": False, "mean_traverse": "night-train",
               "reference_mean_traverse": "day-train"}
    files = [_write(tmp_path, name, np.where(right < n, right, wrong), centred if "center" in name else None)
             for name, n in hits.items()]
    out = tmp_path / "demo" / "vpr"
    assert main(["recall-curve", "--matches", *files, "--out", str(out), "--bootstrap", "500"]) == 0
    methods = json.loads((out / "recall_curve.json").read_text())["methods"]
    assert sorted(methods) == ["md2-c5", "ours-c5"]
    assert str(tmp_path) not in json.dumps(methods)  # every matches file, nested variants' too, relative to --out
    expected = paired_difference(right < 10, right < 30, 500)
    assert methods["md2-c5"]["versus_ours_c5"]["interval"] == pytest.approx(expected["interval"])
    center = paired_difference(right < 35, right < 20, 500)
    assert methods["ours-c5"]["center"]["versus_md2_c5"]["interval"] == pytest.approx(center["interval"])
    extra = {name: vpr_variants(m) for name, m in methods.items()}
    assert extra["ours-c5"]["ceiling_r1"] == 95.0 and "ceiling_r1" not in extra["md2-c5"]
    assert extra["md2-c5"]["r1_minus_ours_c5_ci95"] == [round(100 * v, 2) for v in expected["interval"]]
    assert extra["ours-c5"]["center"]["recall"]["1"] == 87.5
    assert extra["ours-c5"]["center"]["r1_minus_md2_c5_ci95"] == [round(100 * v, 2) for v in center["interval"]]
    assert extra["md2-c5"]["top5_hub_share"] == methods["md2-c5"]["top5_hub_share"]
    table = (out / "recall_curve.md").read_text()
    assert "| ours-c5 | center on day-train / night-train | 87.5 [" in table and "| 95.0 | 92% |" in table


def test_the_demo_runs_the_centred_and_the_ceiling_stages(tmp_path):
    from adfa.data.layout import DAY_TWIN_NAMES
    from vpr_night.studies.demo import build_stages

    stages = {s.name: s for s in build_stages("tiny", tmp_path)}
    names = list(stages)
    assert stages["vpr-index-center"].settings["normalize"] == stages["vpr-query-center"].settings["normalize"] \
        == "center"
    ceiling = stages["vpr-query-ceiling"].settings
    assert ceiling["day_queries"] and ceiling["traverse"] in DAY_TWIN_NAMES
    assert names.index("day-twins") < names.index("vpr-index") < names.index("vpr-query-ceiling") \
        < names.index("recall-curve")
