"""`vpr-night`: day-night visual place recognition (index, query, recall curve, demo)."""

from __future__ import annotations

import vpr_night.commands
from adfa.core.cli import build_parser, command_parser, run_cli


def main(argv: list[str] | None = None) -> int:
    parser = build_parser("vpr-night", __doc__.split(":", 1)[1].strip(), vpr_night.commands)
    return run_cli(parser, argv)


def parser_of(command: str):
    """The parser of `vpr-night command` alone: what the studies render a stage's command line with."""
    return command_parser("vpr-night", vpr_night.commands, command)


if __name__ == "__main__":
    raise SystemExit(main())
