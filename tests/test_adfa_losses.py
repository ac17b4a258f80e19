"""Equations (2)-(3): the discriminators' loss, F_n's loss, patch reductions, accuracy."""

import math

import pytest
import torch

from adfa.losses.adversarial import discriminator_accuracy, discriminator_loss, night_encoder_loss


def _logits(b, h, w, value):
    return torch.full((b, 1, h, w), float(value))


def test_losses_at_equilibrium_read_log2():
    day = {"cnv3": _logits(2, 4, 8, 0), "cnv5": _logits(2, 2, 4, 0)}
    night = {"cnv3": _logits(2, 4, 8, 0), "cnv5": _logits(2, 2, 4, 0)}
    assert night_encoder_loss(night).item() == pytest.approx(math.log(2))
    assert discriminator_loss(day, night).item() == pytest.approx(2 * math.log(2))
    # the paper's sum over patches: 32 and 8 patches, averaged over the two stages
    assert night_encoder_loss(night, "sum").item() == pytest.approx((32 + 8) / 2 * math.log(2))
    assert discriminator_loss(day, night, "sum").item() == pytest.approx((32 + 8) * math.log(2))


def test_losses_match_the_equations_written_with_probabilities():
    torch.manual_seed(0)
    day = {"cnv4": torch.randn(3, 1, 2, 5), "cnv5": torch.randn(3, 1, 1, 3)}
    night = {"cnv4": torch.randn(3, 1, 2, 5), "cnv5": torch.randn(3, 1, 1, 3)}
    for red in ("mean", "sum"):
        reduce = (lambda t: t.flatten(1).sum(1).mean()) if red == "sum" else (lambda t: t.mean())
        l_fn = sum(reduce(-torch.log(torch.sigmoid(night[k]))) for k in night) / 2
        l_d = sum(reduce(-torch.log(torch.sigmoid(day[k]))) + reduce(-torch.log(1 - torch.sigmoid(night[k])))
                  for k in day) / 2
        assert night_encoder_loss(night, red).item() == pytest.approx(l_fn.item(), rel=1e-5)
        assert discriminator_loss(day, night, red).item() == pytest.approx(l_d.item(), rel=1e-5)


def test_gradients_push_each_side_the_right_way():
    night = {"cnv3": torch.zeros(1, 1, 2, 2, requires_grad=True)}
    night_encoder_loss(night).backward()
    assert (night["cnv3"].grad < 0).all()  # F_n wants D to say "day" (logit up)
    day = {"cnv3": torch.zeros(1, 1, 2, 2, requires_grad=True)}
    night = {"cnv3": torch.zeros(1, 1, 2, 2, requires_grad=True)}
    discriminator_loss(day, night).backward()
    assert (day["cnv3"].grad < 0).all() and (night["cnv3"].grad > 0).all()


def test_extreme_logits_stay_finite():
    night = {"cnv5": _logits(1, 1, 1, -200)}
    day = {"cnv5": _logits(1, 1, 1, 200)}
    assert night_encoder_loss(night).item() == pytest.approx(200)
    assert discriminator_loss(day, night).item() == pytest.approx(0, abs=1e-6)


def test_accuracy_per_stage_and_bad_input():
    day = {"cnv3": torch.tensor([[[[1.0, 1.0, -1.0, 1.0]]]]), "cnv4": _logits(1, 1, 4, 3)}
    night = {"cnv3": torch.tensor([[[[-1.0, -1.0, -1.0, -1.0]]]]), "cnv4": _logits(1, 1, 4, 3)}
    acc = discriminator_accuracy(day, night)
    assert acc == {"cnv3": pytest.approx(0.875), "cnv4": pytest.approx(0.5)}
    with pytest.raises(ValueError, match="other stages"):
        discriminator_loss({"cnv3": day["cnv3"]}, night)
    with pytest.raises(ValueError, match="patch_reduction"):
        night_encoder_loss(night, "max")
    with pytest.raises(ValueError, match="no adapted stages"):
        night_encoder_loss({})
