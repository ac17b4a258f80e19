"""Both command lines name traverses through `adfa.data.resolve`: the same names and aliases, a town that is
not made yet refused with the `adfa make-town` command that makes it (nothing rendered on the way), and the
same --camera-models flag on every command that reads traverses."""

import argparse

import pytest

import adfa.town
import adfa.town.writer
from adfa.cli import main as adfa_main
from adfa.cli_tools import UserError
from adfa.commands import eval_depth, export_gt, predict, train_day, train_night
from adfa.data.resolve import resolve_traverse
from baselines.commands import train_cyclegan
from vpr_night.cli import main as vpr_main
from vpr_night.commands import export_vpr_folder, index, query, train_baseline


@pytest.fixture
def no_town(tmp_path, monkeypatch):
    """An empty data folder, and a make_town that fails the test if anything renders."""
    monkeypatch.setenv("VPR_NIGHT_DATA", str(tmp_path / "data"))

    def render(*args, **kwargs):
        raise AssertionError("a reader rendered a town")

    monkeypatch.setattr(adfa.town.writer, "make_town", render)
    monkeypatch.setattr(adfa.town, "make_town", render)
    return tmp_path / "data" / "town-tiny"


def test_a_missing_town_names_the_command_that_makes_it(no_town):
    with pytest.raises(UserError, match=r"has no night-test yet; make it with `adfa make-town --profile tiny`"):
        resolve_traverse("night-test", profile="tiny")
    with pytest.raises(UserError, match=r"`adfa make-town --profile tiny --day-twins`"):
        resolve_traverse("night-test-by-day", profile="tiny")
    with pytest.raises(UserError, match=r"has no day-ref yet; make it with `adfa make-town --profile tiny`"):
        resolve_traverse("day", profile="tiny")


@pytest.mark.parametrize(("main", "argv"), [
    (adfa_main, ["export-gt", "--traverse", "night", "--profile", "tiny"]),
    (adfa_main, ["train-day", "--traverse", "day-train", "--profile", "tiny", "--out", "{tmp}/run"]),
    (vpr_main, ["index", "--traverse", "day", "--profile", "tiny", "--workdir", "{tmp}/vpr"]),
    (vpr_main, ["export-vpr-folder", "--traverse", "night-query", "--profile", "tiny", "--as", "queries",
                "--out", "{tmp}/q"]),
])
def test_both_command_lines_refuse_a_missing_town_alike(no_town, tmp_path, capsys, main, argv):
    assert main([a.format(tmp=tmp_path) for a in argv]) == 2
    err = capsys.readouterr().err
    assert "make it with `adfa make-town --profile tiny`" in err and "Traceback" not in err


@pytest.mark.parametrize("module", [train_day, train_night, train_cyclegan, eval_depth, predict, export_gt, index,
                                    query, export_vpr_folder, train_baseline])
def test_every_traverse_reader_takes_camera_models(module):
    parser = argparse.ArgumentParser()
    module.configure(parser)
    flag = next(a for a in parser._actions if "--camera-models" in a.option_strings)
    assert "$VPR_NIGHT_CAMERA_MODELS" in flag.help
