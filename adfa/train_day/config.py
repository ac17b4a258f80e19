"""Settings of the day depth training and their named profiles (tiny, demo, paper)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from adfa.cli_tools import UserError
from adfa.nets.depth_decoder import ACTIVATIONS, DISPARITY_RANGES
from adfa.nets.resnet import ARCHS

KIND = "day-depth"


@dataclass(frozen=True)
class TrainDayConfig:
    height: int = 64
    width: int = 128
    batch_size: int = 8  # over all processes together
    steps: int = 0  # 0: `epochs` passes over the training set
    epochs: int = 1
    learning_rate: float = 1e-4  # halved at 3/5 and again at 4/5 of the steps (paper Sec. 4.2)
    encoder_layers: int = 18
    pose_layers: int = 18
    pose_translation_scale: float = 0.01  # Monodepth2 scales the pose head's output by 0.01
    pose_zero_init: bool = False  # start the pose head's last layer at zero (no motion); Monodepth2: random
    num_scales: int = 4
    ssim_weight: float = 0.85
    smoothness_weight: float = 1e-3
    automask: bool = True
    activation: str = "elu"  # Monodepth2; "leaky_relu" is the paper's variant
    disparity: str = "monodepth2"  # depths 0.1-100; "width30" is the paper's variant
    pretrained: str = ""  # a local torchvision ResNet state_dict for both encoders; "" trains from scratch
    augment: bool = True
    channels_last: bool = True
    amp: bool = True  # bfloat16 autocast of the networks, on CUDA only
    num_workers: int = 0
    log_every: int = 10
    checkpoint_every: int = 100
    keep_checkpoints: int = 2

    def validate(self) -> TrainDayConfig:
        """Self, after checking the settings fit together; UserError naming the first that does not."""
        if self.height % 32 or self.width % 32 or min(self.height, self.width) < 64:
            raise UserError(f"image size {self.height}x{self.width}: height and width must be multiples of 32, "
                            "at least 64")
        for name, value, allowed in (("encoder_layers", self.encoder_layers, ARCHS),
                                     ("pose_layers", self.pose_layers, ARCHS),
                                     ("activation", self.activation, ACTIVATIONS),
                                     ("disparity", self.disparity, DISPARITY_RANGES)):
            if value not in allowed:
                raise UserError(f"{name} {value!r}: choose one of {', '.join(map(str, allowed))}")
        if not 1 <= self.num_scales <= 4:
            raise UserError(f"num_scales {self.num_scales}: choose 1-4")
        for name in ("batch_size", "epochs", "log_every", "checkpoint_every", "keep_checkpoints"):
            if getattr(self, name) < 1:
                raise UserError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.pretrained and not Path(self.pretrained).expanduser().is_file():
            raise UserError(f"{self.pretrained}: weights file not found (pretrained weights are read from a local "
                            "torchvision ResNet state_dict; nothing is downloaded)")
        if not self.learning_rate > 0 or not self.pose_translation_scale > 0 or not self.smoothness_weight >= 0:
            raise UserError(f"learning_rate {self.learning_rate} and pose_translation_scale "
                            f"{self.pose_translation_scale} must be positive, smoothness_weight "
                            f"{self.smoothness_weight} at least 0")
        if self.steps < 0:
            raise UserError(f"steps must be positive (or 0 for `epochs` passes), got {self.steps}")
        return self


PROFILES = {
    "tiny": TrainDayConfig(height=64, width=64, batch_size=2, steps=4, log_every=1, checkpoint_every=4),
    # 64x128 on a 2-core CPU: one stage of the 20-minute demo. From random weights in 300 steps (no ImageNet
    # weights offline) Monodepth2's 0.01 pose scale leaves the translation tiny and pins the disparities at
    # their bound; scale 0.1 learns depth. Adam stays at 1e-4: 3e-4 gave day-test 0.46 once (vs 0.53) but no
    # depth (0.58-0.79) in its three other runs, 1e-3 in every run (docs/results/day-depth.md)
    "demo": TrainDayConfig(height=64, width=128, batch_size=8, steps=300, pose_translation_scale=0.1,
                           log_every=10, checkpoint_every=50),
    # the paper (Sec. 4.1-4.2): 256x512, ResNet18, 40 epochs; Monodepth2's batch size 12
    "paper": TrainDayConfig(height=256, width=512, batch_size=12, epochs=40, log_every=50, checkpoint_every=2000,
                            num_workers=8),
}
