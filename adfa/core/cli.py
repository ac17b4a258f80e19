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
import functools
import importlib
import math
import pkgutil
import sys
from collections.abc import Callable, Mapping
from importlib.metadata import entry_points
from types import ModuleType
from typing import Any

from adfa.core.errors import UserError, os_error_text


def number(parse: type, low: float | None = None, high: float | None = None, *, low_open: bool = False,
           why: str = "") -> Callable[[str], int | float]:
    """An argparse `type` parsing a finite `parse` (int or float) within [low, high] (or (low, high] with
    `low_open`); out of range, argparse names the flag and the range (and `why`, for limits that guard memory)
    and exits with status 2."""
    kind = "an integer" if parse is int else "a number"
    if low is not None:
        kind += f" {'>' if low_open else '>='} {low:g}"
    if high is not None:
        kind += f"{' and' if low is not None else ''} <= {high:g}"

    def convert(text: str) -> int | float:
        try:
            value = parse(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {kind}, got {text!r}") from None
        if not math.isfinite(value) or (low is not None and (value < low or (low_open and value == low))) or (
                high is not None and value > high):
            raise argparse.ArgumentTypeError(f"expected {kind}, got {text!r}{f' ({why})' if why else ''}")
        return value

    convert.__name__ = kind  # argparse shows it in "invalid <name> value"
    return convert


positive_int = number(int, 1)
nonnegative_int = number(int, 0)
positive_float = number(float, 0, low_open=True)
nonnegative_float = number(float, 0)
finite_float = number(float)


def add_size_flag(parser: argparse.ArgumentParser, help: str, default: tuple[int, int] | None = None) -> None:
    """`--size H W`: an image size, spelled and parsed the same way by every command."""
    parser.add_argument("--size", type=positive_int, nargs=2, metavar=("H", "W"), default=default, help=help)


def add_run_flags(parser: argparse.ArgumentParser, run: str, resume: str = "continue the run in --out",
                  device: str = "cpu or cuda", out_type: Callable | None = None) -> None:
    """The flags every trainer shares (`adfa.core.runs.RunDir`): --seed, --out (the `run` folder to write), --resume,
    --device and the switches of the stopping and selection rule (adfa.training.stopping)."""
    parser.add_argument("--seed", type=nonnegative_int, default=0)
    parser.add_argument("--out", required=True, metavar="RUN", type=out_type, help=f"the {run} folder to write")
    parser.add_argument("--resume", action="store_true", help=resume)
    parser.add_argument("--device", default="cpu", help=device)
    parser.add_argument("--stop-at-plateau", action="store_true", default=None,
                        help="stop once the validation score gained < 1%% over the last quarter of the samples "
                             "and the last 3 validations, from half the steps on")
    parser.add_argument("--select-best", action="store_true", default=None,
                        help="keep and load the checkpoint of the best validation score, not the newest")


def stopping_overrides(args: argparse.Namespace) -> dict[str, bool | None]:
    """The rule's switches as config overrides (None: the profile's)."""
    return {"stop_at_plateau": args.stop_at_plateau, "select_best": args.select_best}


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows each flag's default, except None and False: such a flag's help says what happens without it."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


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
        # no prefix matching: `query --index city` must not be read as `--index-dir city`
        cmd = sub.add_parser(name, help=module.HELP, description=module.HELP,
                             formatter_class=HelpFormatter, allow_abbrev=False)
        module.configure(cmd)
        cmd.set_defaults(_run=module.run)
    return parser


@functools.cache
def command_parser(prog: str, package: ModuleType, name: str) -> argparse.ArgumentParser:
    """The parser of the one command `prog name`, configured as `build_parser` configures it."""
    modules = _command_modules(prog, package)
    if name not in modules:
        raise UserError(f"{prog} has no command {name!r}")
    module = importlib.import_module(modules[name])
    parser = argparse.ArgumentParser(prog=f"{prog} {name}", allow_abbrev=False)
    module.configure(parser)
    return parser


def render_argv(parser: argparse.ArgumentParser, options: Mapping[str, Any]) -> tuple[str, ...]:
    """The command line that gives `parser` the `options` (argparse dests, in the order given): each flag is
    spelled as its command's `configure` spells it; None and False (the flags' defaults) are left out."""
    actions = {action.dest: action for action in parser._actions if action.option_strings}
    argv: list[str] = []
    for dest, value in options.items():
        if dest not in actions:
            raise ValueError(f"{parser.prog}: no flag sets {dest!r}")
        action = actions[dest]
        flag = next((s for s in action.option_strings if s.startswith("--")), action.option_strings[0])
        if value is None or value is False:
            continue
        if action.nargs == 0:
            argv.append(flag)
        elif isinstance(action, argparse._AppendAction):
            argv += [f"{flag}={item}" for item in value]
        elif isinstance(value, (list, tuple)):
            argv += [flag, *map(str, value)]
        else:
            argv += [flag, str(value)]
    return tuple(argv)


def run_cli(parser: argparse.ArgumentParser, argv: list[str] | None = None) -> int:
    args = parser.parse_args(argv)
    try:
        if getattr(args, "profile", None) is not None:
            from adfa.core.config import check_profile

            check_profile(args.profile)
        return int(args._run(args) or 0)
    except UserError as err:
        print(f"{parser.prog} {args.command}: error: {err}", file=sys.stderr)
        return 2
    except OSError as err:  # a file the system refused to read or write
        print(f"{parser.prog} {args.command}: error: {os_error_text(err)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{parser.prog} {args.command}: interrupted; rerun the same command to resume", file=sys.stderr)
        return 130
