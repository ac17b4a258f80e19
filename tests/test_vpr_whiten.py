"""`--normalize whiten` (issue 24, item 4): PCA whitening learnt on the centred references, K dimensions, stored
with the index, applied to the queries, refused against another whitening; its rows in the recall table."""

import json

import numpy as np
import pytest
from vpr_fixtures import write_street, write_traverse

from adfa.core.config import override
from adfa.core.errors import UserError
from vpr_night import api
from vpr_night.cli import main
from vpr_night.frames import traverse_frames
from vpr_night.settings import PROFILES

pytestmark = pytest.mark.usefixtures("one_thread")
SETTINGS = override(PROFILES["tiny"], height=64, width=64)
K = 6


@pytest.fixture(scope="module")
def street(tmp_path_factory):
    root = write_street(tmp_path_factory.mktemp("street"))   # day: 20 references, night: 8 queries
    write_traverse(root / "day-train", 10, spacing_m=3.0, offset_m=0.5)
    write_traverse(root / "night-train", 10, spacing_m=3.0, night=True, offset_m=0.7)
    return root


def flags(work):
    return ["--profile", "tiny", "--size", "64", "64", "--method", "obj-c5", "--workdir", str(work)]


@pytest.fixture(scope="module")
def workdir(street, tmp_path_factory):
    """obj-c5 indexed and queried under l2 and whiten (K = 6), and its recall table."""
    work = tmp_path_factory.mktemp("work")
    day, night = (["--traverse", str(street / name)] for name in ("day", "night"))
    whiten = ["--normalize", "whiten", "--mean-traverse"]
    for argv in (["index", *day, *flags(work)], ["index", *day, *flags(work), *whiten, str(street / "day-train"),
                                                 "--whiten-dims", str(K)],
                 ["query", *night, *flags(work), "--top-k", "5"],
                 ["query", *night, *flags(work), "--top-k", "5", *whiten, str(street / "night-train")],
                 ["recall-curve", "--workdir", str(work)]):
        assert main(argv) == 0, argv
    return work


def _unit(rows):
    return rows / np.linalg.norm(rows, axis=1, keepdims=True)


def test_the_whitening_decorrelates_the_centred_references_to_unit_variance(street, workdir):
    from sklearn.decomposition import PCA

    folder = workdir / "obj-c5+whiten" / "index"
    raw = np.load(workdir / "obj-c5" / "index" / "descriptors.npy").astype(np.float64)
    day_train = np.load(workdir / "obj-c5" / "mean-day-train" / "descriptors.npy")
    mean, whitening = np.load(folder / "mean.npy"), np.load(folder / "whitening.npy")
    assert mean == pytest.approx(day_train.mean(axis=0), abs=1e-6)       # centred on day-train's mean first
    assert whitening.shape == (raw.shape[1], K)
    components = (raw - mean) @ whitening
    np.testing.assert_allclose(np.cov(components, rowvar=False), np.eye(K), atol=1e-3)
    # the same components as scikit-learn's whitened PCA of the centred references (up to each one's sign)
    reference = PCA(K, whiten=True, svd_solver="full").fit_transform(raw - mean)
    centred = components - components.mean(axis=0)
    signs = np.sign(np.sum(centred * reference, axis=0))
    np.testing.assert_allclose(centred * signs, reference, atol=2e-3)
    np.testing.assert_allclose(np.load(folder / "descriptors.npy"), _unit(components), atol=1e-5)
    info = json.loads((folder / "index.json").read_text())
    assert info["dim"] == K and info["normalize"]["mode"] == "whiten"
    assert (info["normalize"]["whiten_dims"], info["normalize"]["whiten_traverse"], info["normalize"]["whiten_frames"],
            info["normalize"]["mean_traverse"]) == (K, "day", 20, "day-train")


def test_the_queries_are_centred_on_their_own_domain_and_whitened_with_the_index(workdir):
    index = workdir / "obj-c5+whiten" / "index"
    raw = np.load(workdir / "obj-c5" / "query" / "descriptors.npy").astype(np.float64)
    night_mean = np.load(workdir / "obj-c5" / "mean-night-train" / "descriptors.npy").mean(axis=0)
    expected = _unit((raw - night_mean) @ np.load(index / "whitening.npy"))
    np.testing.assert_allclose(np.load(workdir / "obj-c5+whiten" / "query" / "descriptors.npy"), expected, atol=1e-5)
    side = json.loads((workdir / "obj-c5+whiten" / "matches.json").read_text())
    assert side["label"] == f"Obj-C5 (whiten on day-train / night-train, {K} dims)"
    methods = json.loads((workdir / "recall_curve.json").read_text())["methods"]
    assert list(methods) == ["obj-c5"] and methods["obj-c5"]["whiten"]["normalize"]["mode"] == "whiten"
    top1 = [line.split(",")[4] for line in (workdir / "obj-c5+whiten" / "matches.csv").read_text().splitlines()[1:]
            if line.split(",")[3] == "1"]
    counts = sorted((top1.count(t) for t in set(top1)), reverse=True)
    assert methods["obj-c5"]["whiten"]["top5_hub_share"] == pytest.approx(100 * sum(counts[:5]) / len(top1), abs=0.01)
    assert f"| obj-c5 | whiten on day-train / night-train, {K} dims |" in (workdir / "recall_curve.md").read_text()


def test_more_dimensions_than_the_references_span_are_refused(street, workdir, capsys):
    day = ["index", "--traverse", str(street / "day"), *flags(workdir)]
    assert main([*day, "--normalize", "whiten", "--mean-traverse", str(street / "day-train"), "--whiten-dims",
                 "20"]) == 2
    assert "--whiten-dims 20 exceeds what 20 references of 8192 dimensions span (at most min(references - 1, " \
           "dimensions) = 19)" in capsys.readouterr().err
    assert main([*day, "--whiten-dims", "4"]) == 2
    assert "--whiten-dims goes with --normalize whiten, not l2" in capsys.readouterr().err


def test_queries_whitened_otherwise_than_their_index_are_refused(street, workdir, tmp_path):
    conf = api.method_conf("obj-c5")
    night = api.describe(conf, traverse_frames(street / "night", SETTINGS.spacing_m), workdir / "obj-c5" / "query",
                         domain="night", settings=SETTINGS)
    night_train = api.describe(conf, traverse_frames(street / "night-train", SETTINGS.spacing_m),
                               workdir / "obj-c5" / "mean-night-train", domain="night", settings=SETTINGS)
    index = api.open_index(workdir / "obj-c5+whiten" / "index")
    queries = api.whiten(night, night_train, tmp_path / "queries", index=index)
    assert queries.array.shape == (8, K)
    refs = api.describe(conf, traverse_frames(street / "day", SETTINGS.spacing_m), workdir / "obj-c5" / "index",
                        settings=SETTINGS)
    zeros = tmp_path / "zeros.npy"   # the same K, fitted around another mean: another whitening
    np.save(zeros, np.zeros(refs.array.shape[1], np.float32))
    other = tmp_path / "other"
    api.build_index(api.whiten(refs, zeros, other, dims=K))
    with pytest.raises(UserError, match="the queries were whitened with another whitening"):
        api.search(other, queries)
    with pytest.raises(UserError, match="references normalised 'l2', queries 'whiten'"):
        api.search(workdir / "obj-c5" / "index", queries)
    assert api.search(index, queries).neighbours.shape == (8, 20)
    np.save(other / "whitening.npy", np.load(other / "whitening.npy")[:, :K - 1])
    with pytest.raises(UserError, match="whitening.npy: not the whitening index.json records"):
        api.open_index(other)
