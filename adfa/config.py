"""Named configuration profiles: `tiny` (tests, seconds), `demo` (a 2-core CPU, minutes), `reference` (a 2-core
CPU, hours: trained until the networks learn), `paper` (a GPU).

Each concern defines a frozen dataclass and a dict of profiles; `select_profile` picks one with a clear
error, `override` applies command-line values, `config_to_dict`/`config_from_dict` round-trip JSON.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

from adfa.cli_tools import UserError

PROFILE_NAMES = ("tiny", "demo", "reference", "paper")

C = TypeVar("C")


def select_profile(profiles: dict[str, C], name: str) -> C:
    """The profile called `name`, or a UserError listing the known ones."""
    if name not in profiles:
        raise UserError(f"unknown profile {name!r}; choose one of {', '.join(sorted(profiles))}")
    return profiles[name]


def override(config: C, **values: Any) -> C:
    """A copy of `config` with the given fields replaced; None values leave a field as it is."""
    fields = {f.name for f in dataclasses.fields(config)}
    unknown = set(values) - fields
    if unknown:
        raise UserError(f"{type(config).__name__} has no setting {', '.join(sorted(unknown))}")
    return dataclasses.replace(config, **{k: v for k, v in values.items() if v is not None})


def by_profile(profiles: dict[str, Any], field: str) -> str:
    """A setting's value in each profile, for a flag's help: "tiny 4, demo 300, ..."."""
    return ", ".join(f"{name} {getattr(config, field)}" for name, config in profiles.items())


def config_to_dict(config: Any) -> dict[str, Any]:
    return dataclasses.asdict(config)


def config_from_dict(cls: type[C], data: dict[str, Any]) -> C:
    """Rebuild a config saved by `config_to_dict`; lists become tuples, as the dataclasses declare."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(data) - set(fields)
    if unknown:
        raise UserError(f"saved {cls.__name__} has settings this version does not know: {sorted(unknown)}")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})
