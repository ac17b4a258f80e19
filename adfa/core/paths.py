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
