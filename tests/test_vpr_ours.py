"""`ours-c5` / `ours-c5-fn` / `md2-c5`: which encoder describes which domain, and where F_d comes from."""

import types

import pytest
import torch

from adfa.core.errors import UserError
from adfa.core.runs import RunDir
from adfa.nets.resnet import ResNetEncoder
from vpr_night.extractors import Context, load_extractor
from vpr_night.methods import method_conf

pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture()
def runs(tmp_path, monkeypatch):
    """A day-depth run (F_d) and a night-encoder run (F_n) trained from it, with different encoders."""
    encoders = {}
    for kind, seed in (("day-depth", 1), ("night-encoder", 2)):
        run = RunDir(tmp_path / kind)
        inputs = ({"day_model": str(tmp_path / "day-depth"), "day": str(tmp_path / "day-train"),
                   "night": str(tmp_path / "night-train")} if kind == "night-encoder"
                  else {"traverses": [str(tmp_path / "day-train")]})
        run.start(kind, inputs, {"batch_size": 8}, seed, False, preprocessing=None, profile="tiny")
        run.checkpoint_dir.mkdir()
        run.checkpoint_path(1).write_bytes(bytes([seed]) * 10)
        torch.manual_seed(seed)
        encoders[str(run.path)] = ResNetEncoder(18).eval()
    monkeypatch.setattr("adfa.inference.predictor.load_predictor",
                        lambda run_dir, device="cpu": types.SimpleNamespace(encoder=encoders[str(run_dir)]))
    return tmp_path


def test_each_method_routes_domains_to_its_encoders(runs):
    ctx = Context(night_model=runs / "night-encoder", size=(64, 64))   # F_d: the night run's day model
    images = torch.rand(2, 3, 64, 64)
    ours, fn, md2 = (load_extractor(method_conf(m), ctx) for m in ("ours-c5", "ours-c5-fn", "md2-c5"))
    assert ours(images, "day").shape == (2, 512 * 2 * 2)
    assert torch.allclose(ours(images, "day"), md2(images, "day"))      # F_d for day images
    assert torch.allclose(ours(images, "night"), fn(images, "night"))   # F_n for night images
    assert torch.allclose(fn(images, "day"), fn(images, "night"))       # F_n for both
    assert not torch.allclose(ours(images, "night"), md2(images, "night"))
    assert ours.weights == ("F_d trained here on day-train for 8 samples, "
                            "F_n trained here on day-train + night-train for 8 samples")
    assert md2.weights == "F_d trained here on day-train for 8 samples"
    assert ours.fingerprint()["ids"]["night"] != ours.fingerprint()["ids"]["day"]


def test_missing_runs_are_named(runs):
    with pytest.raises(UserError, match="ours-c5 needs F_n: pass --night-model"):
        load_extractor(method_conf("ours-c5"), Context())
    with pytest.raises(UserError, match="md2-c5 needs F_d: pass --day-model"):
        load_extractor(method_conf("md2-c5"), Context())
    (runs / "night-encoder" / "checkpoints" / "step-00000001.pt").unlink()
    with pytest.raises(UserError, match="night-encoder run has no checkpoint yet"):
        load_extractor(method_conf("ours-c5-fn"), Context(night_model=runs / "night-encoder"))
