"""Command-line plumbing shared by `adfa` and `vpr-night`.

Each subcommand is a module in a `commands` package that defines:
    HELP: str                      one line for the command list
    configure(parser) -> None      adds its arguments
    run(args) -> int | None        does the work (None means success)
The module file name gives the command name, underscores becoming dashes. Other packages add commands
through the `<prog>.commands` entry-point group (name = module), so `adfa` never imports them itself.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from importlib.metadata import entry_points
from types import ModuleType


class UserError(Exception):
    """An error caused by the user's input; printed without a traceback."""


def _command_modules(prog: str, package: ModuleType) -> dict[str, str]:
    modules = {
        info.name.replace("_", "-"): f"{package.__name__}.{info.name}"
        for info in pkgutil.iter_modules(package.__path__)
        if not info.name.startswith("_")
    }
    modules.update({ep.name: ep.value for ep in entry_points(group=f"{prog}.commands")})
    return modules


def build_parser(prog: str, description: str, package: ModuleType) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=description)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, module_name in sorted(_command_modules(prog, package).items()):
        module = importlib.import_module(module_name)
        cmd = sub.add_parser(name, help=module.HELP, description=module.HELP,
                             formatter_class=argparse.ArgumentDefaultsHelpFormatter)
        module.configure(cmd)
        cmd.set_defaults(_run=module.run)
    return parser


def run_cli(parser: argparse.ArgumentParser, argv: list[str] | None = None) -> int:
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except UserError as err:
        print(f"{parser.prog} {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{parser.prog} {args.command}: interrupted; rerun the same command to resume", file=sys.stderr)
        return 130
