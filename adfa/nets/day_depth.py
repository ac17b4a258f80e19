"""DayDepthModel: the Depth-Net (F_d, G_d) and the Pose-Net (F_p, G_p) of Fig. 2a in one module.

One module so that DistributedDataParallel wraps a single forward. Monodepth2's "separate" pose network:
F_p is a ResNet on the channel-stacked pair with the earlier frame first; the two pairs (t-1, t) and
(t, t+1) go through F_p as one batch of 2B (Monodepth2 runs them one after the other; batched, BatchNorm
sees both pairs together and the convolutions run at twice the batch). With known poses (`config.poses`
"vo" or "ins") there is no Pose-Net: the motion comes with the batch.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn

from adfa.core.errors import UserError
from adfa.core.fileio import load_checkpoint
from adfa.core.run_kinds import DAY_DEPTH
from adfa.geometry.view_synthesis import transformation_from_parameters
from adfa.nets.depth_decoder import ACTIVATIONS, DISPARITY_RANGES, DepthDecoder
from adfa.nets.pose import PoseDecoder
from adfa.nets.resnet import ARCHS, ResNetEncoder, load_torchvision_weights

KNOWN_POSE_SOURCES = ("vo", "ins")  # a day-depth run whose motion came with its frames: no Pose-Net
# What a day-depth run's settings hold besides the architecture: `adfa.train_day.config.TrainDayConfig`'s other
# fields (tests/test_train_day.py checks that the two agree), so that a record of another version is refused.
TRAINING_SETTINGS = frozenset({
    "stop_at_plateau", "select_best", "batch_size", "steps", "epochs", "learning_rate", "poses", "pose_unit_m",
    "ssim_weight", "smoothness_weight", "automask", "augment", "channels_last", "amp", "num_workers", "log_every",
    "checkpoint_every", "keep_checkpoints"})


@dataclass(frozen=True)
class DayDepthArchitecture:
    """What a day-depth run's networks are and how their output reads: built by `TrainDayConfig.architecture`
    for training, and from a run's recorded settings (`from_run_config`) to rebuild them for inference."""

    height: int
    width: int
    encoder_layers: int = 18
    pose_layers: int = 18
    pose_translation_scale: float = 0.01
    pose_zero_init: bool = False
    known_poses: bool = False
    num_scales: int = 4
    activation: str = "elu"
    disparity: str = "monodepth2"
    depth_unit_m: float = 1.0  # metres per predicted depth unit
    pretrained: str = ""  # a torchvision ResNet state_dict for both encoders, read when the networks are built

    @classmethod
    def from_run_config(cls, config: dict[str, Any]) -> DayDepthArchitecture:
        """The architecture recorded in a day-depth run's settings (run.json's `config`), type- and range-checked;
        the pretrained file is not read again (the checkpoint brings the weights)."""
        unknown = sorted(set(config) - {f.name for f in dataclasses.fields(cls)} - TRAINING_SETTINGS)
        if unknown:
            raise UserError(f"settings this version does not know: {', '.join(unknown)}")
        known = config.get("poses") in KNOWN_POSE_SOURCES
        fields = {"height": config.get("height"), "width": config.get("width"),
                  "depth_unit_m": config.get("pose_unit_m", 20.0) if known else 1.0, "known_poses": known}
        fields |= {f.name: config[f.name] for f in dataclasses.fields(cls)
                   if f.name in config and f.name not in fields and f.name != "pretrained"}
        return cls(**fields).validate()

    def validate(self) -> DayDepthArchitecture:
        """Self, after checking each field's type and range; UserError naming the first that is wrong."""
        for f in dataclasses.fields(self):
            value, kind = getattr(self, f.name), {"int": int, "float": (int, float), "bool": bool, "str": str}[f.type]
            if isinstance(value, bool) != (f.type == "bool") or not isinstance(value, kind):
                raise UserError(f"{f.name} {value!r}: expected {f.type}")
        for name, allowed in (("encoder_layers", ARCHS), ("pose_layers", ARCHS), ("activation", ACTIVATIONS),
                              ("disparity", DISPARITY_RANGES)):
            if getattr(self, name) not in allowed:
                raise UserError(f"{name} {getattr(self, name)!r}: choose one of {', '.join(map(str, allowed))}")
        if not 1 <= self.num_scales <= 4 or min(self.height, self.width) < 1 or self.depth_unit_m <= 0:
            raise UserError(f"num_scales {self.num_scales} (1-4), size {self.height}x{self.width} and depth unit "
                            f"{self.depth_unit_m} m (positive) out of range")
        return self


class DayDepthModel(nn.Module):
    def __init__(self, config: DayDepthArchitecture):
        super().__init__()
        self.day_encoder = ResNetEncoder(config.encoder_layers)
        self.depth_decoder = DepthDecoder(self.day_encoder.num_ch_enc, config.num_scales, config.activation)
        self.network_names = ("day_encoder", "depth_decoder")
        if not config.known_poses:
            self.pose_encoder = ResNetEncoder(config.pose_layers, num_input_images=2)
            self.pose_decoder = PoseDecoder(self.pose_encoder.num_ch_enc, config.pose_translation_scale,
                                            config.pose_zero_init)
            self.network_names += ("pose_encoder", "pose_decoder")
        if config.pretrained:
            for name in ("day_encoder", "pose_encoder"):
                if name in self.network_names:
                    load_torchvision_weights(getattr(self, name), config.pretrained)

    def forward(self, colors: torch.Tensor) -> tuple[list[torch.Tensor], torch.Tensor | None]:
        """colors (B, 3, 3, H, W), frames (t, t-1, t+1) -> (sigmoid disparities of frame t per scale,
        T (2, B, 4, 4) mapping frame-t camera points into the frames t-1 and t+1; None with known poses)."""
        target, prev, nxt = colors.unbind(1)
        disps = self.depth_decoder(self.day_encoder(target))
        if "pose_encoder" not in self.network_names:
            return disps, None
        pairs = torch.cat([torch.cat([prev, target], 1), torch.cat([target, nxt], 1)])
        axisangle, translation = self.pose_decoder(self.pose_encoder(pairs))
        axisangle, translation = axisangle.float(), translation.float()
        b = target.shape[0]
        # the pair (t-1, t) predicts the motion t-1 -> t; its inverse maps frame t into frame t-1
        to_prev = transformation_from_parameters(axisangle[:b], translation[:b], invert=True)
        to_next = transformation_from_parameters(axisangle[b:], translation[b:])
        return disps, torch.stack([to_prev, to_next])


def fit_networks(state: dict[str, Any], model: nn.Module, where: Path) -> None:
    """Load the model's networks from a checkpoint's `state` (strict); UserError naming what does not fit."""
    for name in model.network_names:
        if name not in state:
            raise UserError(f"{where}: checkpoint has no {name!r} weights")
        try:
            getattr(model, name).load_state_dict(state[name], strict=True)
        except RuntimeError as err:
            raise UserError(f"{where}: the {name} weights do not fit the configured architecture: {err}") from None


def load_networks(path: Path, model: nn.Module, map_location: str = "cpu") -> None:
    """Load the model's networks from the checkpoint file `path`."""
    state, _ = load_checkpoint(path, DAY_DEPTH, map_location=map_location)
    fit_networks(state, model, path)
