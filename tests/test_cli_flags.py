"""The commands' flags come from the settings they set: choices from the constants, defaults in --help from
the dataclasses, and one spelling of `--size` and `--learning-rate` everywhere."""

import argparse

import pytest

import adfa.commands
import vpr_night.commands
from adfa.commands import export_gt, make_town, train_day, train_night
from adfa.core.cli import HelpFormatter, build_parser
from adfa.data.ground_truth import GT_SOURCES
from adfa.data.images import CROPS
from adfa.data.laser import PIXEL_RULES
from adfa.data.poses import POSE_TABLES
from adfa.losses.adversarial import PATCH_REDUCTIONS
from adfa.nets.depth_decoder import ACTIVATIONS, DISPARITY_RANGES
from adfa.train_day.config import POSE_SOURCES, TrainDayConfig
from adfa.train_night.config import OBJECTIVES
from vpr_night.commands import index


def parser_of(module) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(formatter_class=HelpFormatter)
    module.configure(parser)
    return parser


def action(module, flag: str) -> argparse.Action:
    return next(a for a in parser_of(module)._actions if flag in a.option_strings)


@pytest.mark.parametrize(("module", "flag", "constant"), [
    (train_day, "--poses", POSE_SOURCES), (train_day, "--activation", ACTIVATIONS),
    (train_day, "--disparity", DISPARITY_RANGES), (train_day, "--crop", CROPS),
    (train_night, "--objective", OBJECTIVES), (train_night, "--patch-reduction", PATCH_REDUCTIONS),
    (export_gt, "--crop", CROPS), (export_gt, "--source", GT_SOURCES), (export_gt, "--poses", POSE_TABLES),
    (export_gt, "--pixel-rule", PIXEL_RULES),
])
def test_choices_are_the_constants(module, flag, constant):
    assert sorted(action(module, flag).choices) == sorted(constant)


@pytest.mark.parametrize(("module", "argv"), [
    (make_town, []), (train_day, ["--out", "r"]), (export_gt, []), (index, []),
])
def test_size_is_h_w_everywhere(module, argv):
    assert tuple(parser_of(module).parse_args([*argv, "--size", "128", "256"]).size) == (128, 256)
    with pytest.raises(SystemExit):
        parser_of(module).parse_args([*argv, "--size", "128x256"])


def test_learning_rate_is_one_attribute_in_both_trainers():
    day = parser_of(train_day).parse_args(["--out", "r", "--learning-rate", "3e-4"])
    night = parser_of(train_night).parse_args(["--day-model", "d", "--out", "r", "--learning-rate", "3e-4"])
    assert day.learning_rate == night.learning_rate == 3e-4


def test_help_shows_dataclass_defaults_and_no_empty_ones():
    assert f"default {TrainDayConfig.pose_unit_m:g}" in action(train_day, "--pose-unit").help
    assert f"default {TrainDayConfig.activation}" in action(train_day, "--activation").help
    for program, package in (("adfa", adfa.commands), ("vpr-night", vpr_night.commands)):
        subparsers = build_parser(program, program, package)._subparsers._group_actions[0]
        for name, sub in subparsers.choices.items():
            text = sub.format_help()
            assert "(default: None)" not in text and "(default: False)" not in text, f"{program} {name}"


def test_a_flag_prefix_is_not_read_as_a_longer_flag(capsys):
    parser = build_parser("vpr-night", "", vpr_night.commands)
    with pytest.raises(SystemExit):
        parser.parse_args(["query", "--index", "city"])  # query has --index-dir, index has --index
    assert "unrecognized arguments: --index city" in capsys.readouterr().err


def _commands_with(flag: str):
    """Every subcommand module of both CLIs (and the CycleGAN plugin) that takes `flag`."""
    import importlib
    import pkgutil

    from baselines.depth.commands import train_cyclegan

    modules = [importlib.import_module(f"{package.__name__}.{info.name}")
               for package in (adfa.commands, vpr_night.commands) for info in pkgutil.iter_modules(package.__path__)]
    return [m for m in [*modules, train_cyclegan] if hasattr(m, "configure")
            and any(flag in a.option_strings for a in parser_of(m)._actions)]


def test_profile_is_spelled_and_refused_one_way_everywhere(tmp_path, capsys):
    from adfa.cli import main as adfa_main
    from adfa.core.config import PROFILE_METAVAR
    from vpr_night.cli import main as vpr_main

    commands = [m for m in _commands_with("--profile") if m.__name__ != "vpr_night.commands.demo"]
    assert len(commands) >= 10
    assert all(action(m, "--profile").metavar == PROFILE_METAVAR for m in commands)
    out = str(tmp_path / "out")
    for main, argv in ((adfa_main, ["make-town"]), (adfa_main, ["train-day", "--out", out]),
                       (adfa_main, ["train-night", "--day-model", out, "--out", out]),
                       (adfa_main, ["export-gt", "--traverse", "day-test", "--out", out]),
                       (vpr_main, ["index", "--traverse", "day"]),
                       (vpr_main, ["train-baseline", "--method", "nv", "--out", out])):
        assert main([*argv, "--profile", "huge"]) == 2, argv   # refused before the command runs
        assert "unknown profile 'huge'; choose one of demo, paper, reference, tiny" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
