"""Finding a traverse by folder or by night-town name, making the default town on first use."""

from __future__ import annotations

from pathlib import Path

from adfa.cli_tools import UserError
from adfa.data.layout import timestamps_file
from adfa.paths import default_town_dir


def resolve_traverse(name_or_path: str | Path, profile: str = "demo") -> Path:
    """The folder of a traverse: an existing folder as it is; a night-town traverse name
    (`adfa.town.TRAVERSE_NAMES`, or a day twin's) inside `adfa.paths.default_town_dir(profile)`, where the town
    (and the day twins, when one is asked for) is made first if it is not there yet."""
    path = Path(name_or_path).expanduser()
    if path.is_dir():
        return path
    from adfa.town import DAY_TWIN_NAMES, TRAVERSE_NAMES, make_town  # heavy: only when a town name is asked for

    name = str(name_or_path)
    if name not in TRAVERSE_NAMES + DAY_TWIN_NAMES:
        raise UserError(f"{name}: no such traverse folder, and not a night-town traverse "
                        f"({', '.join(TRAVERSE_NAMES + DAY_TWIN_NAMES)})")
    town = default_town_dir(profile)
    if not (town / name / timestamps_file("stereo")).exists():
        print(f"making the {profile} night town in {town} (first use)")
        make_town(town, profile=profile, day_twins=name in DAY_TWIN_NAMES, wait=True)  # another may be making it
    return town / name
