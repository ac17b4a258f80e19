"""Named configuration profiles: `tiny` (tests, seconds), `demo` (a 2-core CPU, minutes), `reference` (a 2-core
CPU, hours: trained until the networks learn), `paper` (a GPU).

Each stage defines one frozen dataclass whose `validate()` returns it or raises a UserError naming the first
setting that does not fit (the `require_*` helpers below), and one table of profiles made by `profile_table`,
which holds every name of PROFILE_NAMES and validates each entry. `vpr_night.studies.profiles` composes the tables of
one name and checks that they fit together. `select_profile` picks a profile with a clear error, `override`
applies command-line values and validates the result, `config_to_dict`/`config_from_dict` round-trip JSON.
A field declared with `metadata=RECORDED_WHEN_SET` (one added after runs were recorded) is left out of the dict
while it holds its default, so the runs recorded before it still resume.
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any, TypeVar

from adfa.core.errors import UserError

PROFILE_NAMES = ("tiny", "demo", "reference", "paper")

C = TypeVar("C")
RECORDED_WHEN_SET = {"recorded": "when set"}


PROFILE_METAVAR = "{" + ",".join(PROFILE_NAMES) + "}"


def check_profile(name: str) -> str:
    """`name` if it is a profile, else a UserError listing them (`adfa.core.cli.run_cli` checks every
    command's --profile with it before the command runs)."""
    if name not in PROFILE_NAMES:
        raise UserError(f"unknown profile {name!r}; choose one of {', '.join(sorted(PROFILE_NAMES))}")
    return name


def add_profile_flag(parser: argparse.ArgumentParser, help: str, default: str | None = "demo") -> None:
    """`--profile NAME`: spelled the same way by every command, and refused by `check_profile` when unknown."""
    parser.add_argument("--profile", default=default, metavar=PROFILE_METAVAR, help=help)


def profile_table(**profiles: C) -> dict[str, C]:
    """A stage's profiles, in PROFILE_NAMES order: every name once, each validated."""
    if set(profiles) != set(PROFILE_NAMES):
        missing, extra = set(PROFILE_NAMES) - set(profiles), set(profiles) - set(PROFILE_NAMES)
        raise ValueError(f"profile table: missing {sorted(missing)}, unknown {sorted(extra)}")
    return {name: profiles[name].validate() for name in PROFILE_NAMES}


def require_choice(name: str, value: Any, allowed) -> None:
    if value not in allowed:
        raise UserError(f"{name} {value!r}: choose one of {', '.join(map(str, allowed))}")


def require_at_least(config: Any, minimum: float, *names: str) -> None:
    """Each named setting of `config` is at least `minimum` (None, where a setting allows it, passes)."""
    for name in names:
        value = getattr(config, name)
        if value is not None and value < minimum:
            raise UserError(f"{name} must be at least {minimum:g}, got {value}")


def require_positive(config: Any, *names: str) -> None:
    for name in names:
        value = getattr(config, name)
        if value is not None and not value > 0:
            raise UserError(f"{name} must be positive, got {value}")


def require_size(name: str, size, multiple: int = 32, minimum: int = 32) -> None:
    """(H, W) with both sides multiples of `multiple` and at least `minimum`."""
    h, w = size
    if h % multiple or w % multiple or min(h, w) < minimum:
        raise UserError(f"{name} {h}x{w}: height and width must be multiples of {multiple}, at least {minimum}")


def require_betas(betas, name: str = "betas") -> None:
    """Adam's two betas, each in [0, 1); `name` is what the message calls them (a setting, or a flag)."""
    if len(betas) != 2 or not all(0 <= b < 1 for b in betas):
        raise UserError(f"{name} must lie in [0, 1), got {' '.join(map(str, betas))}")


def select_profile(profiles: dict[str, C], name: str) -> C:
    """The profile called `name`, or a UserError listing the known ones."""
    if name not in profiles:
        raise UserError(f"unknown profile {name!r}; choose one of {', '.join(sorted(profiles))}")
    return profiles[name]


def override(config: C, **values: Any) -> C:
    """A validated copy of `config` with the given fields replaced; None values leave a field as it is."""
    fields = {f.name for f in dataclasses.fields(config)}
    unknown = set(values) - fields
    if unknown:
        raise UserError(f"{type(config).__name__} has no setting {', '.join(sorted(unknown))}")
    return dataclasses.replace(config, **{k: v for k, v in values.items() if v is not None}).validate()


def by_profile(profiles: dict[str, Any], field: str) -> str:
    """A setting's value in each profile, for a flag's help: "tiny 4, demo 300, ..."."""
    return ", ".join(f"{name} {getattr(config, field)}" for name, config in profiles.items())


def config_to_dict(config: Any) -> dict[str, Any]:
    """The dataclass `config` as a dict, less its RECORDED_WHEN_SET fields that hold their defaults."""
    omitted = {f.name for f in dataclasses.fields(config)
               if f.metadata == RECORDED_WHEN_SET and getattr(config, f.name) == f.default}
    return {k: v for k, v in dataclasses.asdict(config).items() if k not in omitted}


def config_from_dict(cls: type[C], data: dict[str, Any]) -> C:
    """Rebuild a config saved by `config_to_dict`; lists become tuples, as the dataclasses declare."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(data) - set(fields)
    if unknown:
        raise UserError(f"saved {cls.__name__} has settings this version does not know: {sorted(unknown)}")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})
