"""Settings of the night-encoder adaptation and their named profiles."""

from __future__ import annotations

from dataclasses import dataclass

from adfa.core.config import profile_table, require_at_least, require_betas, require_choice, require_positive
from adfa.core.errors import UserError
from adfa.losses.adversarial import PATCH_REDUCTIONS
from adfa.training.stopping import StoppingSettings

OBJECTIVES = ("adversarial", "paired")
NUM_STAGES = 5  # the ResNet encoder's stages cnv-1..cnv-5


@dataclass(frozen=True)
class NightConfig(StoppingSettings):
    # "adversarial": ADFA, equation (3). "paired": the paired-feature reference on a night traverse's day twin
    # (adfa.train_night.paired), an upper bound of the adaptation, not the paper's method.
    objective: str = "adversarial"
    adapt_stages: tuple[int, ...] = (3, 4, 5)  # the paper's best: without cnv-1,2 (Table 2)
    steps: int = 400
    batch_size: int = 8
    # The paper (Sec. 4.2) gives Adam at 1e-4, halved at 3/5 and 4/5 of the steps, for "the network", and no
    # setting of the adversarial game. The D_i keep 1e-4; F_n moves ten times slower, with the betas of
    # pix2pix/CycleGAN's adversarial training. Measured on the demo town (docs/results/night-depth.md): with
    # 1e-4 and Monodepth2's betas (0.9, 0.999) for both, F_n chases the D_i and night Abs Rel lands at
    # 0.277-0.363 over three seeds (the day model: 0.292); with these, seeds 0-2 give 0.253-0.266.
    lr: float = 1e-4
    night_lr: float | None = 1e-5  # F_n's rate (None: `lr`), on the same schedule
    betas: tuple[float, float] = (0.5, 0.999)
    patch_reduction: str = "mean"  # see adfa.losses.adversarial for why not the paper's sum
    disc_max_width: int = 256
    # F_n's BatchNorm in eval mode keeps F_d's statistics, so F_n = F_d exactly at the start and only the
    # adversarial loss moves it (the paper's reading). True: BatchNorm follows the night batches (train mode).
    # A 60-step day model on the tiny town gave night-test Abs Rel 0.552 (False) vs 0.625 (True), day 0.576.
    adapt_bn: bool = False
    amp: bool = True  # bfloat16 autocast of the networks on CUDA and bf16-capable CPUs (adfa.core.precision)
    log_every: int = 10
    checkpoint_every: int = 100
    keep_checkpoints: int = 1  # the newest checkpoints kept (adfa.core.runs)
    collapse_accuracy: float = 0.99  # a D_i this accurate ...
    collapse_patience: int = 3  # ... for this many log intervals in a row has collapsed F_n's gradient
    num_workers: int = 0

    def validate(self) -> NightConfig:
        """Self, after checking the settings; UserError naming the first that does not fit."""
        require_choice("objective", self.objective, OBJECTIVES)
        if not self.adapt_stages or list(self.adapt_stages) != sorted(set(self.adapt_stages)) \
                or not all(1 <= s <= NUM_STAGES for s in self.adapt_stages):
            raise UserError(f"adapt_stages {self.adapt_stages}: stages numbered 1..{NUM_STAGES} (cnv-1..cnv-5), "
                            "sorted, each once")
        require_choice("patch_reduction", self.patch_reduction, PATCH_REDUCTIONS)
        require_at_least(self, 1, "steps", "batch_size", "disc_max_width", "log_every", "checkpoint_every",
                         "keep_checkpoints", "collapse_patience")
        require_at_least(self, 0, "num_workers")
        require_positive(self, "lr", "night_lr")
        require_betas(self.betas)
        if not 0.5 < self.collapse_accuracy <= 1:
            raise UserError(f"collapse_accuracy {self.collapse_accuracy}: a discriminator's accuracy, above 0.5 "
                            "(chance) and at most 1")
        return self


def night_rate(config: NightConfig) -> float:
    """F_n's initial learning rate: `night_lr`, else the D_i's `lr`."""
    return config.lr if config.night_lr is None else config.night_lr


PROFILES = profile_table(
    tiny=NightConfig(steps=4, batch_size=2, log_every=2, checkpoint_every=2, disc_max_width=32,
                     collapse_patience=1),
    # a few minutes of the 2-core CPU at 64x128
    demo=NightConfig(steps=400, batch_size=8, log_every=10, checkpoint_every=100),
    # the demo's game, 20x longer: 8,000 steps of 8 (~25 min); a 4,000-step run's night-test Abs Rel still fell
    # at its end, 0.2418 (the day model) -> 0.1918 (step 2,000) -> 0.1789 (docs/results/reference-settings.md)
    reference=NightConfig(steps=8000, batch_size=8, log_every=50, checkpoint_every=500),
    # 40 epochs of ~20k night images (Sec. 4.1-4.2) at Monodepth2's batch size 12
    paper=NightConfig(steps=66_000, batch_size=12, log_every=50, checkpoint_every=2000, num_workers=4),
)
