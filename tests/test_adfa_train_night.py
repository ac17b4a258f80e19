"""The night-encoder adaptation: frozen F_d, F_n from F_d, D_i updates, schedule, collapse log, resume."""

import dataclasses

import pytest
import torch

from adfa.core.errors import UserError
from adfa.core.fileio import load_checkpoint
from adfa.core.run_kinds import NIGHT_ENCODER
from adfa.core.runs import RunDir
from adfa.losses.adversarial import discriminator_loss, night_encoder_loss
from adfa.nets.resnet import ResNetEncoder
from adfa.train_night.config import PROFILES
from adfa.train_night.loop import CURVE_FILE, train_night
from adfa.train_night.monitor import CollapseMonitor
from adfa.train_night.networks import build_night_networks, parse_stages
from adfa.train_night.step import AdversarialStep
from adfa.training.batches import endless_batches
from adfa.training.schedule import halving_factor

H, W = 32, 64


pytestmark = pytest.mark.usefixtures("one_thread")


class Images(torch.utils.data.Dataset):
    """Generated unpaired images: day bright, night dark with a few saturated spots."""

    def __init__(self, n, night, seed):
        g = torch.Generator().manual_seed(seed)
        self.images = torch.rand(n, 3, H, W, generator=g)
        if night:
            self.images = self.images * 0.15
            self.images[:, :, ::9, ::13] = 1.0

    def __len__(self):
        return len(self.images)

    def __getitem__(self, i):
        return {"color": self.images[i]}


class TinyEncoder(torch.nn.Module):
    """Five stride-2 conv+BN stages shaped like a ResNet's cnv-1..cnv-5, small enough for fast checkpoints."""

    num_ch_enc = [4, 4, 8, 8, 16]

    def __init__(self):
        super().__init__()
        chans = [3, *self.num_ch_enc]
        self.stages = torch.nn.ModuleList(
            torch.nn.Sequential(torch.nn.Conv2d(a, b, 3, 2, 1), torch.nn.BatchNorm2d(b), torch.nn.ReLU())
            for a, b in zip(chans[:-1], chans[1:], strict=True))

    def forward(self, x):
        feats = []
        for stage in self.stages:
            x = stage(x)
            feats.append(x)
        return feats


def _encoder():
    torch.manual_seed(0)
    return TinyEncoder()


def _state(module):
    return {k: v.clone() for k, v in module.state_dict().items()}


def _run(tmp_path, name, config, resume=False, encoder=None):
    run = RunDir(tmp_path / name)
    nets = train_night(run, encoder or _encoder(), Images(6, False, 1), Images(6, True, 2), config,
                       {"day_model": "runs/day", "night": "night-train"}, None, "tiny", resume=resume, progress=False)
    return run, nets


def test_parse_stages():
    assert parse_stages("5,3,4") == (3, 4, 5)
    assert parse_stages("1, 2,2") == (1, 2)
    for bad in ("", "0,3", "3,6", "a"):
        with pytest.raises(UserError, match="--adapt-stages"):
            parse_stages(bad)


def test_encoder_without_the_adapted_stages_is_refused():
    class ThreeStage(torch.nn.Module):
        num_ch_enc = [8, 16, 32]

    with pytest.raises(UserError, match="runs/day: the day encoder has 3 stages.*cnv-4,5"):
        build_night_networks(ThreeStage(), (3, 4, 5), 32, source="runs/day")


def test_halving_schedule():
    assert [halving_factor(s, 10) for s in range(10)] == [1.0] * 6 + [0.5] * 2 + [0.25] * 2


def test_endless_batches_cover_each_epoch_and_resume_exactly():
    data = Images(5, False, 0)
    full = endless_batches(data, 2, seed=3, name="day")
    first = [next(full) for _ in range(6)]  # 2 full batches per epoch -> 3 epochs
    seen = torch.cat(first[:2])
    assert len({tuple(x.flatten()[:4].tolist()) for x in seen}) == 4  # 4 distinct images in an epoch
    resumed = endless_batches(data, 2, seed=3, name="day", start=3)
    assert all(torch.equal(next(resumed), b) for b in first[3:])
    with pytest.raises(UserError, match="night: 5 images, fewer than one batch of 8"):
        next(endless_batches(data, 8, seed=0, name="night"))


def test_discriminators_fit_every_resnet18_stage():
    nets = build_night_networks(ResNetEncoder(18), (1, 2, 3, 4, 5), 256)
    with torch.no_grad():
        feats = nets.select(nets.night_encoder.eval()(torch.rand(1, 3, 64, 128)))
        grids = {k: tuple(nets.discriminators[k](f).shape[2:]) for k, f in feats.items()}
    assert grids == {"cnv1": (4, 8), "cnv2": (4, 8), "cnv3": (4, 8), "cnv4": (4, 8), "cnv5": (2, 4)}
    assert nets.night_encoder is not nets.day_encoder
    assert not any(p.requires_grad for p in nets.day_encoder.parameters())
    assert all(p.requires_grad for p in nets.night_encoder.parameters())


def test_step_updates_discriminators_and_lowers_night_loss():
    config = dataclasses.replace(PROFILES["tiny"], lr=1e-3)
    nets = build_night_networks(_encoder(), (3, 4, 5), 32)
    update = AdversarialStep(nets, config)
    update.train_mode()
    day, night = Images(2, False, 1).images, Images(2, True, 2).images
    disc_before = _state(nets.discriminators)
    fn_before = build_night_networks(_encoder(), (3, 4, 5), 32).night_encoder.train(config.adapt_bn)
    metrics = update(day, night)
    assert set(metrics) >= {"loss_d", "loss_fn", "acc_cnv3", "acc_cnv4", "acc_cnv5", "logit_std_cnv5"}
    assert any(not torch.equal(v, nets.discriminators.state_dict()[k]) for k, v in disc_before.items())
    with torch.no_grad():
        judge = {k: nets.discriminators[k] for k in nets.discriminators}
        before = night_encoder_loss({k: judge[k](f) for k, f in nets.select(fn_before(night)).items()})
        after = night_encoder_loss({k: judge[k](f) for k, f in nets.select(nets.night_encoder(night)).items()})
    assert after < before  # F_n moved its night features towards what the D_i call "day"
    assert all(p.grad is None for p in nets.day_encoder.parameters())


def _reference_step(nets, config, day, night):
    """The update before issue 25: each D_i called apart on day and on night features, unfused Adam."""
    opt_night = torch.optim.Adam(nets.night_encoder.parameters(), lr=config.night_lr, betas=config.betas)
    opt_disc = torch.optim.Adam(nets.discriminators.parameters(), lr=config.lr, betas=config.betas)
    judge = lambda feats: {k: nets.discriminators[k](f) for k, f in feats.items()}  # noqa: E731
    with torch.no_grad():
        day_feats = nets.select(nets.day_encoder(day))
    night_feats = nets.select(nets.night_encoder(night))
    loss_d = discriminator_loss(judge(day_feats), judge({k: f.detach() for k, f in night_feats.items()}))
    loss_d.backward()
    disc_grads = [p.grad.clone() for p in nets.discriminators.parameters()]
    opt_disc.step()
    nets.discriminators.requires_grad_(False)
    loss_fn = night_encoder_loss(judge(night_feats))
    loss_fn.backward()
    opt_night.step()
    nets.discriminators.requires_grad_(True)
    return loss_d, loss_fn, disc_grads


def test_step_equals_the_reference_update_in_losses_gradients_and_weights(monkeypatch):
    monkeypatch.setenv("VPR_NIGHT_BF16", "0")   # fp32 on every host: bf16 autocast is exact on none
    config = dataclasses.replace(PROFILES["tiny"], lr=1e-3, night_lr=1e-3)
    new, old = (build_night_networks(_encoder(), (3, 4, 5), 32) for _ in range(2))
    old.discriminators.load_state_dict(new.discriminators.state_dict())
    day, night = Images(2, False, 1).images, Images(2, True, 2).images
    update = AdversarialStep(new, config)
    update.train_mode()
    old.day_encoder.eval(), old.night_encoder.train(config.adapt_bn)
    metrics = update(day, night)
    loss_d, loss_fn, disc_grads = _reference_step(old, config, day, night)
    close = dict(rtol=1e-5, atol=1e-7)
    torch.testing.assert_close(torch.tensor(metrics["loss_d"]), loss_d.detach(), **close)
    torch.testing.assert_close(torch.tensor(metrics["loss_fn"]), loss_fn.detach(), **close)
    for p, g in zip(new.discriminators.parameters(), disc_grads, strict=True):
        torch.testing.assert_close(p.grad, g, **close)
    for a, b in zip(new.night_encoder.parameters(), old.night_encoder.parameters(), strict=True):
        torch.testing.assert_close(a.grad, b.grad, **close)
        torch.testing.assert_close(a, b, **close)


def test_resumed_optimisers_stay_fused():
    nets = build_night_networks(_encoder(), (4, 5), 32)
    state = AdversarialStep(nets, PROFILES["tiny"]).state()
    for key in ("opt_night", "opt_disc"):
        for group in state[key]["param_groups"]:
            group["fused"] = None  # as an unfused optimiser saved it
    update = AdversarialStep(nets, PROFILES["tiny"])
    update.load_state(state)
    assert all(g["fused"] for opt in (update.opt_night, update.opt_disc) for g in opt.param_groups)


@pytest.mark.parametrize("adapt_bn", [True, False])
def test_night_batchnorm_follows_night_batches_or_keeps_day_statistics(adapt_bn):
    nets = build_night_networks(_encoder(), (4, 5), 32)
    update = AdversarialStep(nets, dataclasses.replace(PROFILES["tiny"], adapt_bn=adapt_bn))
    update.train_mode()
    stats_before = nets.night_encoder.stages[0][1].running_mean.clone()
    update(Images(2, False, 1).images, Images(2, True, 2).images)
    assert nets.night_encoder.training is adapt_bn and not nets.day_encoder.training
    assert torch.equal(nets.night_encoder.stages[0][1].running_mean, stats_before) is not adapt_bn


def test_train_night_freezes_day_encoder_and_writes_the_run(tmp_path):
    encoder = _encoder()
    day_before = _state(encoder)
    run, nets = _run(tmp_path, "night", PROFILES["tiny"], encoder=encoder)
    assert nets.day_encoder is encoder
    assert all(torch.equal(v, encoder.state_dict()[k]) for k, v in day_before.items())  # weights and BN stats
    night_state = nets.night_encoder.state_dict()
    assert any(not torch.equal(v, night_state[k]) for k, v in day_before.items())
    info = run.info()
    assert info["kind"] == NIGHT_ENCODER and info["inputs"]["day_model"] == "runs/day"
    assert info["config"]["adapt_stages"] == [3, 4, 5] and info["seed"] == 0
    log = run.read_log()
    steps = [r for r in log if "loss_d" in r]
    assert [r["step"] for r in steps] == [2, 4]
    assert {"acc_cnv3", "acc_cnv4", "acc_cnv5", "lr"} <= set(steps[0])
    assert steps[-1]["lr"] == pytest.approx(PROFILES["tiny"].lr * 0.5)  # the 4th step (index 3) is past 3/5 * 4
    assert [p.name for p in run.checkpoint_dir.iterdir()] == ["step-00000004.pt"]
    state, meta = load_checkpoint(run.latest_checkpoint(), NIGHT_ENCODER)
    assert meta["step"] == 4 and sorted(state) == ["discriminators", "night_encoder", "opt_disc", "opt_night"]
    assert (run.path / CURVE_FILE).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_resume_continues_to_the_same_weights(tmp_path, monkeypatch):
    config = dataclasses.replace(PROFILES["tiny"], steps=4, checkpoint_every=2)
    _, whole = _run(tmp_path, "whole", config)

    calls = {"n": 0}
    original = AdversarialStep.__call__

    def dies_on_third(self, day, night):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return original(self, day, night)

    monkeypatch.setattr(AdversarialStep, "__call__", dies_on_third)
    with pytest.raises(KeyboardInterrupt):
        _run(tmp_path, "broken", config)
    monkeypatch.setattr(AdversarialStep, "__call__", original)
    with pytest.raises(UserError, match="already holds a run"):
        _run(tmp_path, "broken", config)
    run, resumed = _run(tmp_path, "broken", config, resume=True)
    for k, v in whole.night_encoder.state_dict().items():
        assert torch.allclose(v.float(), resumed.night_encoder.state_dict()[k].float(), atol=1e-6), k
    with pytest.raises(UserError, match="another config .changed: adapt_stages"):
        train_night(run, _encoder(), Images(6, False, 1), Images(6, True, 2),
                    dataclasses.replace(config, adapt_stages=(4,)), {"day_model": "runs/day", "night": "night-train"},
                    None, "tiny", resume=True, progress=False)


def test_collapse_monitor():
    mon = CollapseMonitor(["cnv4", "cnv5"], accuracy=0.99, patience=2)
    ok = {"acc_cnv4": 0.6, "logit_std_cnv4": 0.5, "acc_cnv5": 0.6, "logit_std_cnv5": 0.5}
    assert mon.check(ok) == []
    wins = dict(ok, acc_cnv4=1.0)
    assert mon.check(wins) == []  # one interval is not yet a collapse
    events = mon.check(wins)
    assert [(e["stage"], e["kind"]) for e in events] == [("cnv4", "separates")]
    assert mon.check(wins) == []  # reported once
    flat = dict(ok, logit_std_cnv5=0.0)
    assert [(e["stage"], e["kind"]) for e in mon.check(flat)] == [("cnv5", "constant")]
    assert mon.check(ok) == []
    assert [e["kind"] for e in mon.check(flat)] == ["constant"]  # a new onset after recovery


def test_collapse_is_logged_by_the_loop(tmp_path, capsys):
    config = dataclasses.replace(PROFILES["tiny"], collapse_accuracy=0.0, adapt_stages=(5,))
    run, _ = _run(tmp_path, "collapse", config)
    events = [r for r in run.read_log() if r.get("event") == "discriminator-collapse"]
    assert [(e["step"], e["stage"], e["kind"]) for e in events] == [(2, "cnv5", "separates")]
    assert "discriminator cnv5 collapsed" in capsys.readouterr().err


class Twins(torch.utils.data.Dataset):
    """A night set and its day twin: the same frames (timestamps), by night a darker copy of the day image."""

    def __init__(self, night, stamps=range(8)):
        self.traverses = [type("T", (), {"timestamps": list(stamps), "path": "night" if night else "day"})()]
        self.samples = [(0, i) for i in range(len(self.traverses[0].timestamps))]
        g = torch.Generator().manual_seed(5)
        self.images = torch.rand(len(self.samples), 3, H, W, generator=g) * (0.2 if night else 1.0)

    def __len__(self):
        return len(self.samples)

    def __getitem__(self, i):
        return {"color": self.images[i]}


def test_paired_feature_loss_is_normalised_per_stage():
    from adfa.train_night.paired import paired_feature_loss

    day = {"cnv1": torch.ones(2, 4, 8, 8), "cnv5": 100 * torch.ones(2, 16, 1, 2)}
    night = {"cnv1": 0.5 * day["cnv1"], "cnv5": 0.5 * day["cnv5"]}  # the same relative error at both scales
    losses = paired_feature_loss(night, day)
    assert losses["loss_cnv1"].item() == pytest.approx(0.25) and losses["loss_cnv5"].item() == pytest.approx(0.25)
    assert losses["loss_paired"].item() == pytest.approx(0.25)
    assert paired_feature_loss(day, day)["loss_paired"].item() == 0.0
    with pytest.raises(ValueError, match="other stages"):
        paired_feature_loss({"cnv1": day["cnv1"]}, day)


def test_paired_objective_needs_the_day_twin():
    from adfa.train_night.paired import check_pairs

    check_pairs(Twins(False), Twins(True))
    with pytest.raises(UserError, match=r"day twin of --night.*day has 8 frames, night 6, 3 in common"):
        check_pairs(Twins(False), Twins(True, stamps=range(5, 11)))


def test_paired_objective_matches_night_features_to_the_day_twin(tmp_path):
    from adfa.train_night.paired import paired_feature_loss

    encoder = _encoder()
    day_before = _state(encoder)
    config = dataclasses.replace(PROFILES["tiny"], objective="paired", adapt_stages=(1, 2, 3, 4, 5), steps=30,
                                 batch_size=4, lr=1e-2, log_every=10, checkpoint_every=30)
    day, night = Twins(False), Twins(True)
    run = RunDir(tmp_path / "paired")
    nets = train_night(run, encoder, day, night, config, {"day_model": "runs/day"}, None, "tiny", progress=False)
    assert all(torch.equal(v, encoder.state_dict()[k]) for k, v in day_before.items())
    assert len(nets.discriminators) == 0

    def loss(night_encoder):
        night_encoder.eval()
        with torch.no_grad():
            return paired_feature_loss(nets.select(night_encoder(night.images)),
                                       nets.select(encoder(day.images)))["loss_paired"].item()

    assert loss(nets.night_encoder) < 0.5 * loss(_encoder())  # F_n started as F_d: it moved towards the twin
    log = [r for r in run.read_log() if "loss_paired" in r]
    assert [r["step"] for r in log] == [10, 20, 30] and {"loss_cnv1", "loss_cnv5"} <= set(log[0])
    state, _ = load_checkpoint(run.latest_checkpoint(), NIGHT_ENCODER)
    assert sorted(state) == ["night_encoder", "opt_night"] and run.info()["config"]["objective"] == "paired"
    assert (run.path / CURVE_FILE).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(UserError, match="day twin"):
        train_night(RunDir(tmp_path / "bad"), _encoder(), Twins(False), Twins(True, range(3, 11)), config, {}, None,
                    "tiny", progress=False)
    assert not (tmp_path / "bad").exists()


def test_night_encoder_can_learn_slower_than_the_discriminators(tmp_path):
    config = dataclasses.replace(PROFILES["tiny"], night_lr=1e-5, lr=1e-3)
    run, _ = _run(tmp_path, "slow", config)
    last = [r for r in run.read_log() if "loss_d" in r][-1]
    assert (last["lr"], last["lr_night"]) == (pytest.approx(5e-4), pytest.approx(5e-6))  # both halved once
    state, _ = load_checkpoint(run.latest_checkpoint(), NIGHT_ENCODER)
    assert state["opt_night"]["param_groups"][0]["lr"] == pytest.approx(5e-6)
    assert state["opt_disc"]["param_groups"][0]["lr"] == pytest.approx(5e-4)
