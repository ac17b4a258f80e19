"""The traverse resolver of both command lines: a folder, a night-town traverse name or an alias (day, night)
-> a traverse folder. Nothing is rendered here: a night town is made by `adfa make-town`, and a traverse of
a town not made yet is a UserError naming that command."""

from __future__ import annotations

from pathlib import Path

from adfa.core.errors import UserError
from adfa.core.paths import default_town_dir
from adfa.data.layout import DAY_TWIN_NAMES, TOWN_TRAVERSES, timestamps_file

# the place-recognition traverses by dataset: day references, night queries (the paper's RobotCar runs)
ALIASES = {
    "nighttown": {"day": "day-ref", "night": "night-query"},
    "robotcar": {"day": "2014-12-09-13-21-02", "night": "2014-12-10-18-10-50"},
}
DATASETS = tuple(ALIASES)


def resolve_traverse(name_or_path: str | Path, profile: str = "demo", data_root: str | Path | None = None,
                     dataset: str = "nighttown") -> Path:
    """The folder of a traverse. A path (it holds a "/", or starts with "~") is a folder, used as it is. A bare
    name is a traverse name where it is one: `dataset`'s aliases (day, night), a folder under `data_root` or,
    without one, a traverse of the night town of `profile` in `adfa.core.paths.default_town_dir(profile)`; else a
    folder of that name in the working directory. A bare traverse name that is also another folder in the
    working directory is ambiguous: a UserError names both (write ./NAME for the folder)."""
    text = str(name_or_path)
    path = Path(text).expanduser()
    bare = "/" not in text and not text.startswith("~") and text not in (".", "..")
    if not bare and path.is_dir():
        return path
    if dataset not in ALIASES:
        if path.is_dir():
            return path
        raise UserError(f"unknown dataset {dataset!r}; choose one of {', '.join(DATASETS)}")
    name = ALIASES[dataset].get(text, text)
    traverse = _named_traverse(name, profile, data_root, dataset) if bare else None
    if path.is_dir():
        if traverse is None and text not in ALIASES[dataset]:
            return path
        if traverse is None or traverse.resolve() != path.resolve():
            named = traverse or f"{dataset}'s {name}"
            raise UserError(f"traverse {text!r} is ambiguous: it names the traverse {named} and the folder "
                            f"{path.resolve()} of the working directory; write ./{text} for the folder (or run "
                            "elsewhere)")
    if dataset == "robotcar" and data_root is None:
        raise UserError("--dataset robotcar needs --data-root DIR (the folder holding the RobotCar traverses)")
    if data_root is not None:
        folder = Path(data_root) / name
        if not (folder / timestamps_file("stereo")).exists():
            raise UserError(f"traverse {text!r}: {folder} is not a traverse folder "
                            f"(no {timestamps_file('stereo')})")
        return folder
    return town_traverse(name, profile)


def _named_traverse(name: str, profile: str, data_root: str | Path | None, dataset: str) -> Path | None:
    """The folder `name` (an alias already replaced) names as a traverse, None where it names none: a folder
    under `data_root`, or the night town's traverse of that name (made or not)."""

    if data_root is not None:
        folder = Path(data_root) / name
        return folder if (folder / timestamps_file("stereo")).exists() else None
    if dataset == "nighttown" and name in TOWN_TRAVERSES + DAY_TWIN_NAMES:
        return default_town_dir(profile) / name
    return None


def town_traverse(name: str, profile: str) -> Path:
    """The folder of night-town traverse `name` in the town of `profile`, which `adfa make-town` has made."""

    if name not in TOWN_TRAVERSES + DAY_TWIN_NAMES:
        raise UserError(f"{name}: no such traverse folder, and not a night-town traverse "
                        f"({', '.join(TOWN_TRAVERSES + DAY_TWIN_NAMES)}, or {' / '.join(ALIASES['nighttown'])})")
    town = default_town_dir(profile)
    if not (town / name / timestamps_file("stereo")).exists():
        command = f"adfa make-town --profile {profile}" + (" --day-twins" if name in DAY_TWIN_NAMES else "")
        raise UserError(f"traverse {name}: the {profile} night town in {town} has no {name} yet; make it with "
                        f"`{command}` (minutes; $VPR_NIGHT_DATA chooses the data folder)")
    return town / name
