"""The traverse resolver of both command lines: a folder, a night-town traverse name or an alias (day, night)
-> a traverse folder. Nothing is rendered here: a night town is made by `adfa make-town`, and a traverse of
a town not made yet is a UserError naming that command."""

from __future__ import annotations

from pathlib import Path

from adfa.cli_tools import UserError
from adfa.data.layout import timestamps_file
from adfa.paths import default_town_dir

# the place-recognition traverses by dataset: day references, night queries (the paper's RobotCar runs)
ALIASES = {
    "nighttown": {"day": "day-ref", "night": "night-query"},
    "robotcar": {"day": "2014-12-09-13-21-02", "night": "2014-12-10-18-10-50"},
}
DATASETS = tuple(ALIASES)


def resolve_traverse(name_or_path: str | Path, profile: str = "demo", data_root: str | Path | None = None,
                     dataset: str = "nighttown") -> Path:
    """The folder of a traverse: an existing folder as it is; else a name, `dataset`'s aliases (day, night)
    first, as a folder under `data_root` or, without one, a traverse of the night town of `profile` in
    `adfa.paths.default_town_dir(profile)`."""
    path = Path(name_or_path).expanduser()
    if path.is_dir():
        return path
    if dataset not in ALIASES:
        raise UserError(f"unknown dataset {dataset!r}; choose one of {', '.join(DATASETS)}")
    if dataset == "robotcar" and data_root is None:
        raise UserError("--dataset robotcar needs --data-root DIR (the folder holding the RobotCar traverses)")
    name = ALIASES[dataset].get(str(name_or_path), str(name_or_path))
    if data_root is not None:
        folder = Path(data_root) / name
        if not (folder / timestamps_file("stereo")).exists():
            raise UserError(f"traverse {str(name_or_path)!r}: {folder} is not a traverse folder "
                            f"(no {timestamps_file('stereo')})")
        return folder
    return town_traverse(name, profile)


def town_traverse(name: str, profile: str) -> Path:
    """The folder of night-town traverse `name` in the town of `profile`, which `adfa make-town` has made."""
    from adfa.town.profiles import DAY_TWIN_NAMES, TRAVERSE_NAMES

    if name not in TRAVERSE_NAMES + DAY_TWIN_NAMES:
        raise UserError(f"{name}: no such traverse folder, and not a night-town traverse "
                        f"({', '.join(TRAVERSE_NAMES + DAY_TWIN_NAMES)}, or {' / '.join(ALIASES['nighttown'])})")
    town = default_town_dir(profile)
    if not (town / name / timestamps_file("stereo")).exists():
        command = f"adfa make-town --profile {profile}" + (" --day-twins" if name in DAY_TWIN_NAMES else "")
        raise UserError(f"traverse {name}: the {profile} night town in {town} has no {name} yet; make it with "
                        f"`{command}` (minutes; $VPR_NIGHT_DATA chooses the data folder)")
    return town / name
