"""`adfa adabn` (Monodepth2 (Day) + AdaBN): F_d's BatchNorm statistics re-estimated on night images, every
weight kept, written as a day-depth run that the depth commands load."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from cli_fixtures import parse
from depth_fixtures import make_day_run, make_night_run, write_day_night
from torch import nn

from adfa.commands import adabn
from adfa.core.errors import UserError
from adfa.core.fileio import load_checkpoint
from adfa.core.paths import expand
from adfa.core.run_kinds import DAY_DEPTH
from adfa.core.runs import RunDir
from adfa.inference.adabn import reestimate_batchnorm
from adfa.inference.predict import images_to_batch
from adfa.inference.predictor import load_predictor
from adfa.train_day.config import PROFILES as DAY_PROFILES

pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def adapted(tmp_path_factory):
    """A tiny day run and its AdaBN run on four night frames, in batches of two."""
    root = tmp_path_factory.mktemp("adabn")
    _, night = write_day_night(root)
    day_run = make_day_run(root / "md2-day", DAY_PROFILES["tiny"])
    adabn.run(parse(adabn, "--day-model", day_run, "--traverse", night.path, "--frames", 4, "--batch-size", 2,
                    "--out", root / "md2-day-adabn"))
    return root, night, day_run, root / "md2-day-adabn"


def _networks(run):
    state, _ = load_checkpoint(RunDir(run).require_checkpoint(), DAY_DEPTH)
    return state


def test_only_the_batchnorm_statistics_change(adapted):
    _, _, day_run, out = adapted
    day, ours = _networks(day_run), _networks(out)
    assert set(day) >= set(ours) == {"day_encoder", "depth_decoder", "pose_encoder", "pose_decoder"}
    statistics = ("running_mean", "running_var", "num_batches_tracked")
    for network, tensors in ours.items():
        for key, value in tensors.items():
            if network == "day_encoder" and key.endswith(statistics):
                continue
            assert value.dtype == day[network][key].dtype and torch.equal(value, day[network][key]), (network, key)
    means = [k for k in ours["day_encoder"] if k.endswith("running_mean")]
    assert means and all(not torch.equal(ours["day_encoder"][k], day["day_encoder"][k]) for k in means)
    assert all(ours["day_encoder"][k.replace("running_mean", "num_batches_tracked")] == 2 for k in means)
    info = json.loads((out / "run.json").read_text())
    assert info["kind"] == DAY_DEPTH and info["config"] == json.loads((day_run / "run.json").read_text())["config"]
    assert {k: info["adabn"][k] for k in ("checkpoint", "frames", "batch_size")} == {
        "checkpoint": "step-00000001.pt", "frames": 4, "batch_size": 2}
    # the day model and traverse are named without this machine's folders, and read back to the inputs
    assert not any(Path(info["adabn"][k]).is_absolute() for k in ("day_model", "traverse"))
    assert expand(info["adabn"]["day_model"], out) == day_run.absolute()


def test_the_first_batchnorm_holds_the_night_images_statistics(adapted):
    """F_d's first BatchNorm sees conv1 of the night frames, whatever the statistics: its running mean is their
    mean, its running variance the mean of the two batches' unbiased variances."""
    _, night, day_run, out = adapted
    day = load_predictor(day_run)
    first = next(m for m in day.encoder.modules() if isinstance(m, nn.BatchNorm2d))
    seen = []
    hook = first.register_forward_pre_hook(lambda module, inputs: seen.append(inputs[0].detach()))
    images = [night.load_image(i, size=day.input_size) for i in range(4)]
    with torch.no_grad():
        for start in (0, 2):
            day.encoder(images_to_batch(images[start:start + 2]))
    hook.remove()
    night_mean = torch.cat(seen).mean(dim=(0, 2, 3))
    night_var = torch.stack([batch.var(dim=(0, 2, 3), unbiased=True) for batch in seen]).mean(dim=0)
    ours = next(m for m in load_predictor(out).encoder.modules() if isinstance(m, nn.BatchNorm2d))
    torch.testing.assert_close(ours.running_mean, night_mean, rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(ours.running_var, night_var, rtol=1e-4, atol=1e-5)
    assert (first.running_mean - night_mean).abs().max() > 100 * (ours.running_mean - night_mean).abs().max()


def test_the_adapted_run_predicts_other_depth(adapted):
    _, night, day_run, out = adapted
    batch = images_to_batch([night.load_image(0, size=load_predictor(day_run).input_size)])
    day, ours = (load_predictor(run).predict_depth(batch) for run in (day_run, out))
    assert day.shape == ours.shape and not torch.allclose(day, ours)


def test_an_existing_out_is_replaced_only_with_overwrite(adapted, tmp_path):
    root, night, day_run, out = adapted
    argv = ["--day-model", day_run, "--traverse", night.path, "--frames", 2]
    with pytest.raises(UserError, match="already holds an AdaBN run .*pass --overwrite"):
        adabn.run(parse(adabn, *argv, "--out", out))
    before = (out / "run.json").read_text()
    adabn.run(parse(adabn, *argv, "--out", out, "--overwrite"))
    assert json.loads((out / "run.json").read_text())["adabn"]["frames"] == 2 != json.loads(before)["adabn"]["frames"]
    other = make_day_run(tmp_path / "other", DAY_PROFILES["tiny"])
    with pytest.raises(UserError, match="not empty and not an AdaBN run"):
        adabn.run(parse(adabn, *argv, "--out", other, "--overwrite"))
    with pytest.raises(UserError, match="is the --day-model folder"):
        adabn.run(parse(adabn, *argv, "--out", day_run, "--overwrite"))
    night_run = make_night_run(tmp_path / "adfa", day_run)
    with pytest.raises(UserError, match="holds a 'night-encoder' run; a 'day-depth' run"):
        adabn.run(parse(adabn, "--day-model", night_run, "--traverse", night.path, "--out", tmp_path / "x"))
    assert not (tmp_path / "x").exists()


def test_reestimate_batchnorm_averages_the_batches_and_restores_the_layers():
    torch.manual_seed(0)
    net = nn.Sequential(nn.Conv2d(3, 4, 3), nn.BatchNorm2d(4, momentum=0.3))
    net.eval()
    weights = {k: v.clone() for k, v in net.state_dict().items() if not k.startswith("1.running")}
    batches = [torch.rand(2, 3, 6, 6) + shift for shift in (0.0, 1.0, 2.0)]
    assert reestimate_batchnorm(net, iter(batches)) == 3
    with torch.no_grad():
        outputs = [net[0](b) for b in batches]
    expected = torch.stack([o.mean(dim=(0, 2, 3)) for o in outputs]).mean(dim=0)
    torch.testing.assert_close(net[1].running_mean, expected)
    assert net[1].momentum == 0.3 and not net.training
    assert all(torch.equal(net.state_dict()[k], v) for k, v in weights.items() if "num_batches" not in k)
    assert np.isclose(float(net[1].num_batches_tracked), 3)
