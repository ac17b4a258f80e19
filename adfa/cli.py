"""`adfa`: the depth side of the toolkit (night town, training, prediction, evaluation)."""

from __future__ import annotations

import adfa.commands
from adfa.core.cli import build_parser, command_parser, run_cli


def main(argv: list[str] | None = None) -> int:
    parser = build_parser("adfa", __doc__.split(":", 1)[1].strip(), adfa.commands)
    return run_cli(parser, argv)


def parser_of(command: str):
    """The parser of `adfa command` alone: what the studies render a stage's command line with."""
    return command_parser("adfa", adfa.commands, command)


if __name__ == "__main__":
    raise SystemExit(main())
