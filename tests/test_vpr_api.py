"""`vpr_night.api` driven directly gives what `vpr-night index / query / recall-curve` give; extractor confs are
merged with their defaults and checked once."""

import json

import pandas as pd
import pytest
from vpr_fixtures import write_street

from adfa.core.config import override
from adfa.core.errors import UserError
from vpr_night import api
from vpr_night.cli import main
from vpr_night.frames import traverse_frames
from vpr_night.recall_summary import read_sidecar
from vpr_night.settings import PROFILES

pytestmark = pytest.mark.usefixtures("one_thread")
SETTINGS = override(PROFILES["tiny"], height=64, width=64)


@pytest.fixture(scope="module")
def street(tmp_path_factory):
    return write_street(tmp_path_factory.mktemp("street"))


def test_the_api_gives_the_commands_matches_and_recall(street, tmp_path):
    cli, work = tmp_path / "cli", tmp_path / "api"
    flags = ["--profile", "tiny", "--size", "64", "64", "--method", "obj-c5", "--workdir", str(cli)]
    assert main(["index", "--traverse", str(street / "day"), *flags]) == 0
    assert main(["query", "--traverse", str(street / "night"), *flags, "--top-k", "5"]) == 0
    assert main(["recall-curve", "--workdir", str(cli)]) == 0

    conf = api.method_conf("obj-c5")
    day, night = (traverse_frames(street / name, SETTINGS.spacing_m) for name in ("day", "night"))
    refs = api.describe(conf, day, work / "obj-c5" / "index", domain="day", settings=SETTINGS)
    assert api.build_index(refs)["count"] == 20
    index = api.open_index(work / "obj-c5" / "index")
    queries = api.describe(conf, night, work / "obj-c5" / "query", domain="night", settings=SETTINGS, index=index)
    matches = api.search(index, queries, top_k=5)

    expected = pd.read_csv(cli / "obj-c5" / "matches.csv")
    pd.testing.assert_frame_equal(matches.table, expected, check_exact=False, rtol=1e-9)
    record = read_sidecar(cli / "obj-c5" / "matches.csv")   # its paths, named relative to it, read back
    assert matches.record == {**record, "index_dir": str((work / "obj-c5" / "index").absolute())}
    by_cli = json.loads((cli / "recall_curve.json").read_text())["methods"]["obj-c5"]
    summary = api.summarise(matches)
    assert {k: v for k, v in summary.items() if k != "matches"} == {k: v for k, v in by_cli.items() if k != "matches"}
    assert summary["recall_at_25m"]["5"] == 1.0 and "chance_recall_at_25m" in summary
    saved = matches.save(work / "obj-c5" / "matches.csv")
    assert api.summarise(saved) == {**summary, "matches": str(saved)}


def test_a_changed_size_is_refused_before_describing(street, tmp_path):
    conf = api.method_conf("obj-c5")
    refs = api.describe(conf, traverse_frames(street / "day"), tmp_path / "index", settings=SETTINGS)
    api.build_index(refs)
    index = api.open_index(tmp_path / "index")
    with pytest.raises(UserError, match=r"other preprocessing than the queries \(size"):
        api.describe(conf, traverse_frames(street / "night"), tmp_path / "query", domain="night",
                     settings=override(SETTINGS, width=96), index=index)
    assert not (tmp_path / "query").exists()


def test_extractor_confs_are_merged_with_their_defaults_and_checked():
    ctx = api.Context(size=(32, 32))
    extractor = api.load_extractor({"extractor": "resnet_c5", "method": "mine", "seed": 3}, ctx)
    assert {k: extractor.conf[k] for k in ("depth", "untrained", "seed", "normalize", "label")} == {
        "depth": 50, "untrained": False, "seed": 3, "normalize": "l2", "label": "mine"}
    assert extractor.weights == "random init (seed 3)"
    with pytest.raises(UserError, match="mine: unknown setting.s. layers; resnet_c5 takes"):
        api.load_extractor({"extractor": "resnet_c5", "method": "mine", "layers": 3}, ctx)
    with pytest.raises(UserError, match="depth must be one of 50, 101, got 34"):
        api.load_extractor({**api.method_conf("obj-c5"), "depth": 34}, ctx)
    with pytest.raises(UserError, match="untrained must be bool, got 'yes'"):
        api.load_extractor({**api.method_conf("obj-c5"), "untrained": "yes"}, ctx)
    with pytest.raises(UserError, match="output must be one of wpca, conv5"):
        api.load_extractor({**api.method_conf("nv"), "output": "conv4"}, ctx)
    with pytest.raises(UserError, match="unknown extractor 'sift'"):
        api.load_extractor({"extractor": "sift", "method": "sift"}, ctx)
    with pytest.raises(UserError, match="names no method"):
        api.load_extractor({"extractor": "resnet_c5"}, ctx)
