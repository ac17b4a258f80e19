"""`Sem-C5`: the ResNet101 encoder of RefineNet (Lin et al., CVPR 2017), its layer4 ("conv5") map.

Weights from a local file in either format:
- torchvision ResNet101 (`conv1`, `bn1`, `layer1..4`, `fc`);
- light-weight RefineNet (DrSleep/light-weight-refinenet `rf_lw101`): the same encoder names at the top
  level beside the decoder (`p_ims1d2_outl1_dimred`, `mflow_conv_g*`, `adapt_stage*`, `clf_conv`), possibly
  saved under `model`/`segmenter`/`state_dict` and with DataParallel's `module.` prefix.
The decoder is dropped; the encoder must load completely (strict). RefineNet-101 Cityscapes weights exist
only for MATLAB (the LoST paper's), so the PyTorch formats above are what can be loaded here.
ImageNet normalisation, as both weight sources were trained with it.
"""

from __future__ import annotations

from pathlib import Path

import torch

from adfa.core.errors import UserError
from adfa.core.fileio import read_torch_file
from adfa.nets.resnet import IMAGENET_MEAN, IMAGENET_STD, ResNetEncoder

_ENCODER_PREFIXES = ("conv1.", "bn1.", "layer1.", "layer2.", "layer3.", "layer4.")
_WRAPPERS = ("state_dict", "model", "segmenter")


def refinenet_encoder_state(checkpoint: object, path: Path) -> tuple[dict[str, torch.Tensor], str]:
    """The ResNet101 encoder's state_dict inside a torchvision or LW-RefineNet checkpoint, and its format."""
    state = checkpoint
    for wrapper in _WRAPPERS:
        if isinstance(state, dict) and isinstance(state.get(wrapper), dict):
            state = state[wrapper]
    if not isinstance(state, dict) or not state:
        raise UserError(f"{path}: no state_dict inside")
    state = {k.removeprefix("module."): v for k, v in state.items()}
    encoder = {k: v for k, v in state.items() if k.startswith(_ENCODER_PREFIXES)}
    if not encoder:
        raise UserError(f"{path}: no ResNet encoder keys (conv1., layer1. ...) found")
    fmt = "light-weight-refinenet" if any(k.startswith("mflow_conv_g") for k in state) else "torchvision"
    return encoder, fmt


def resnet101_encoder(weights: str | Path | None = None) -> tuple[ResNetEncoder, str]:
    """(encoder, weights source) for Sem-C5; random (torchvision) initialisation without a file."""
    encoder = ResNetEncoder(101, mean=IMAGENET_MEAN, std=IMAGENET_STD)
    if weights is None:
        return encoder.eval(), "random init"
    path = Path(weights)
    checkpoint = read_torch_file(path, "RefineNet/ResNet101 weights file not found (nothing is downloaded at run "
                                 "time)")
    state, fmt = refinenet_encoder_state(checkpoint, path)
    try:
        encoder.load_state_dict(state, strict=True)
    except RuntimeError as err:
        raise UserError(f"{path}: does not fit a ResNet101 encoder: {err}") from None
    return encoder.eval(), f"{fmt} file {path.name}"
