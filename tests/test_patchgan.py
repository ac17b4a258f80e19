"""PatchGAN discriminators: per-stage sizing, patch grids, locality, the 70x70 receptive field."""

import pytest
import torch

from adfa.nets.patchgan import (
    STAGE_STRIDES,
    build_discriminators,
    feature_discriminator,
    image_discriminator,
    receptive_field,
)

RESNET18_CHANNELS = (64, 64, 128, 256, 512)


@pytest.mark.parametrize("stage", [1, 2, 3, 4, 5])
def test_feature_discriminator_grid_and_channels(stage):
    torch.manual_seed(0)
    channels = RESNET18_CHANNELS[stage - 1] // 8  # narrow copies keep the test fast
    disc = feature_discriminator(channels, stage)
    assert disc.net[0].in_channels == channels
    stride = STAGE_STRIDES[stage - 1]
    for h, w in [(64, 128), (128, 256)]:
        out = disc(torch.randn(2, channels, h // stride, w // stride))
        grid_stride = max(stride, 16)
        assert out.shape == (2, 1, h // grid_stride, w // grid_stride)
    with pytest.raises(RuntimeError):
        disc(torch.randn(1, channels + 1, 8, 8))


def test_build_discriminators_covers_adapted_stages_only():
    discs = build_discriminators((8, 8, 16, 32, 64), [3, 4, 5])
    assert list(discs) == ["cnv3", "cnv4", "cnv5"]
    assert [d.net[0].in_channels for d in discs.values()] == [16, 32, 64]
    with pytest.raises(ValueError, match="stage must be 1..5"):
        feature_discriminator(8, 6)


def test_patch_logits_are_local():
    """Changing one corner of the input changes the logits near it and leaves the far corner's logit alone."""
    torch.manual_seed(0)
    disc = feature_discriminator(8, 3).eval()
    x = torch.randn(1, 8, 16, 32)
    y = x.clone()
    y[..., :2, :2] += 5.0
    diff = (disc(x) - disc(y)).abs()[0, 0]
    assert diff[0, 0] > 1e-4
    assert diff[-1, -1] == 0


def test_image_discriminator_is_the_70x70_patchgan():
    disc = image_discriminator(width=8)
    assert receptive_field(disc) == 70
    assert disc(torch.rand(1, 3, 256, 256)).shape == (1, 1, 30, 30)  # CycleGAN's 30x30 grid at 256x256
    assert sum(isinstance(m, torch.nn.InstanceNorm2d) for m in disc.modules()) == 3
