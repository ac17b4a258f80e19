"""Stage settings: one validate() per stage dataclass, profile tables of every name, and the composition of
one name's profiles across stages (vpr_night.studies.profiles)."""

import dataclasses

import pytest

from adfa.core.config import PROFILE_NAMES, profile_table
from adfa.core.errors import UserError
from adfa.town.profiles import TownConfig
from adfa.train_day.config import TrainDayConfig
from adfa.train_night.config import NightConfig
from baselines.depth.cyclegan import CycleGANConfig
from baselines.vpr.netvlad_train import NetVLADTrainConfig
from baselines.vpr.obj_c5_train import ObjectCropsConfig
from baselines.vpr.sem_c5_train import SegmentationConfig
from baselines.vpr.supervised import SupervisedConfig, SupervisedProfile
from vpr_night.settings import VPRConfig
from vpr_night.studies.profiles import DEMO_PLANS, DemoPlan, profile

TOWN = TownConfig(size=(64, 128), blocks=(6, 3), val_blocks=(3, 3), block_size=(36.0, 52.0), train_frames=30,
                  test_frames=24, ref_frames=24, second_day_frames=16, night_test_split=16, val_frames=6,
                  val_ref_frames=8, night_val_split=4)

# (a valid config, a field, a value it refuses, the words the error must hold)
BAD_SETTINGS = [
    (TOWN, "size", (60, 128), "multiples of 32"),
    (TOWN, "blocks", (2, 3), "at least 3"),
    (TOWN, "night_test_split", 30, "1 to test_frames"),
    (TOWN, "val_blocks", (3, 2), "val_blocks .*at least 3"),
    (TOWN, "val_frames", 1, "val_frames must be at least 2"),
    (TOWN, "night_val_split", 7, r"night_val_split 7: 1 to val_frames \(6\)"),
    (TrainDayConfig(), "num_scales", 5, "num_scales 5: choose 1-4"),
    (TrainDayConfig(), "ssim_weight", 1.5, "ssim_weight"),
    (TrainDayConfig(), "poses", "gps", "poses 'gps': choose one of posenet, vo, ins"),
    (NightConfig(), "adapt_stages", (3, 6), "stages numbered 1..5"),
    (NightConfig(), "adapt_stages", (5, 4), "sorted"),
    (NightConfig(), "objective", "cycle", "objective 'cycle'"),
    (NightConfig(), "betas", (0.5, 1.0), r"betas must lie in \[0, 1\)"),
    (NightConfig(), "night_lr", 0.0, "night_lr must be positive"),
    (NightConfig(), "collapse_accuracy", 0.4, "above 0.5"),
    (CycleGANConfig(), "n_blocks", 0, "n_blocks must be at least 1"),
    (CycleGANConfig(), "betas", (-0.1, 0.9), "betas"),
    (NetVLADTrainConfig(), "neg_radius_m", 5.0, "at least pos_radius_m"),
    (NetVLADTrainConfig(), "neg_pool", 3, "at least n_neg"),
    (SupervisedConfig(), "lr", -1e-3, "lr must be positive"),
    (ObjectCropsConfig(), "crop_size", 4, "crop_size must be at least 8"),
    (SegmentationConfig(), "size", (64, 100), "segmentation size 64x100"),
    (VPRConfig(), "spacing_m", 0.0, "spacing_m must be positive"),
    (VPRConfig(), "top_k", 0, "top_k must be at least 1"),
]


@pytest.mark.parametrize("config, field, value, words", BAD_SETTINGS,
                         ids=[f"{type(c).__name__}.{f}" for c, f, _, _ in BAD_SETTINGS])
def test_every_stage_config_refuses_a_bad_setting_by_name(config, field, value, words):
    assert config.validate() is config
    with pytest.raises(UserError, match=words):
        dataclasses.replace(config, **{field: value}).validate()


def test_profile_tables_hold_every_name_in_order():
    table = profile_table(**{name: VPRConfig() for name in reversed(PROFILE_NAMES)})
    assert tuple(table) == PROFILE_NAMES
    with pytest.raises(ValueError, match=r"missing \['paper'\]"):
        profile_table(tiny=VPRConfig(), demo=VPRConfig(), reference=VPRConfig())
    with pytest.raises(UserError, match="top_k"):
        profile_table(**{name: VPRConfig(top_k=0) for name in PROFILE_NAMES})


@pytest.mark.parametrize("name", PROFILE_NAMES)
def test_every_profile_composes_across_stages(name):
    composed = profile(name)
    assert composed.name == name
    assert composed.sem_c5.data.size == composed.vpr.size
    assert composed.day.height <= composed.town.size[0] and composed.day.width <= composed.town.size[1]
    assert (composed.demo is None) == (name not in DEMO_PLANS)


def test_a_composition_that_does_not_fit_is_refused_naming_both_sides():
    demo = profile("demo")
    wide = dataclasses.replace(demo, vpr=dataclasses.replace(demo.vpr, width=192))
    with pytest.raises(UserError, match="place recognition's input 64x192 distorts the town's images 128x256"):
        wide.validate()
    big = dataclasses.replace(demo, day=dataclasses.replace(demo.day, height=256, width=512))
    with pytest.raises(UserError, match="the day model's input 256x512 exceeds the town's images 128x256"):
        big.validate()
    sem = dataclasses.replace(demo, sem_c5=SupervisedProfile(SegmentationConfig(size=(128, 256)), SupervisedConfig()))
    with pytest.raises(UserError, match="Sem-C5 trains at 128x256 but describes at place recognition's 64x128"):
        sem.validate()
    other = dataclasses.replace(demo, demo=dataclasses.replace(demo.demo, other_town_profile="huge"))
    with pytest.raises(UserError, match="other_town_profile 'huge'"):
        other.validate()
    with pytest.raises(UserError, match="unknown profile 'huge'"):
        profile("huge")


def test_demo_plan_is_validated():
    estimates = {k: 1 for k in ("town", "train", "adapt", "cyclegan", "baseline", "eval")}
    with pytest.raises(UserError, match="no estimate for the stage groups vpr"):
        DemoPlan(estimates, 1).validate()
    for seeds in ((), (0, 0), (0, -1)):
        with pytest.raises(UserError, match="adfa_seeds"):
            DemoPlan({**estimates, "vpr": 1}, 1, adfa_seeds=seeds).validate()
    assert all(len(DEMO_PLANS[name].adfa_seeds) >= 3 for name in ("demo", "reference"))  # the spread of ADFA's row
