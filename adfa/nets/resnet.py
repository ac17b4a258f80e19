"""ResNet-18/34/50/101 encoders with torchvision's module names (F_d, F_n and the pose encoder F_p).

The module tree matches `torchvision.models.resnet` key for key (conv1, bn1, relu, maxpool, layer1..layer4,
BasicBlock/Bottleneck with conv1..conv3, bn1..bn3, downsample.0/.1, and avgpool/fc when `fc=True`), so a
torchvision state_dict loads with `strict=True` and gives the same outputs. `forward` returns the five
stage maps [conv1 (after ReLU), layer1, layer2, layer3, layer4]: the paper's cnv-1..cnv-5 (Sec. 3.1).

Input normalisation lives in the encoder, as in Monodepth2 ((x - 0.45) / 0.225 by default; pass the
ImageNet mean and std for torchvision classifiers). Its constants are non-persistent buffers, so they follow
`.to(device)` but stay out of the state_dict.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from adfa.core.errors import UserError
from adfa.core.fileio import read_torch_file

MONODEPTH2_MEAN = (0.45, 0.45, 0.45)
MONODEPTH2_STD = (0.225, 0.225, 0.225)
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def _conv3x3(in_ch: int, out_ch: int, stride: int = 1) -> nn.Conv2d:
    return nn.Conv2d(in_ch, out_ch, 3, stride=stride, padding=1, bias=False)


def _conv1x1(in_ch: int, out_ch: int, stride: int = 1) -> nn.Conv2d:
    return nn.Conv2d(in_ch, out_ch, 1, stride=stride, bias=False)


class BasicBlock(nn.Module):
    """Two 3x3 convolutions with an identity (or 1x1-projected) shortcut: ResNet-18/34."""

    expansion = 1

    def __init__(self, in_ch: int, width: int, stride: int = 1, downsample: nn.Module | None = None):
        super().__init__()
        self.conv1 = _conv3x3(in_ch, width, stride)
        self.bn1 = nn.BatchNorm2d(width)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = _conv3x3(width, width)
        self.bn2 = nn.BatchNorm2d(width)
        self.downsample = downsample

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + identity)


class Bottleneck(nn.Module):
    """1x1 reduce, 3x3 (carrying the stride, torchvision's "v1.5"), 1x1 expand by 4: ResNet-50/101."""

    expansion = 4

    def __init__(self, in_ch: int, width: int, stride: int = 1, downsample: nn.Module | None = None):
        super().__init__()
        self.conv1 = _conv1x1(in_ch, width)
        self.bn1 = nn.BatchNorm2d(width)
        self.conv2 = _conv3x3(width, width, stride)
        self.bn2 = nn.BatchNorm2d(width)
        self.conv3 = _conv1x1(width, width * self.expansion)
        self.bn3 = nn.BatchNorm2d(width * self.expansion)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = downsample

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.relu(self.bn2(self.conv2(out)))
        out = self.bn3(self.conv3(out))
        return self.relu(out + identity)


ARCHS: dict[int, tuple[type[nn.Module], tuple[int, int, int, int]]] = {
    18: (BasicBlock, (2, 2, 2, 2)),
    34: (BasicBlock, (3, 4, 6, 3)),
    50: (Bottleneck, (3, 4, 6, 3)),
    101: (Bottleneck, (3, 4, 23, 3)),
}


class ResNetEncoder(nn.Module):
    """A ResNet of `depth` layers taking `num_input_images` RGB images stacked on the channel axis.

    `num_ch_enc` lists the channels of the five returned maps (strides 2, 4, 8, 16, 32).
    With `fc=True` the classifier head (avgpool, fc) exists too, for full torchvision state_dicts.
    """

    def __init__(self, depth: int = 18, num_input_images: int = 1, fc: bool = False, num_classes: int = 1000,
                 mean: tuple[float, float, float] = MONODEPTH2_MEAN, std: tuple[float, float, float] = MONODEPTH2_STD):
        super().__init__()
        if depth not in ARCHS:
            raise UserError(f"no ResNet-{depth}; choose one of {', '.join(map(str, ARCHS))}")
        if num_input_images < 1:
            raise UserError(f"num_input_images must be at least 1, got {num_input_images}")
        block, layers = ARCHS[depth]
        self.depth = depth
        self.num_input_images = num_input_images
        self.register_buffer("mean", torch.tensor(mean * num_input_images).view(1, -1, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(std * num_input_images).view(1, -1, 1, 1), persistent=False)

        self.conv1 = nn.Conv2d(3 * num_input_images, 64, 7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, stride=2, padding=1)
        in_ch = 64
        for i, (width, blocks) in enumerate(zip((64, 128, 256, 512), layers, strict=True)):
            stride = 1 if i == 0 else 2
            downsample = None
            if stride != 1 or in_ch != width * block.expansion:
                downsample = nn.Sequential(_conv1x1(in_ch, width * block.expansion, stride),
                                           nn.BatchNorm2d(width * block.expansion))
            stage = [block(in_ch, width, stride, downsample)]
            in_ch = width * block.expansion
            stage += [block(in_ch, width) for _ in range(blocks - 1)]
            setattr(self, f"layer{i + 1}", nn.Sequential(*stage))
        self.num_ch_enc = [64] + [w * block.expansion for w in (64, 128, 256, 512)]
        if fc:
            self.avgpool = nn.AdaptiveAvgPool2d((1, 1))
            self.fc = nn.Linear(in_ch, num_classes)
        self._init_weights()

    def _init_weights(self) -> None:
        """torchvision's initialisation: Kaiming-normal (fan_out) convolutions, unit BN scale, zero shift."""
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)

    def forward(self, images: torch.Tensor) -> list[torch.Tensor]:
        """images (B, 3 * num_input_images, H, W) in [0, 1] -> [cnv-1, ..., cnv-5]."""
        x = (images - self.mean) / self.std
        features = [self.relu(self.bn1(self.conv1(x)))]
        x = self.maxpool(features[0])
        for layer in (self.layer1, self.layer2, self.layer3, self.layer4):
            x = layer(x)
            features.append(x)
        return features

    def classify(self, images: torch.Tensor) -> torch.Tensor:
        """Class logits through avgpool + fc (only with `fc=True`), as torchvision's `forward`."""
        if not hasattr(self, "fc"):
            raise RuntimeError("this encoder was built without the classifier head (fc=False)")
        return self.fc(torch.flatten(self.avgpool(self(images)[-1]), 1))


def adapt_torchvision_state(encoder: ResNetEncoder, state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Fit a single-image torchvision state_dict to `encoder`: drop the classifier where the encoder has
    none, and for a multi-image encoder repeat conv1's weights over the inputs divided by their number
    (Monodepth2's way, so the response to n identical images equals the pretrained one)."""
    state = dict(state)
    if not hasattr(encoder, "fc"):
        state = {k: v for k, v in state.items() if not k.startswith("fc.")}
    n = encoder.num_input_images
    if n > 1 and "conv1.weight" in state and state["conv1.weight"].shape[1] == 3:
        state["conv1.weight"] = torch.cat([state["conv1.weight"]] * n, dim=1) / n
    return state


def unwrap_monodepth2_encoder(state: dict) -> dict:
    """The torchvision ResNet state_dict inside a Monodepth2 `encoder.pth` (its weights under `encoder.`, beside
    the `height`, `width` and `use_stereo` entries); any other dict as it is."""
    if "height" in state and any(str(k).startswith("encoder.") for k in state):
        return {k[len("encoder."):]: v for k, v in state.items() if k.startswith("encoder.")}
    return state


def load_torchvision_weights(encoder: ResNetEncoder, path: str | Path) -> None:
    """Load a torchvision ResNet state_dict, or the encoder of a Monodepth2 `encoder.pth`, from a local file
    (never downloads) with strict key checks."""
    path = Path(path)
    state = read_torch_file(path, f"weights file not found (download torchvision's resnet{encoder.depth} "
                            "weights yourself; nothing is fetched at run time)", "state_dict")
    if isinstance(state, dict):
        state = unwrap_monodepth2_encoder(state)
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise UserError(f"{path}: not a plain state_dict of tensors")
    state = adapt_torchvision_state(encoder, state)
    try:
        encoder.load_state_dict(state, strict=True)
    except RuntimeError as err:
        raise UserError(f"{path}: does not fit a ResNet-{encoder.depth} encoder: {err}") from None
