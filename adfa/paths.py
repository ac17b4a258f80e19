"""Where the toolkit keeps its data: `$VPR_NIGHT_DATA`, else a per-user cache folder."""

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
