"""Every `adfa` and `vpr-night` command line the README shows parses with the real argument parsers, so a
flag that does not exist, or a value a flag does not take, fails here; the short examples (those at the tiny
profile) also run."""

import re
import shlex
from pathlib import Path

import pytest

import adfa.commands
import vpr_night.commands
from adfa.core.cli import build_parser, run_cli

README = Path(__file__).resolve().parent.parent / "README.md"
PROGRAMS = {"adfa": adfa.commands, "vpr-night": vpr_night.commands}


def readme_commands() -> list[str]:
    """The command lines of the README's code blocks: continuations joined, comments dropped."""
    blocks = re.findall(r"^```\n(.*?)^```", README.read_text(), flags=re.S | re.M)
    lines = []
    for block in blocks:
        for line in block.replace("\\\n", " ").splitlines():
            words = shlex.split(line, comments=True)
            if words and words[0] in PROGRAMS:
                lines.append(line)
    return lines


def test_the_readme_shows_commands_of_both_programs():
    programs = {shlex.split(line, comments=True)[0] for line in readme_commands()}
    assert programs == set(PROGRAMS) and len(readme_commands()) > 30


@pytest.mark.parametrize("line", readme_commands())
def test_readme_command_parses(line, capsys):
    program, *argv = shlex.split(line, comments=True)
    parser = build_parser(program, program, PROGRAMS[program])
    try:
        parser.parse_args(argv)
    except SystemExit:
        pytest.fail(f"README line does not parse: {line}\n{capsys.readouterr().err}")


def test_a_flag_that_does_not_exist_fails(capsys):
    parser = build_parser("vpr-night", "vpr-night", vpr_night.commands)
    with pytest.raises(SystemExit):
        parser.parse_args(shlex.split("query --traverse night --weights nv=a.pth obj-c5=b.pth"))


def tiny_blocks() -> list[list[str]]:
    """The README's code blocks that run at the tiny profile: every command line of the block, in order."""
    blocks = re.findall(r"^```\n(.*?)^```", README.read_text(), flags=re.S | re.M)
    found = []
    for block in blocks:
        lines = [line for line in block.replace("\\\n", " ").splitlines()
                 if shlex.split(line, comments=True) and shlex.split(line, comments=True)[0] in PROGRAMS]
        if lines and any("--profile tiny" in line for line in lines):
            found.append(lines)
    return found


def test_the_tiny_scale_examples_run(tiny_town, tmp_path, monkeypatch):
    """The short examples (the tiny profile's) run as shown, in a fresh folder, on the tiny town."""
    data = tmp_path / "data"
    data.mkdir()
    (data / "town-tiny").symlink_to(tiny_town)
    monkeypatch.setenv("VPR_NIGHT_DATA", str(data))
    monkeypatch.chdir(tmp_path)
    blocks = tiny_blocks()
    assert blocks, "the README shows no example at the tiny profile"
    for lines in blocks:
        for line in lines:
            program, *argv = shlex.split(line, comments=True)
            parser = build_parser(program, program, PROGRAMS[program])
            assert run_cli(parser, argv) == 0, f"README line failed: {line}"
    assert (tmp_path / "results" / "recall_curve.json").exists()


def test_the_headline_tables_are_those_of_reference_json():
    """The README's reference-results block is exactly what `vpr-night reference-results --readme` makes from
    docs/results/reference.json, so no headline number is typed by hand."""
    import json

    from vpr_night.studies.reference_results import readme_block, replace_readme_block

    result = json.loads((README.parent / "docs" / "results" / "reference.json").read_text())
    text = README.read_text()
    assert replace_readme_block(text, readme_block(result)) == text
