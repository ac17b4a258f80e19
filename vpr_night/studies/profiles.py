"""Every stage's settings under one profile name, composed in one place.

Each stage keeps its table of profiles next to its code (`adfa.core.config.profile_table`: every name of
PROFILE_NAMES, each entry validated), because `adfa` may import neither `baselines` nor `vpr_night`.
`profile(name)` composes one name's entry of every table with the demo's plan into a `Profile`, and
`Profile.validate()` checks that the stages fit together: the networks' input sizes fit the town's images,
place recognition keeps the town's aspect ratio, Sem-C5 trains at the size it describes and the other town
of the demo is a profile that exists. The demo validates its profile before its first stage runs.
"""

from __future__ import annotations

import dataclasses
from functools import cache
from typing import Any

from adfa.core.config import PROFILE_NAMES, require_at_least, require_choice, select_profile
from adfa.core.errors import UserError

# the groups of stages whose durations the demo estimates (for its ETA line)
STAGE_GROUPS = ("town", "train", "adapt", "cyclegan", "baseline", "eval", "vpr")


@dataclasses.dataclass(frozen=True)
class DemoPlan:
    """How `vpr-night demo` runs a profile: its ETA estimates, the held-out validation interval, the seeds of
    ADFA's repeats (the spread of its row), the other town's profile and the shorter runs that keep the reference
    study within one session (None: the profile's own number of steps). Every trainer validates on the town's
    validation streets and stops and selects by one rule (adfa.training.stopping); Monodepth2 (Night) gets
    Monodepth2 (Day)'s budget."""

    estimates_s: dict[str, float]  # expected seconds per stage group on the 2-core development machine
    validate_every: int            # steps between held-out validations of the depth trainers
    adfa_seeds: tuple[int, ...] = (0,)     # ADFA adapted once per seed from the same day model (the first: "adfa")
    other_town_profile: str | None = None  # None: this profile
    other_town_steps: int | None = None    # the other town's day model and ADFA run
    ablation_steps: int | None = None      # each of Table 2's adaptations
    paired_steps: int | None = None        # the paired-feature reference
    whiten_dims: int = 64                  # --normalize whiten's K (vpr_night.whitening; < the references)

    def validate(self) -> DemoPlan:
        missing = set(STAGE_GROUPS) - set(self.estimates_s)
        if missing:
            raise UserError(f"demo plan: no estimate for the stage groups {', '.join(sorted(missing))}")
        require_at_least(self, 1, "validate_every", "other_town_steps", "ablation_steps", "paired_steps",
                         "whiten_dims")
        if not self.adfa_seeds or len(set(self.adfa_seeds)) != len(self.adfa_seeds) or min(self.adfa_seeds) < 0:
            raise UserError(f"demo plan: adfa_seeds {self.adfa_seeds}: need distinct non-negative seeds, at least one")
        if self.other_town_profile is not None:
            require_choice("other_town_profile", self.other_town_profile, PROFILE_NAMES)
        return self


# The demo profile's estimates from its run of 2026-12-14 (report.md, "Timings per stage"), where nothing else
# ran. Shorter runs where the reference study's 5-hour budget asks for them (docs/results/reference-settings.md):
# the other town is the demo-size town of seed 1, its day model and its ADFA run shorter than the main ones (the
# paper's KITTI row also came from another, smaller dataset); Table 2's four adaptations and the paired reference
# train for fewer steps than the main runs (none of them is a Table 1 row). The paper profile is for a
# GPU: the demo does not run it.
DEMO_PLANS = {
    "tiny": DemoPlan({"town": 20, "train": 8, "adapt": 8, "cyclegan": 8, "baseline": 5, "eval": 10, "vpr": 20},
                     validate_every=2, adfa_seeds=(0, 1), whiten_dims=4),
    "demo": DemoPlan({"town": 135, "train": 170, "adapt": 150, "cyclegan": 200, "baseline": 60, "eval": 30,
                      "vpr": 150}, validate_every=100, adfa_seeds=(0, 1, 2)),
    # the reference estimates: minutes per stage expected on the slower AMD host of 2026-12-22 from its measured
    # step times (docs/results/reference-settings.md, "The budget"); the town's as measured there, under load
    "reference": DemoPlan({"town": 1900, "train": 3600, "adapt": 3900, "cyclegan": 5400, "baseline": 780,
                           "eval": 120, "vpr": 350}, validate_every=500, adfa_seeds=(0, 1, 2),
                          other_town_profile="demo", other_town_steps=1000, ablation_steps=500, paired_steps=800),
}
DEMO_PROFILES = tuple(DEMO_PLANS)


def _aspect(size) -> float:
    return size[1] / size[0]


@dataclasses.dataclass(frozen=True)
class Profile:
    """One profile name's settings of every stage, from the town to place recognition."""

    name: str
    town: Any      # adfa.town.TownConfig
    day: Any       # adfa.train_day.config.TrainDayConfig
    night: Any     # adfa.train_night.config.NightConfig
    cyclegan: Any  # baselines.depth.cyclegan.CycleGANConfig
    netvlad: Any   # baselines.vpr.netvlad_train.NetVLADTrainConfig
    vlad_head: Any  # baselines.vpr.head_train.HeadTrainConfig of each head
    gem_head: Any
    obj_c5: Any    # baselines.vpr.supervised.SupervisedProfile of ObjectCropsConfig
    sem_c5: Any    # baselines.vpr.supervised.SupervisedProfile of SegmentationConfig
    vpr: Any       # vpr_night.settings.VPRConfig
    demo: DemoPlan | None  # None: `vpr-night demo` does not run this profile

    def validate(self) -> Profile:
        """Self, after validating every stage and checking that they fit together; UserError naming both sides
        of the first mismatch."""
        for stage in (self.town, self.day, self.night, self.cyclegan, self.netvlad, self.vlad_head, self.gem_head,
                      self.obj_c5, self.sem_c5, self.vpr, *([self.demo] if self.demo else [])):
            stage.validate()
        town_h, town_w = self.town.size
        for what, (h, w) in (("the day model's input", self.day.size), ("place recognition's input", self.vpr.size),
                             ("Sem-C5's input", self.sem_c5.data.size)):
            if h > town_h or w > town_w:
                raise UserError(f"profile {self.name}: {what} {h}x{w} exceeds the town's images {town_h}x{town_w}; "
                                "the networks would see upsampled frames")
        if abs(_aspect(self.vpr.size) - _aspect(self.town.size)) > 1e-9:
            raise UserError(f"profile {self.name}: place recognition's input {self.vpr.size[0]}x{self.vpr.size[1]} "
                            f"distorts the town's images {town_h}x{town_w}")
        if tuple(self.sem_c5.data.size) != self.vpr.size:
            raise UserError(f"profile {self.name}: Sem-C5 trains at {self.sem_c5.data.size[0]}x"
                            f"{self.sem_c5.data.size[1]} but describes at place recognition's "
                            f"{self.vpr.size[0]}x{self.vpr.size[1]}")
        if self.obj_c5.data.crop_size > town_h:
            raise UserError(f"profile {self.name}: Obj-C5's crops of {self.obj_c5.data.crop_size} pixels exceed the "
                            f"town's image height {town_h}")
        return self


@cache
def profile(name: str) -> Profile:
    """The validated composition of every stage's profile called `name`."""
    from adfa.town.profiles import PROFILES as TOWN
    from adfa.train_day.config import PROFILES as DAY
    from adfa.train_night.config import PROFILES as NIGHT
    from baselines.depth.cyclegan import PROFILES as CYCLEGAN
    from baselines.vpr.head_train import PROFILES as HEADS
    from baselines.vpr.netvlad_train import PROFILES as NETVLAD
    from baselines.vpr.obj_c5_train import PROFILES as OBJ_C5
    from baselines.vpr.sem_c5_train import PROFILES as SEM_C5
    from vpr_night.settings import PROFILES as VPR

    select_profile(TOWN, name)
    return Profile(name, TOWN[name], DAY[name], NIGHT[name], CYCLEGAN[name], NETVLAD[name], HEADS["vlad"][name],
                   HEADS["gem"][name], OBJ_C5[name], SEM_C5[name], VPR[name], DEMO_PLANS.get(name)).validate()
