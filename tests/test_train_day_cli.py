"""`adfa train-day` on a RobotCar-format traverse folder, and its errors."""

import torch
from data_fixtures import write_traverse

from adfa.cli import main
from adfa.core.runs import RunDir
from adfa.inference.predictor import load_predictor


def test_train_day_command_on_a_traverse_folder(tmp_path, capsys, one_thread):
    folder, stamps, _, _ = write_traverse(tmp_path / "day", n=8, size=(48, 64))
    out = tmp_path / "run"
    assert main(["train-day", "--traverse", str(folder), "--profile", "tiny", "--steps", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "train-day: 6 samples" in printed and "1 steps of 2 samples" in printed
    assert RunDir(out).info()["profile"] == "tiny" and RunDir(out).latest_checkpoint().name == "step-00000001.pt"
    assert load_predictor(out).predict_depth(torch.rand(1, 3, 48, 64)).shape == (1, 1, 48, 64)
    # the same command again refuses to overwrite; with --resume it finds the run complete
    assert main(["train-day", "--traverse", str(folder), "--profile", "tiny", "--steps", "1", "--out", str(out)]) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert main(["train-day", "--traverse", str(folder), "--profile", "tiny", "--steps", "1", "--out", str(out),
                 "--resume"]) == 0
    assert "already trained for 1 of 1 steps" in capsys.readouterr().err


def test_train_day_command_errors(tmp_path, capsys):
    assert main(["train-day", "--traverse", "no-such-traverse", "--profile", "tiny", "--out", str(tmp_path)]) == 2
    assert "no-such-traverse: no such traverse folder" in capsys.readouterr().err
    assert main(["train-day", "--profile", "huge", "--out", str(tmp_path)]) == 2
    assert "unknown profile 'huge'" in capsys.readouterr().err
    missing = tmp_path / "resnet18.pth"
    folder, _, _, _ = write_traverse(tmp_path / "day", n=4)
    assert main(["train-day", "--traverse", str(folder), "--profile", "tiny", "--pretrained", str(missing),
                 "--out", str(tmp_path / "run")]) == 2
    assert "resnet18.pth: weights file not found" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
