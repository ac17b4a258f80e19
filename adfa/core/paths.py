"""Where the toolkit keeps its data: `$VPR_NIGHT_DATA`, else a per-user cache folder; RobotCar camera models
from `$VPR_NIGHT_CAMERA_MODELS`."""

from __future__ import annotations

import os
from pathlib import Path


def data_root() -> Path:
    """The toolkit's data folder; the embedded night town lives in `<root>/town-<profile>`."""
    env = os.environ.get("VPR_NIGHT_DATA")
    if env:
        return Path(env).expanduser()
    cache = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(cache) / "vpr-night"


def default_town_dir(profile: str) -> Path:
    return data_root() / f"town-{profile}"


def camera_models_dir() -> Path | None:
    """The RobotCar SDK `models/` folder every traverse reader undistorts with, from
    `$VPR_NIGHT_CAMERA_MODELS` (None: images are used as stored, with the traverse's or the published K)."""
    env = os.environ.get("VPR_NIGHT_CAMERA_MODELS")
    return Path(env).expanduser() if env else None


DATA_VARIABLE = "$VPR_NIGHT_DATA"


def portable(path: str | Path, base: str | Path) -> str:
    """`path` as a record names it, without this machine's folders: relative to `base` (a run folder, an output
    folder) where it lies beside it (inside `base`'s parent), else `$VPR_NIGHT_DATA/...` where it lies in the
    data root, else relative to `base`. `expand` reads it back."""
    target, here = Path(path).resolve(), Path(base).resolve()
    root = data_root().resolve()
    if not target.is_relative_to(here.parent) and target.is_relative_to(root):
        return f"{DATA_VARIABLE}/{target.relative_to(root).as_posix()}"
    return Path(os.path.relpath(target, here)).as_posix()


def portable_record(record: dict, base: str | Path) -> dict:
    """`record` with every absolute path among its values (alone or in a list) in `portable`'s form from `base`,
    so that no file written names this machine's folders; other values (relative paths too) as they are."""
    def one(value):
        if isinstance(value, list):
            return [one(v) for v in value]
        return portable(value, base) if isinstance(value, str) and Path(value).is_absolute() else value
    return {key: one(value) for key, value in record.items()}


def expand_fields(record: dict, base: str | Path, keys) -> dict:
    """`record` with its path fields `keys` (those present) read back by `expand` from `base`, as text."""
    return {**record, **{key: str(expand(record[key], base).absolute()) for key in keys
                         if isinstance(record.get(key), str)}}


def expand(recorded: str | Path, base: str | Path) -> Path:
    """The path a record names (`portable`'s form, or an absolute path of earlier versions), read from `base`."""
    text = str(recorded)
    if text.startswith(f"{DATA_VARIABLE}/"):
        return data_root() / text.removeprefix(f"{DATA_VARIABLE}/")
    return Path(text) if Path(text).is_absolute() else Path(os.path.normpath(Path(base) / text))
