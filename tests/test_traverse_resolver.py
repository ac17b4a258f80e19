"""Both command lines name traverses through `adfa.data.resolve`: the same names and aliases, a town that is
not made yet refused with the `adfa make-town` command that makes it (nothing rendered on the way), and the
same --camera-models flag on every command that reads traverses."""

import argparse

import pytest

import adfa.town
import adfa.town.writer
from adfa.cli import main as adfa_main
from adfa.commands import eval_depth, export_gt, predict, train_day, train_night
from adfa.core.errors import UserError
from adfa.data.resolve import resolve_traverse
from baselines.depth.commands import train_cyclegan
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


@pytest.mark.parametrize("name", ["day-val", "night-val", "day-val-ref", "night-val-query", "night-val-by-day",
                                  "night-val-query-by-day"])
def test_the_val_traverses_are_town_traverses(no_town, name):
    """Issue 23's validation traverses resolve like the others: in the town of the profile, and a town that lacks
    one names the command that makes it (the day twins with --day-twins)."""
    twins = " --day-twins" if name.endswith("-by-day") else ""
    with pytest.raises(UserError, match=rf"has no {name} yet; make it with `adfa make-town --profile tiny{twins}`"):
        resolve_traverse(name, profile="tiny")
    folder = no_town / name
    folder.mkdir(parents=True)
    (folder / "stereo.timestamps").write_text("1 0\n")
    assert resolve_traverse(name, profile="tiny") == folder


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


@pytest.mark.parametrize("name", ["day", "night-test", "day-ref", "night-test-by-day"])
def test_a_traverse_name_that_is_also_a_folder_here_is_ambiguous(no_town, tmp_path, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    (tmp_path / name).mkdir()
    town_name = {"day": "day-ref"}.get(name, name)
    with pytest.raises(UserError, match=rf"traverse '{name}' is ambiguous: it names the traverse "
                                        rf"{no_town / town_name} and the folder {tmp_path / name} of the working "
                                        rf"directory; write \./{name} for the folder"):
        resolve_traverse(name, profile="tiny")
    assert resolve_traverse(f"./{name}", profile="tiny").resolve() == tmp_path / name   # a path is a folder
    assert resolve_traverse(str(tmp_path / name), profile="tiny") == tmp_path / name


def test_bare_names_with_a_data_root_and_other_folders(no_town, tmp_path, monkeypatch, capsys):
    root = tmp_path / "robotcar"
    (root / "2014-12-09-13-21-02").mkdir(parents=True)
    (root / "2014-12-09-13-21-02" / "stereo.timestamps").write_text("1 0\n")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "day").mkdir()
    (tmp_path / "mine").mkdir()
    with pytest.raises(UserError, match=r"traverse 'day' is ambiguous: it names the traverse .*robotcar/2014-12-09"):
        resolve_traverse("day", data_root=root, dataset="robotcar")
    with pytest.raises(UserError, match=r"traverse 'day' is ambiguous: it names the traverse robotcar's"):
        resolve_traverse("day", dataset="robotcar")
    assert resolve_traverse("mine", profile="tiny").resolve() == tmp_path / "mine"   # no such traverse: the folder
    assert resolve_traverse("2014-12-09-13-21-02", data_root=root) == root / "2014-12-09-13-21-02"
    monkeypatch.chdir(root)                                                # the same folder both ways: no doubt
    assert resolve_traverse("2014-12-09-13-21-02", data_root=root) == root / "2014-12-09-13-21-02"
    monkeypatch.chdir(tmp_path)
    (tmp_path / "night").mkdir()
    assert vpr_main(["index", "--traverse", "night", "--profile", "tiny", "--workdir", "w"]) == 2
    err = capsys.readouterr().err
    assert "traverse 'night' is ambiguous" in err and "night-query" in err and "Traceback" not in err
