"""VGG16's convolutional part with torchvision's module names (`features.N`), cut at conv5_3.

torchvision's `vgg16().features` is a Sequential of 31 modules; conv5_3 is `features.28`. NetVLAD
(Arandjelovic et al. 2016, Sec. 4) crops the network at conv5_3 before its ReLU, and so do Nanne's
pytorch-NetVlad and Patch-NetVLAD (`features[:-2]`): this module holds exactly `features.0..28`, so a
torchvision state_dict loads with the classifier and the two dropped modules left out, and a
Patch-NetVLAD checkpoint's `encoder.0..28` loads under the same indices.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from adfa.core.errors import UserError
from adfa.core.fileio import read_torch_file

# torchvision's configuration "D" (VGG16); "M" is a 2x2 max-pool.
_CFG = (64, 64, "M", 128, 128, "M", 256, 256, 256, "M", 512, 512, 512, "M", 512, 512, 512)
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
CONV5_CHANNELS = 512
FIRST_CONV5 = 24  # features.24 is conv5_1: Patch-NetVLAD trains conv5_1..conv5_3 only


def vgg16_conv5_layers() -> list[nn.Module]:
    """features.0..28: conv1_1 ... conv5_3 (no final ReLU and max-pool), initialised as torchvision's VGG
    (He normal, fan-out, zero bias). With torch's default conv init the activations shrink layer by layer
    until the biases dominate: random-init conv5 features are then nearly the same for every image and
    NetVLAD's triplet loss sits at its margin."""
    layers: list[nn.Module] = []
    in_ch = 3
    for v in _CFG:
        if v == "M":
            layers.append(nn.MaxPool2d(2, 2))
        else:
            conv = nn.Conv2d(in_ch, v, 3, padding=1)
            nn.init.kaiming_normal_(conv.weight, mode="fan_out", nonlinearity="relu")
            nn.init.zeros_(conv.bias)
            layers += [conv, nn.ReLU(inplace=True)]
            in_ch = v
    return layers[:-1]


class VGG16Conv5(nn.Module):
    """images (B, 3, H, W) in [0, 1] -> conv5_3 before ReLU (B, 512, H/16, W/16); ImageNet normalisation."""

    def __init__(self):
        super().__init__()
        self.features = nn.Sequential(*vgg16_conv5_layers())
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.features((images - self.mean) / self.std)


def load_vgg16_weights(model: VGG16Conv5, path: str | Path) -> None:
    """Load torchvision VGG16 weights (`features.N`, classifier ignored) from a local file, strictly."""
    path = Path(path)
    state = read_torch_file(path, "VGG16 weights file not found (nothing is downloaded at run time)", "state_dict")
    if not isinstance(state, dict) or not any(k.startswith("features.") for k in state):
        raise UserError(f"{path}: not a torchvision VGG16 state_dict (no features.N keys)")
    state = {k: v for k, v in state.items() if k.startswith("features.")}
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as err:
        raise UserError(f"{path}: does not fit VGG16 conv1_1..conv5_3: {err}") from None
