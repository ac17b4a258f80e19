"""Town profiles (frozen dataclasses) and the traverses every town holds: train, test, place recognition, val."""

from __future__ import annotations

import dataclasses

from adfa.core.config import profile_table, require_at_least, require_positive, select_profile
from adfa.core.errors import UserError
from adfa.data.layout import DAY_TWIN_NAMES, DAY_TWIN_SUFFIX, TOWN_TRAVERSES

# Bump whenever a change alters any written pixel, depth or pose: towns of another version are refused.
GENERATOR_VERSION = "town-4"


@dataclasses.dataclass(frozen=True)
class TownConfig:
    size: tuple[int, int]            # (H, W) of the written images, multiples of 32
    blocks: tuple[int, int]          # city blocks east-west, north-south (the outer ring is never driven)
    val_blocks: tuple[int, int]      # blocks of the val district (`adfa.town.layout.district`), the same way
    block_size: tuple[float, float]  # block side range in metres
    train_frames: int                # frames of day-train and night-train
    test_frames: int                 # frames of day-test and night-test
    ref_frames: int                  # frames of day-ref and night-query
    second_day_frames: int           # frames of day-train-2: day-train's streets again, other cars and sun
    night_test_split: int            # frames listed in splits/night-test.txt (the paper samples 498)
    val_frames: int                  # frames of day-val and night-val (the val district's depth traverses)
    val_ref_frames: int              # frames of day-val-ref and night-val-query (its place-recognition pair)
    night_val_split: int             # frames listed in splits/night-val.txt, sampled as night-test's are
    fps: float = 10.0
    far: float = 300.0               # render distance in metres; depth is 0 beyond it
    shadow_map: int = 1024
    oncoming_interval_s: float = 14.0  # mean time between oncoming cars
    motion_blur: bool = True         # blur night frames over their exposure time

    def validate(self) -> TownConfig:
        """Self, after checking the settings; UserError naming the first that does not fit."""
        h, w = self.size
        if h <= 0 or w <= 0 or h % 32 or w % 32:
            raise UserError(f"size {h}x{w}: both sides must be positive multiples of 32")
        for field in ("blocks", "val_blocks"):
            if min(getattr(self, field)) < 3:
                raise UserError(f"{field} {getattr(self, field)}: at least 3 each way (the outer ring is never driven)")
        if not 0 < self.block_size[0] <= self.block_size[1]:
            raise UserError(f"block_size {self.block_size}: give a positive range in metres, smallest first")
        require_at_least(self, 2, "train_frames", "test_frames", "ref_frames", "second_day_frames", "val_frames",
                         "val_ref_frames")
        for split, frames in (("night_test_split", "test_frames"), ("night_val_split", "val_frames")):
            if not 1 <= getattr(self, split) <= getattr(self, frames):
                raise UserError(f"{split} {getattr(self, split)}: 1 to {frames} ({getattr(self, frames)})")
        require_positive(self, "fps", "far", "shadow_map", "oncoming_interval_s")
        return self


PROFILES: dict[str, TownConfig] = profile_table(
    # a handful of val frames: the tests render the tiny town in several places
    tiny=TownConfig(size=(64, 128), blocks=(6, 3), val_blocks=(3, 3), block_size=(36.0, 52.0), train_frames=30,
                    test_frames=24, ref_frames=24, second_day_frames=16, night_test_split=16, val_frames=6,
                    val_ref_frames=8, night_val_split=4, shadow_map=512, oncoming_interval_s=2.0),
    demo=TownConfig(size=(128, 256), blocks=(9, 6), val_blocks=(5, 4), block_size=(60.0, 100.0), train_frames=1000,
                    test_frames=300, ref_frames=450, second_day_frames=500, night_test_split=200, val_frames=120,
                    val_ref_frames=240, night_val_split=100),
    # the reference study, hours of the 2-core CPU: 8,000 training frames per domain on the 7 x 9 junctions of
    # the west half; 500 GT frames per test traverse and ~2.9 km of day-ref / night-query (>= 1,000 places at
    # 2 m) in the east half, which no training traverse enters; in the val district, 450 GT frames of day-val
    # (300 of night-val listed) and >= 300 places of day-val-ref at 2 m
    reference=TownConfig(size=(128, 256), blocks=(16, 10), val_blocks=(7, 6), block_size=(60.0, 100.0),
                         train_frames=8000, test_frames=700, ref_frames=4000, second_day_frames=4000,
                         night_test_split=500, val_frames=450, val_ref_frames=1200, night_val_split=300),
    paper=TownConfig(size=(256, 512), blocks=(14, 10), val_blocks=(7, 6), block_size=(60.0, 110.0),
                     train_frames=6000, test_frames=1500, ref_frames=2000, second_day_frames=2000,
                     night_test_split=498, val_frames=600, val_ref_frames=1200, night_val_split=400,
                     shadow_map=2048),
)


@dataclasses.dataclass(frozen=True)
class TraverseSpec:
    name: str
    night: bool
    region: str        # REGIONS: where its streets are (`adfa.town.trajectory.region_columns`)
    frames_field: str  # which TownConfig field gives the frame count
    route: str         # traverses with the same route key drive the same streets
    start_us: int      # unix time of the first frame (RobotCar-like dates)
    split_field: str = ""  # the TownConfig field giving the size of its split file's sample ("": every frame)
    poses_of: str = ""  # a day twin's night traverse: the same poses, cars and frames, lit by day

    @property
    def district(self) -> str:
        """The district whose streets it drives (`adfa.town.layout.district`)."""
        return REGIONS[self.region]

    @property
    def scene_key(self) -> str:
        """The traverse whose drive, parked and oncoming cars this one shares (itself, or a twin's original)."""
        return self.poses_of or self.name


# region -> district: the main district's west half trains, its east half tests (night-test/night-query never
# share night-train's streets); the val district, apart from both, holds the validation traverses.
REGIONS = {"train": "main", "test": "main", "val": "val"}

TRAVERSES: tuple[TraverseSpec, ...] = (
    TraverseSpec("day-train", False, "train", "train_frames", "day-train", 1418131262000000),
    TraverseSpec("night-train", True, "train", "train_frames", "night-train", 1418235050000000),
    TraverseSpec("day-test", False, "test", "test_frames", "day-test", 1418307900000000),
    TraverseSpec("night-test", True, "test", "test_frames", "night-test", 1418757354000000, "night_test_split"),
    TraverseSpec("day-ref", False, "test", "ref_frames", "ref", 1418137262000000),
    TraverseSpec("night-query", True, "test", "ref_frames", "ref", 1418238650000000),
    # NetVLAD's GPS positives across two day drives of the same streets (Arandjelovic et al. 2016, Sec. 4)
    TraverseSpec("day-train-2", False, "train", "second_day_frames", "day-train", 1418390462000000),
    # validation: the choices of training are made on these, never on the test traverses
    TraverseSpec("day-val", False, "val", "val_frames", "day-val", 1418383875000000),
    TraverseSpec("night-val", True, "val", "val_frames", "night-val", 1418410000000000, "night_val_split"),
    TraverseSpec("day-val-ref", False, "val", "val_ref_frames", "val-ref", 1418645120000000),
    TraverseSpec("night-val-query", True, "val", "val_ref_frames", "val-ref", 1418671330000000),
)
TRAVERSE_NAMES = TOWN_TRAVERSES  # adfa.data.layout names them; tests/test_town.py checks that they match

# Day twins (`adfa make-town --day-twins`): each night traverse rendered again by day from the same poses, with
# the same cars. The town knows what its night frames would look like in daylight, which RobotCar cannot: the
# depth a day model reaches on them bounds what any night-encoder adaptation can recover, and the pairs train
# the paired-feature reference of `adfa train-night --objective paired`.
DAY_TWINS: tuple[TraverseSpec, ...] = tuple(
    dataclasses.replace(t, name=t.name + DAY_TWIN_SUFFIX, night=False, poses_of=t.name) for t in TRAVERSES if t.night)


def traverse_spec(name: str) -> TraverseSpec:
    for spec in (*TRAVERSES, *DAY_TWINS):
        if spec.name == name:
            return spec
    raise UserError(f"unknown traverse {name!r}; a town holds {', '.join(TRAVERSE_NAMES)} "
                    f"(and with --day-twins {', '.join(DAY_TWIN_NAMES)})")


def town_config(profile: str, size=None) -> TownConfig:
    config = select_profile(PROFILES, profile)
    if size is not None:
        config = dataclasses.replace(config, size=tuple(int(v) for v in size)).validate()
    return config
