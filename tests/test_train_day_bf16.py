"""bf16 autocast of the networks trains the day model to the same held-out depth error as fp32 (issue 13).

The synthetic wall with known poses (tests/test_train_day_synthetic.py): four frames train, three frames at
other distances are held out. 50 steps from seed 0 take Abs Rel (metres, no median scaling: known poses fix
the scale) from 0.147 to 0.082 in fp32 and 0.085 in bf16. VPR_NIGHT_BF16=1 forces bf16 so that the test means
the same on every CPU (emulated, and slower, where the CPU has no bf16 instructions).

Short training on the wall is sensitive to rounding: other seeds gave differences of 0.002 and 0.015 in this
setting, and with depth units of 5 m (further from the initial prediction) 0.0004-0.034, fp32 runs moving as
much when only the loss's rounding changed. A tighter check needs longer training than a unit test allows.
"""

import dataclasses

import pytest
import torch
from test_train_day_synthetic import WallTriplets

from adfa.core import precision
from adfa.nets.day_depth import DayDepthModel
from adfa.nets.depth_decoder import disp_to_depth
from adfa.train_day.config import PROFILES
from adfa.train_day.step import make_optimizer, train_step
from adfa.training.schedule import halving_factor

pytestmark = pytest.mark.usefixtures("one_thread")

STEPS = 50
CONFIG = dataclasses.replace(PROFILES["tiny"], batch_size=4, num_scales=1, learning_rate=2.5e-4, poses="vo",
                             pose_unit_m=20.0)
TRAIN, HELD_OUT = (0, 2, 4, 6), (1, 3, 5)  # WallTriplets items: item i is frame i + 1


def _held_out_abs_rel(model, images, truth):
    model.eval()
    with torch.no_grad():
        disp = model.depth_decoder(model.day_encoder(images))[0]
    model.train()
    depth = disp_to_depth(disp, CONFIG.disparity)[1] * CONFIG.pose_unit_m
    return ((depth - truth).abs() / truth).mean().item()


def _train(bf16: bool) -> tuple[float, float]:
    """Held-out Abs Rel before and after STEPS steps from seed 0, with the loop's learning-rate halving."""
    data = WallTriplets(length=8, with_poses=True)
    torch.manual_seed(0)
    batch = torch.utils.data.default_collate([data[i] for i in TRAIN])
    images = torch.stack([data[i]["color"][0] for i in HELD_OUT])
    truth = torch.tensor([data.depth(i + 1) for i in HELD_OUT]).view(-1, 1, 1, 1)
    model = DayDepthModel(CONFIG.architecture).to(memory_format=torch.channels_last)
    optimizer = make_optimizer(model, CONFIG)
    schedule = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda step: halving_factor(step, STEPS))
    before = _held_out_abs_rel(model, images, truth)
    for _ in range(STEPS):
        train_step(model, optimizer, batch, CONFIG, precision.autocast(bf16, "cpu"))
        schedule.step()
    return before, _held_out_abs_rel(model, images, truth)


def test_bf16_and_fp32_runs_of_one_seed_reach_the_same_held_out_abs_rel(monkeypatch):
    monkeypatch.setenv("VPR_NIGHT_BF16", "1")
    assert isinstance(precision.autocast(True, "cpu"), torch.autocast)
    (start, fp32), (start_bf16, bf16) = _train(False), _train(True)
    assert start == start_bf16
    assert start - fp32 > 0.05 and start - bf16 > 0.05  # training moves Abs Rel by several times the tolerance
    # native bf16 kernels (the AVX-512-BF16 host of 2026-12-24) ended 0.0115 apart, emulated ones closer: the
    # tolerance is a fraction of the 0.05 that training moves
    assert abs(bf16 - fp32) < 0.02
