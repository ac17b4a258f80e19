"""The CycleGAN baseline: ResNet generator, LSGAN/cycle/identity losses, image pool, training run, cascade."""

import dataclasses

import pytest
import torch

from adfa.core.errors import UserError
from adfa.core.runs import RunDir
from baselines.depth.cyclegan import (
    PROFILES,
    CycleGAN,
    CycleGANStep,
    ImagePool,
    linear_decay_factor,
    lsgan_loss,
)
from baselines.depth.cyclegan_generator import ResidualBlock, ResnetGenerator
from baselines.depth.cyclegan_train import CURVE_FILE, KIND, CascadePredictor, load_translator, train_cyclegan

H, W = 32, 64


pytestmark = pytest.mark.usefixtures("one_thread")
TINY = PROFILES["tiny"]


class Images(torch.utils.data.Dataset):
    def __init__(self, n, night, seed):
        self.images = torch.rand(n, 3, H, W, generator=torch.Generator().manual_seed(seed))
        if night:
            self.images = self.images * 0.2

    def __len__(self):
        return len(self.images)

    def __getitem__(self, i):
        return {"color": self.images[i]}


def test_generator_keeps_size_and_range():
    torch.manual_seed(0)
    gen = ResnetGenerator(ngf=4, n_blocks=3)
    assert sum(isinstance(m, ResidualBlock) for m in gen.modules()) == 3
    out = gen(torch.rand(2, 3, H, W) * 2 - 1)
    assert out.shape == (2, 3, H, W)
    assert out.abs().max() <= 1


def test_lsgan_and_schedule():
    ones, zeros = torch.ones(1, 1, 2, 2), torch.zeros(1, 1, 2, 2)
    assert lsgan_loss(ones, True) == 0 and lsgan_loss(zeros, False) == 0
    assert lsgan_loss(zeros, True) == 1 and lsgan_loss(torch.full((1, 1, 2, 2), 3.0), False) == 9
    factors = [linear_decay_factor(s, 10) for s in range(10)]
    assert factors[:6] == [1.0] * 6 and factors[6] == pytest.approx(1 - 1 / 6)
    assert all(a > b for a, b in zip(factors[5:], factors[6:], strict=False)) and factors[-1] > 0


def test_image_pool_fills_then_swaps_and_resumes():
    pool = ImagePool(2, seed=0)
    first = torch.arange(2.0).view(2, 1, 1, 1)
    assert torch.equal(pool.query(first), first)  # filling: the new images come back
    state = pool.state()
    outs = [pool.query(torch.full((1, 1, 1, 1), 10.0 + k)) for k in range(20)]
    values = {o.item() for o in outs}
    assert values & {0.0, 1.0} and values & {10.0 + k for k in range(20)}  # some swapped, some passed
    again = ImagePool(2, seed=99)
    again.load_state(state)
    assert all(torch.equal(again.query(torch.full((1, 1, 1, 1), 10.0 + k)), outs[k]) for k in range(20))
    assert torch.equal(ImagePool(0, 0).query(first), first)


def test_step_weighs_the_losses_and_learns():
    torch.manual_seed(0)
    config = dataclasses.replace(TINY, lr=2e-3)
    model = CycleGAN(config)
    update = CycleGANStep(model, config)
    night, day = Images(1, True, 1).images, Images(1, False, 2).images
    disc_before = [p.clone() for p in model.disc_a.parameters()]
    history = [update(day, night) for _ in range(8)]
    m = history[0]
    assert m["loss_g"] == pytest.approx(m["loss_g_gan"] + 10 * m["loss_cycle"] + 5 * m["loss_identity"], rel=1e-5)
    assert any(not torch.equal(a, b) for a, b in zip(disc_before, model.disc_a.parameters(), strict=True))
    assert history[-1]["loss_cycle"] < history[0]["loss_cycle"]


def test_train_cyclegan_writes_resumes_and_loads(tmp_path, monkeypatch):
    config = dataclasses.replace(TINY, steps=4, checkpoint_every=2)
    inputs = {"day_model": "runs/day", "day": "day-train", "night": "night-train"}
    preprocessing = {"crop": None, "size": [H, W], "resize": "area", "normalisation": "monodepth2"}

    def train(name, resume=False):
        return train_cyclegan(RunDir(tmp_path / name), Images(3, False, 1), Images(3, True, 2), config, inputs,
                              preprocessing, "tiny", resume=resume, progress=False)

    whole = train("whole")
    run = RunDir(tmp_path / "whole")
    assert run.info()["kind"] == KIND and run.info()["inputs"]["day_model"] == "runs/day"
    assert [r["step"] for r in run.read_log() if "loss_g" in r] == [2, 4]
    assert [p.name for p in run.checkpoint_dir.iterdir()] == ["step-00000004.pt"]
    assert (run.path / CURVE_FILE).read_bytes()[:4] == b"\x89PNG"

    calls = {"n": 0}
    original = CycleGANStep.__call__

    def dies_on_third(self, day, night):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return original(self, day, night)

    monkeypatch.setattr(CycleGANStep, "__call__", dies_on_third)
    with pytest.raises(KeyboardInterrupt):
        train("broken")
    monkeypatch.setattr(CycleGANStep, "__call__", original)
    resumed = train("broken", resume=True)
    for k, v in whole.state_dict().items():
        assert torch.allclose(v, resumed.state_dict()[k], atol=1e-6), k

    loaded = load_translator(run.path)
    night = Images(2, True, 5).images
    assert torch.allclose(loaded.night_to_day(night), whole.night_to_day(night), atol=1e-6)
    with pytest.raises(UserError, match="not a 'cyclegan' one"):
        RunDir(tmp_path / "other").start("day-depth", {}, {}, 0, False, preprocessing=None, profile="tiny")
        load_translator(tmp_path / "other")


def test_cascade_feeds_translated_images_to_the_day_model():
    class DayModel:
        input_size = (H, W)

        def predict_depth(self, images):
            self.seen = images
            return images.mean(1, keepdim=True) * 10

    torch.manual_seed(0)
    translator = CycleGAN(TINY).eval()
    day = DayModel()
    cascade = CascadePredictor(translator, day)
    night = Images(2, True, 3).images
    depth = cascade.predict_depth(night)
    expected = translator.night_to_day(night)
    assert torch.allclose(day.seen, expected) and not torch.allclose(day.seen, night)
    assert depth.shape == (2, 1, H, W) and cascade.input_size == (H, W)
    assert expected.min() >= 0 and expected.max() <= 1
