"""Depth decoder G_d (Monodepth2 layout, the paper's variants) and pose decoder G_p."""

import pytest
import torch
from torch import nn

from adfa.core.errors import UserError
from adfa.nets.depth_decoder import DepthDecoder, disp_to_depth
from adfa.nets.pose import PoseDecoder
from adfa.nets.resnet import ResNetEncoder

ENC18 = [64, 64, 128, 256, 512]


def _features(b, h, w, channels=ENC18):
    return [torch.rand(b, c, h // 2 ** (i + 1), w // 2 ** (i + 1)) for i, c in enumerate(channels)]


def test_depth_decoder_shapes_range_and_monodepth2_keys():
    dec = DepthDecoder(ENC18)
    disps = dec(_features(2, 64, 128))
    assert [d.shape for d in disps] == [(2, 1, 64 // 2**s, 128 // 2**s) for s in range(4)]
    assert all(((d > 0) & (d < 1)).all() for d in disps)
    shapes = {k: tuple(v.shape) for k, v in dec.state_dict().items()}
    # Monodepth2: upconv(4,0) 512->256, upconv(4,1) 256+256->256, ..., upconv(0,1) 16->16, dispconv(0..3)
    expected = [(256, 512), (256, 512), (128, 256), (128, 256), (64, 128), (64, 128), (32, 64), (32, 96),
                (16, 32), (16, 16)]
    for i, (out_ch, in_ch) in enumerate(expected):
        assert shapes[f"decoder.{i}.conv.conv.weight"] == (out_ch, in_ch, 3, 3)
    for s, ch in enumerate((16, 32, 64, 128)):
        assert shapes[f"decoder.{10 + s}.conv.weight"] == (1, ch, 3, 3)
    assert len(shapes) == 2 * 14


def test_depth_decoder_variants_and_errors():
    leaky = DepthDecoder(ENC18, activation="leaky_relu", num_scales=1)
    assert sum(isinstance(m, nn.LeakyReLU) for m in leaky.modules()) == 10
    assert not any(isinstance(m, nn.ELU) for m in leaky.modules())
    assert len(leaky(_features(1, 64, 64))) == 1
    with pytest.raises(UserError, match="unknown activation 'tanh'"):
        DepthDecoder(ENC18, activation="tanh")


def test_decoder_on_encoder_trains_end_to_end():
    enc, dec = ResNetEncoder(18), DepthDecoder(ENC18)
    disp = dec(enc(torch.rand(2, 3, 64, 64)))[0]
    disp.mean().backward()
    assert enc.conv1.weight.grad.abs().sum() > 0 and dec.decoder[0].conv.conv.weight.grad.abs().sum() > 0


def test_disp_to_depth_ranges():
    s = torch.tensor([0.0, 0.5, 1.0])
    disp, depth = disp_to_depth(s)
    torch.testing.assert_close(depth[[0, 2]], torch.tensor([100.0, 0.1]))
    torch.testing.assert_close(disp * depth, torch.ones(3))
    disp30, depth30 = disp_to_depth(s, "width30")
    assert disp30.max().item() == pytest.approx(0.3) and depth30[0] / depth30[2] == pytest.approx(1000)


def test_pose_decoder_splits_axisangle_then_translation_scaled_by_001():
    dec = PoseDecoder(ENC18)
    with torch.no_grad():
        dec.pose2.weight.zero_()
        dec.pose2.bias.copy_(torch.tensor([1.0, 2, 3, 4, 5, 6]))
    axisangle, translation = dec(_features(3, 64, 128))
    torch.testing.assert_close(axisangle, torch.tensor([[0.01, 0.02, 0.03]]).expand(3, 3))
    torch.testing.assert_close(translation, torch.tensor([[0.04, 0.05, 0.06]]).expand(3, 3))
    dec.translation_scale = 0.1  # the demo profile's translation scale leaves the rotation at 0.01
    axisangle, translation = dec(_features(3, 64, 128))
    torch.testing.assert_close(axisangle, torch.tensor([[0.01, 0.02, 0.03]]).expand(3, 3))
    torch.testing.assert_close(translation, torch.tensor([[0.4, 0.5, 0.6]]).expand(3, 3))
    # zero_init: no motion (the identity warp) for any input, and the last layer still gets gradients
    zero = PoseDecoder(ENC18, translation_scale=0.1, zero_init=True)
    features = _features(2, 64, 128)
    axisangle, translation = zero(features)
    assert axisangle.abs().max() == 0 and translation.abs().max() == 0
    translation.sum().backward()
    assert zero.pose2.weight.grad[3:].abs().sum() > 0 and zero.pose2.weight.grad[:3].abs().sum() == 0


def test_disparity_heads_stay_float32_under_autocast():
    dec = DepthDecoder(ENC18)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        disps = dec(_features(1, 64, 64))
    assert all(d.dtype == torch.float32 for d in disps)
