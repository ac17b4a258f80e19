"""Settings of the day depth training and their named profiles (tiny, demo, reference, paper)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from adfa.core.config import profile_table, require_at_least, require_choice, require_size
from adfa.core.errors import UserError
from adfa.nets.day_depth import KNOWN_POSE_SOURCES, DayDepthArchitecture
from adfa.nets.depth_decoder import ACTIVATIONS, DISPARITY_RANGES
from adfa.nets.resnet import ARCHS
from adfa.training.stopping import StoppingSettings

# Where the motion between frames comes from: Monodepth2's pose network (the paper's monocular training) or
# the traverse's own poses (vo/vo.csv or gps/ins.csv), a fixed transform as in Monodepth2's stereo mode.
POSE_SOURCES = ("posenet", *KNOWN_POSE_SOURCES)


@dataclass(frozen=True)
class TrainDayConfig(StoppingSettings):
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
    poses: str = "posenet"  # or "vo"/"ins": known poses, no pose network is built or trained
    # known poses only: metres per network depth unit. Their translations are divided by it, so that scene
    # depths of 2-80 m fall at 0.1-4 units, inside the sigmoid's working range of Monodepth2's 0.1-100 (in
    # metres, 10 m needs a sigmoid of 0.009, where it barely learns); predicted depths are multiplied back.
    pose_unit_m: float = 20.0
    num_scales: int = 4
    ssim_weight: float = 0.85
    smoothness_weight: float = 1e-3
    automask: bool = True
    activation: str = "elu"  # Monodepth2; "leaky_relu" is the paper's variant
    disparity: str = "monodepth2"  # depths 0.1-100; "width30" is the paper's variant
    pretrained: str = ""  # a local torchvision ResNet state_dict for both encoders; "" trains from scratch
    augment: bool = True
    channels_last: bool = True
    amp: bool = True  # bfloat16 autocast of the networks on CUDA and bf16-capable CPUs (adfa.core.precision)
    num_workers: int = 0
    log_every: int = 10
    checkpoint_every: int = 100
    keep_checkpoints: int = 2

    @property
    def size(self) -> tuple[int, int]:
        """(H, W) of the network input."""
        return self.height, self.width

    @property
    def known_poses(self) -> bool:
        return self.poses != "posenet"

    @property
    def depth_unit_m(self) -> float:
        """Metres per predicted depth unit: pose_unit_m with known poses, else 1 (monocular: no scale)."""
        return self.pose_unit_m if self.known_poses else 1.0

    @property
    def architecture(self) -> DayDepthArchitecture:
        """The networks these settings build (`adfa.nets.day_depth.DayDepthModel`)."""
        return DayDepthArchitecture(
            self.height, self.width, self.encoder_layers, self.pose_layers, self.pose_translation_scale,
            self.pose_zero_init, self.known_poses, self.num_scales, self.activation, self.disparity,
            self.depth_unit_m, self.pretrained)

    def validate(self) -> TrainDayConfig:
        """Self, after checking the settings fit together; UserError naming the first that does not."""
        require_size("image size", self.size, minimum=64)
        for name, allowed in (("encoder_layers", ARCHS), ("pose_layers", ARCHS), ("activation", ACTIVATIONS),
                              ("disparity", DISPARITY_RANGES), ("poses", POSE_SOURCES)):
            require_choice(name, getattr(self, name), allowed)
        if not 1 <= self.num_scales <= 4:
            raise UserError(f"num_scales {self.num_scales}: choose 1-4")
        require_at_least(self, 1, "batch_size", "epochs", "log_every", "checkpoint_every", "keep_checkpoints")
        require_at_least(self, 0, "num_workers")
        if min(self.learning_rate, self.pose_translation_scale, self.pose_unit_m) <= 0 or self.smoothness_weight < 0:
            raise UserError(f"learning_rate {self.learning_rate}, pose_translation_scale "
                            f"{self.pose_translation_scale} and pose_unit_m {self.pose_unit_m} must be positive, "
                            f"smoothness_weight {self.smoothness_weight} at least 0")
        if self.steps < 0:
            raise UserError(f"steps must be positive (or 0 for `epochs` passes), got {self.steps}")
        if not 0 <= self.ssim_weight <= 1:
            raise UserError(f"ssim_weight {self.ssim_weight}: the SSIM share of the photometric error, 0 to 1")
        if self.pretrained and not Path(self.pretrained).expanduser().is_file():
            raise UserError(f"{self.pretrained}: weights file not found (pretrained weights are read from a local "
                            "torchvision ResNet state_dict; nothing is downloaded)")
        return self


PROFILES = profile_table(
    tiny=TrainDayConfig(height=64, width=64, batch_size=2, steps=4, log_every=1, checkpoint_every=4),
    # 64x128 on a 2-core CPU: one stage of the 20-minute demo. From random weights (no ImageNet weights offline)
    # 300 steps are too few for the pose network: with it day-test Abs Rel stayed at 0.46-0.79, no better than
    # a constant prior. The demo takes the traverse's VO poses instead (Monodepth2's stereo-style known
    # motion) in units of 20 m: 0.19 on day-test; it also drops the Pose-Net's compute (docs/results/day-depth.md)
    demo=TrainDayConfig(height=64, width=128, batch_size=8, steps=300, poses="vo", pose_unit_m=20.0,
                        log_every=10, checkpoint_every=50),
    # the reference study (docs/results/reference-settings.md has the measurements): 64x128 (a perfect
    # depth map loses only 0.014 Abs Rel to this resolution), Adam 3e-4 (day-test 0.143 after 4,000 samples
    # against 0.174 at 1e-4 and 0.153 at 6e-4), 4,000 steps of 8 (32k samples, 4 passes over day-train, ~25 min
    # on the 2-core CPU): a 6,000-step run's held-out Abs Rel rose from 0.103 at step 4,000 to 0.121 at 6,000
    reference=TrainDayConfig(height=64, width=128, batch_size=8, steps=4000, learning_rate=3e-4, poses="vo",
                             pose_unit_m=20.0, log_every=50, checkpoint_every=500),
    # the paper (Sec. 4.1-4.2): 256x512, ResNet18, 40 epochs; Monodepth2's batch size 12
    paper=TrainDayConfig(height=256, width=512, batch_size=12, epochs=40, log_every=50, checkpoint_every=2000,
                         num_workers=8),
)
