"""Fault suite, messages: a suggested flag is one the command that prints it accepts."""

import ast
import re
from pathlib import Path

import pytest
from kill_fixtures import hold_lock

import adfa.commands
import vpr_night.commands
from adfa.core.cli import build_parser
from adfa.core.errors import UserError
from adfa.core.locks import acquire
from adfa.core.runs import RunDir

ROOT = Path(__file__).resolve().parents[1]
SUGGESTION = re.compile(r"\b(?:pass|use)\s+`?(--[a-z][a-z0-9-]*)")


def flags_by_module() -> dict[str, set[str]]:
    """{command module: the flags its command accepts}, for both programs."""
    flags = {}
    for prog, package in (("adfa", adfa.commands), ("vpr-night", vpr_night.commands)):
        sub = next(a for a in build_parser(prog, "", package)._actions if a.dest == "command")
        for command in sub.choices.values():
            flags[command.get_default("_run").__module__] = {o for a in command._actions for o in a.option_strings}
    return flags


def suggestions():
    """(module, flag) of every "pass --X" / "use --X" in a string of the packages' code."""
    for package in ("adfa", "vpr_night", "baselines"):
        for path in sorted((ROOT / package).rglob("*.py")):
            module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Constant) and isinstance(node.value, str):
                    yield from ((module, flag) for flag in SUGGESTION.findall(node.value))


def test_every_suggested_flag_exists_where_it_is_suggested():
    flags = flags_by_module()
    every = set().union(*flags.values())
    found = list(suggestions())
    assert ("adfa.core.runs", "--resume") in found and ("adfa.api", "--skip-bad") in found
    # a command's own message names its own flag; a shared module's names one that some command has (the
    # shared ones that depend on the command take None for "no such flag": Problems, acquire, RunDir.start)
    wrong = [(module, flag) for module, flag in found if flag not in flags.get(module, every)]
    assert wrong == []


def test_a_run_is_continued_only_by_commands_with_resume(tmp_path):
    run = RunDir(tmp_path / "run")
    run.start("monodepth2", {}, {}, 0, None, preprocessing=None, profile="paper")
    run.save(0, {"day_encoder": {}}, keep=1)
    with pytest.raises(UserError, match="already holds a run; choose another --out$"):
        RunDir(tmp_path / "run").start("monodepth2", {}, {}, 0, None, preprocessing=None, profile="paper")
    with pytest.raises(UserError, match="pass --resume"):  # a trainer has the flag
        RunDir(tmp_path / "run").start("monodepth2", {}, {}, 0, False, preprocessing=None, profile="paper")


def test_a_locked_output_suggests_wait_only_to_commands_that_have_it(tmp_path):
    proc = hold_lock(tmp_path / "out")
    try:
        with pytest.raises(UserError, match=r"wait for it to finish \(or pass --wait\), or choose another output"):
            acquire(tmp_path / "out", wait=False)
        with pytest.raises(UserError, match=r"in use by another process, pid \d+ .*; wait for it to finish, or"):
            RunDir(tmp_path / "out").start("day-depth", {}, {}, 0, True, preprocessing=None, profile="tiny")
    finally:
        proc.kill()
        proc.wait()
