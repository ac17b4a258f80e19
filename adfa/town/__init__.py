"""The embedded night town: a procedural city driven by day and by night, written in the RobotCar layout.

Public API: `make_town` (render a town), `load_scene` (rebuild a traverse's scene: raycast, camera poses),
`SEMANTIC_CLASSES`, the profiles `PROFILES` / `TownConfig`, `TRAVERSE_NAMES` and the night traverses' day twins
`DAY_TWIN_NAMES`.
"""

from adfa.town.classes import SEMANTIC_CLASSES
from adfa.town.profiles import DAY_TWIN_NAMES, GENERATOR_VERSION, PROFILES, TRAVERSE_NAMES, TownConfig
from adfa.town.scene import Scene, build_scene, load_scene
from adfa.town.writer import make_town

__all__ = ["DAY_TWIN_NAMES", "GENERATOR_VERSION", "PROFILES", "SEMANTIC_CLASSES", "TRAVERSE_NAMES", "Scene",
           "TownConfig", "build_scene", "load_scene", "make_town"]
