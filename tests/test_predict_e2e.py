"""End to end on the tiny profile: a day-depth run folder (untrained weights) and a traverse folder through the
real `adfa.inference.predictor.load_predictor`, `adfa.data.Traverse`, `adfa predict`, export-gt and
`adfa eval-depth`."""

import json

import numpy as np
import pytest
from cli_fixtures import parse
from depth_fixtures import make_day_run, write_image_traverse

import adfa.inference.predict as p
from adfa.commands import eval_depth, predict
from adfa.core.errors import UserError
from adfa.data.ground_truth import export_gt
from adfa.train_day.config import PROFILES


@pytest.fixture
def setup(tmp_path, one_thread):
    rng = np.random.default_rng(0)
    traverse = write_image_traverse(tmp_path / "night-test", {
        t: rng.integers(0, 256, (32, 48, 3), dtype=np.uint8) for t in (11, 22, 33)})
    run = make_day_run(tmp_path / "day", PROFILES["tiny"])
    return tmp_path, traverse, str(run)


def test_predict_and_evaluate_a_day_run(setup):
    tmp_path, traverse, run = setup
    predict.run(parse(predict, "--model", run, "--traverse", str(traverse.path), "--out", str(tmp_path / "pred"),
                      "--profile", "tiny"))
    saved = {t: np.load(tmp_path / "pred" / f"{t}.npy") for t in (11, 22, 33)}
    assert all(d.shape == (32, 48) and np.all(d > 0) for d in saved.values())  # the images' size
    assert not np.allclose(saved[11], saved[22])  # different images, different depth
    # the traverse's depth/: three times the model's own depth, with a hole of no GT; exported for 33, 11
    (traverse.path / "depth").mkdir()
    for t, depth in saved.items():
        gt = 3 * depth
        gt[:4, :4] = 0
        np.save(traverse.path / "depth" / f"{t}.npy", gt)
    export_gt(traverse, tmp_path / "gt.npz", stamps=[33, 11], source="depth", progress=False)
    out = tmp_path / "res.json"
    eval_depth.run(parse(eval_depth, "--model", run, "--traverse", str(traverse.path), "--gt-depths",
                         str(tmp_path / "gt.npz"), "--profile", "tiny", "--json", str(out)))
    result = json.loads(out.read_text())
    assert result["results"]["40"]["abs_rel"] == pytest.approx(0.0, abs=1e-5)
    assert result["results"]["60"]["a1"] == 1.0
    assert result["scale_ratios"]["40"]["median"] == pytest.approx(3.0, rel=1e-5)
    assert result["counts"]["per_cap"]["40"]["pixels"] == 2 * (32 * 48 - 16)
    # the predictions saved by `adfa predict` give the same numbers as the model run
    np.save(tmp_path / "preds.npy", np.stack([saved[33], saved[11]]))
    eval_depth.run(parse(eval_depth, "--pred-depths", str(tmp_path / "preds.npy"), "--gt-depths",
                         str(tmp_path / "gt.npz"), "--json", str(out)))
    again = json.loads(out.read_text())["results"]
    assert all(again[cap] == pytest.approx(result["results"][cap]) for cap in ("40", "60"))


def test_a_checkpoint_of_another_architecture_is_refused(setup):
    tmp_path, traverse, run = setup
    info = json.loads((tmp_path / "day" / "run.json").read_text())
    info["config"]["encoder_layers"] = 34
    (tmp_path / "day" / "run.json").write_text(json.dumps(info))
    with pytest.raises(UserError, match="day_encoder weights do not fit"):
        p.load_model(run, "cpu")
