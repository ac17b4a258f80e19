"""The ResNet encoders load torchvision-format state_dicts strictly and compute what torchvision computes."""

import pytest
import torch
import torch.nn.functional as F

from adfa.core.errors import UserError
from adfa.nets.resnet import IMAGENET_MEAN, IMAGENET_STD, ResNetEncoder, load_torchvision_weights

# torchvision's architecture table, written out independently of adfa.nets.resnet
SPECS = {18: ("basic", (2, 2, 2, 2)), 34: ("basic", (3, 4, 6, 3)), 50: ("bottleneck", (3, 4, 6, 3)),
         101: ("bottleneck", (3, 4, 23, 3))}


def _bn(state, prefix, ch, gen):
    state[f"{prefix}.weight"] = torch.rand(ch, generator=gen) + 0.5
    state[f"{prefix}.bias"] = torch.randn(ch, generator=gen) * 0.1
    state[f"{prefix}.running_mean"] = torch.randn(ch, generator=gen) * 0.1
    state[f"{prefix}.running_var"] = torch.rand(ch, generator=gen) + 0.5
    state[f"{prefix}.num_batches_tracked"] = torch.tensor(7)


def _conv(state, key, out_ch, in_ch, k, gen):
    state[key] = torch.randn(out_ch, in_ch, k, k, generator=gen) * (2.0 / (in_ch * k * k)) ** 0.5


def torchvision_state(depth, seed=0):
    """Random weights under torchvision's key names and shapes for resnet<depth>, fc included."""
    gen = torch.Generator().manual_seed(seed)
    kind, layers = SPECS[depth]
    exp = 1 if kind == "basic" else 4
    state = {}
    _conv(state, "conv1.weight", 64, 3, 7, gen)
    _bn(state, "bn1", 64, gen)
    in_ch = 64
    for li, (width, n) in enumerate(zip((64, 128, 256, 512), layers, strict=True)):
        for b in range(n):
            p = f"layer{li + 1}.{b}"
            stride = 2 if (b == 0 and li > 0) else 1
            if kind == "basic":
                _conv(state, f"{p}.conv1.weight", width, in_ch, 3, gen)
                _conv(state, f"{p}.conv2.weight", width, width, 3, gen)
                _bn(state, f"{p}.bn1", width, gen)
                _bn(state, f"{p}.bn2", width, gen)
            else:
                _conv(state, f"{p}.conv1.weight", width, in_ch, 1, gen)
                _conv(state, f"{p}.conv2.weight", width, width, 3, gen)
                _conv(state, f"{p}.conv3.weight", width * 4, width, 1, gen)
                for i, ch in ((1, width), (2, width), (3, width * 4)):
                    _bn(state, f"{p}.bn{i}", ch, gen)
            if b == 0 and (stride != 1 or in_ch != width * exp):
                _conv(state, f"{p}.downsample.0.weight", width * exp, in_ch, 1, gen)
                _bn(state, f"{p}.downsample.1", width * exp, gen)
            in_ch = width * exp
    state["fc.weight"] = torch.randn(1000, in_ch, generator=gen) * 0.01
    state["fc.bias"] = torch.randn(1000, generator=gen) * 0.01
    return state


def reference_forward(state, depth, x):
    """torchvision's ResNet forward written with functional calls on the raw state_dict (eval mode)."""
    kind, layers = SPECS[depth]

    def bn(t, p):
        return F.batch_norm(t, state[f"{p}.running_mean"], state[f"{p}.running_var"], state[f"{p}.weight"],
                            state[f"{p}.bias"], training=False, eps=1e-5)

    x = F.relu(bn(F.conv2d(x, state["conv1.weight"], stride=2, padding=3), "bn1"))
    feats = [x]
    x = F.max_pool2d(x, 3, stride=2, padding=1)
    for li, n in enumerate(layers):
        for b in range(n):
            p = f"layer{li + 1}.{b}"
            stride = 2 if (b == 0 and li > 0) else 1
            if kind == "basic":
                out = F.relu(bn(F.conv2d(x, state[f"{p}.conv1.weight"], stride=stride, padding=1), f"{p}.bn1"))
                out = bn(F.conv2d(out, state[f"{p}.conv2.weight"], padding=1), f"{p}.bn2")
            else:
                out = F.relu(bn(F.conv2d(x, state[f"{p}.conv1.weight"]), f"{p}.bn1"))
                out = F.relu(bn(F.conv2d(out, state[f"{p}.conv2.weight"], stride=stride, padding=1), f"{p}.bn2"))
                out = bn(F.conv2d(out, state[f"{p}.conv3.weight"]), f"{p}.bn3")
            if f"{p}.downsample.0.weight" in state:
                x = bn(F.conv2d(x, state[f"{p}.downsample.0.weight"], stride=stride), f"{p}.downsample.1")
            x = F.relu(out + x)
        feats.append(x)
    logits = F.linear(x.mean(dim=(2, 3)), state["fc.weight"], state["fc.bias"])
    return feats, logits


@pytest.mark.parametrize("depth", [18, 50])
def test_torchvision_state_dict_loads_strictly_and_matches_reference(depth):
    torch.manual_seed(0)
    state = torchvision_state(depth)
    enc = ResNetEncoder(depth, fc=True, mean=IMAGENET_MEAN, std=IMAGENET_STD)
    enc.load_state_dict(state, strict=True)
    enc.eval()
    x = torch.rand(2, 3, 32, 64)
    normed = (x - torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1)) / torch.tensor(IMAGENET_STD).view(1, 3, 1, 1)
    ref_feats, ref_logits = reference_forward(state, depth, normed)
    with torch.no_grad():
        feats = enc(x)
        logits = enc.classify(x)
    assert [f.shape[1] for f in feats] == enc.num_ch_enc
    assert [f.shape[-2:] for f in feats] == [(16, 32), (8, 16), (4, 8), (2, 4), (1, 2)]
    for got, want in zip(feats, ref_feats, strict=True):
        torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(logits, ref_logits, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("depth", [34, 101])
def test_deeper_variants_have_torchvision_keys_and_shapes(depth):
    want = {k: v.shape for k, v in torchvision_state(depth).items()}
    with torch.device("meta"):  # shapes only: skip allocating and initialising the weights
        got = {k: v.shape for k, v in ResNetEncoder(depth, fc=True).state_dict().items()}
    assert got == want


def test_multi_image_encoder_repeats_conv1_and_matches_single_image_response(tmp_path):
    state = torchvision_state(18)
    path = tmp_path / "resnet18.pth"
    torch.save(state, path)
    single, pair = ResNetEncoder(18), ResNetEncoder(18, num_input_images=2)
    load_torchvision_weights(single, path)  # fc.* is dropped for an encoder without a head
    load_torchvision_weights(pair, path)
    assert pair.conv1.weight.shape == (64, 6, 7, 7)
    torch.testing.assert_close(pair.conv1.weight[:, 3:], state["conv1.weight"] / 2)
    single.eval()
    pair.eval()
    x = torch.rand(1, 3, 32, 64)
    with torch.no_grad():
        # n identical images through weights divided by n give the single-image response
        for a, b in zip(single(x), pair(torch.cat([x, x], 1)), strict=True):
            torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-4)


def test_load_torchvision_weights_errors_name_the_file(tmp_path):
    enc = ResNetEncoder(18)
    with pytest.raises(UserError, match="missing.pth: weights file not found"):
        load_torchvision_weights(enc, tmp_path / "missing.pth")
    wrong = tmp_path / "resnet50.pth"
    torch.save(torchvision_state(50), wrong)
    with pytest.raises(UserError, match="resnet50.pth: does not fit a ResNet-18 encoder"):
        load_torchvision_weights(enc, wrong)
    junk = tmp_path / "junk.pth"
    junk.write_bytes(b"nope")
    with pytest.raises(UserError, match="junk.pth: not a readable state_dict"):
        load_torchvision_weights(enc, junk)
    with pytest.raises(UserError, match="no ResNet-20"):
        ResNetEncoder(20)
