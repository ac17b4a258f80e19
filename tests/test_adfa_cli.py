"""`adfa train-night` end to end on tiny data: a day-depth run folder (untrained weights), two generated
traverses, the night-encoder run, and night depth G_d(F_n(I)) through `adfa.inference.predictor.load_predictor`."""

import hashlib

import pytest
import torch
from cli_fixtures import parse
from depth_fixtures import make_day_run, write_day_night

from adfa.commands import train_night
from adfa.core.errors import UserError
from adfa.core.paths import expand
from adfa.core.runs import RunDir
from adfa.inference.predictor import load_predictor
from adfa.train_day.config import PROFILES as DAY_PROFILES

pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def town(tmp_path_factory):
    root = tmp_path_factory.mktemp("town")
    day, night = write_day_night(root)
    return root, day, night, make_day_run(root / "day-run", DAY_PROFILES["tiny"])


def digest(path):
    return {p.relative_to(path): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(path.rglob("*"))
            if p.is_file()}


def test_train_night_command_and_night_predictor(town, capsys):
    root, day, night, day_run = town
    before = digest(day_run)
    out = root / "adfa"
    train_night.run(parse(train_night, "--day-model", day_run, "--day", day.path, "--night", night.path,
                          "--profile", "tiny", "--adapt-stages", "4,5", "--steps", 2, "--night-learning-rate", "2e-5",
                          "--learning-rate", "2e-4", "--betas", "0.5", "0.99", "--out", out))
    captured = capsys.readouterr()
    assert "both are resized to the day model's input size 64x64" in captured.err
    assert digest(day_run) == before  # the day run (F_d, G_d) is read, never written
    info = RunDir(out).info()
    assert info["kind"] == "night-encoder" and expand(info["inputs"]["day_model"], out).resolve() == day_run.resolve()
    assert info["config"]["adapt_stages"] == [4, 5] and info["preprocessing"]["size"] == [64, 64]
    assert info["preprocessing"] == RunDir(day_run).info()["preprocessing"]  # the day model's
    train = info["config"]
    assert (train["lr"], train["night_lr"], train["betas"]) == (2e-4, 2e-5, [0.5, 0.99])

    day_pred, night_pred = load_predictor(day_run), load_predictor(out)
    assert night_pred.decoder.state_dict().keys() == day_pred.decoder.state_dict().keys()
    assert all(torch.equal(v, day_pred.decoder.state_dict()[k]) for k, v in night_pred.decoder.state_dict().items())
    assert any(not torch.equal(v, day_pred.encoder.state_dict()[k])
               for k, v in night_pred.encoder.state_dict().items())
    images = torch.rand(2, 3, 64, 64) * 0.2
    d_night, d_day = night_pred.predict_depth(images), day_pred.predict_depth(images)
    assert d_night.shape == (2, 1, 64, 64) and torch.isfinite(d_night).all()
    assert not torch.allclose(d_night, d_day)

    with pytest.raises(UserError, match="already holds a run"):
        train_night.run(parse(train_night, "--day-model", day_run, "--day", day.path, "--night", night.path,
                              "--profile", "tiny", "--out", out))
    train_night.run(parse(train_night, "--day-model", day_run, "--day", day.path, "--night", night.path,
                          "--profile", "tiny", "--adapt-stages", "4,5", "--steps", 2, "--night-learning-rate", "2e-5",
                          "--learning-rate", "2e-4", "--betas", "0.5", "0.99", "--out", out, "--resume"))
    assert "already trained for 2 steps" in capsys.readouterr().out


def test_train_night_refuses_bad_input(town, tmp_path, capsys):
    root, day, night, day_run = town
    with pytest.raises(UserError, match="--adapt-stages '2,7'"):
        train_night.run(parse(train_night, "--day-model", day_run, "--night", night.path, "--day", day.path,
                              "--adapt-stages", "2,7", "--profile", "tiny", "--out", tmp_path / "x"))
    other = RunDir(tmp_path / "not-day")
    other.start("night-encoder", {}, {}, 0, False, preprocessing=None, profile="tiny")
    with pytest.raises(UserError, match="must be a 'day-depth' or 'monodepth2' run"):
        train_night.run(parse(train_night, "--day-model", other.path, "--night", night.path, "--day", day.path,
                              "--profile", "tiny", "--out", tmp_path / "y"))
    with pytest.raises(UserError, match="no such traverse folder"):
        train_night.run(parse(train_night, "--day-model", day_run, "--night", tmp_path / "nowhere", "--day",
                              day.path, "--profile", "tiny", "--out", tmp_path / "z"))
    for flag, value in (("--batch-size", "0"), ("--learning-rate", "0"), ("--night-learning-rate", "-1"),
                        ("--steps", "nan")):
        with pytest.raises(SystemExit) as exit_:
            parse(train_night, "--day-model", day_run, "--night", night.path, "--day", day.path, "--profile",
                  "tiny", flag, value, "--out", tmp_path / "u")
        assert exit_.value.code == 2 and f"argument {flag}: expected" in capsys.readouterr().err
    with pytest.raises(UserError, match=r"--betas must lie in \[0, 1\), got 0.5 1.0"):
        train_night.run(parse(train_night, "--day-model", day_run, "--night", night.path, "--day", day.path,
                              "--profile", "tiny", "--betas", "0.5", "1", "--out", tmp_path / "t"))
    assert not any((tmp_path / n).exists() for n in "uvt")
