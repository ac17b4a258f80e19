"""`Obj-C5`: ResNet50 trained for object recognition (torchvision format), its layer4 ("conv5") map.

Input normalisation is ImageNet's (torchvision classifiers). Without a weights file the network keeps
torchvision's random initialisation; the caller reports which one it used.
"""

from __future__ import annotations

from pathlib import Path

from adfa.nets.resnet import IMAGENET_MEAN, IMAGENET_STD, ResNetEncoder, load_torchvision_weights


def resnet50_encoder(weights: str | Path | None = None) -> tuple[ResNetEncoder, str]:
    """(encoder, weights source): ResNet50 conv1..layer4 with ImageNet normalisation, weights loaded strictly."""
    encoder = ResNetEncoder(50, mean=IMAGENET_MEAN, std=IMAGENET_STD)
    if weights is None:
        return encoder.eval(), "random init"
    load_torchvision_weights(encoder, weights)
    return encoder.eval(), f"torchvision file {Path(weights).name}"
