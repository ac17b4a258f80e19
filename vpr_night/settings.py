"""Place-recognition settings and their profiles (tiny: tests, demo: the 2-core CPU, reference: the reference
study, paper: Sec. 4.1)."""

from __future__ import annotations

from dataclasses import dataclass

from adfa.core.config import profile_table, require_at_least, require_positive, require_size


@dataclass(frozen=True)
class VPRConfig:
    height: int = 64          # every method sees the same image size (the paper: 256x512 for all)
    width: int = 128
    spacing_m: float = 2.0    # GPS-uniform sampling of both traverses (paper Sec. 4.1)
    first_n: int | None = None  # the paper keeps the first 6000 frames before sampling
    batch_size: int = 8
    top_k: int = 20           # enough ranks for recall@20

    @property
    def size(self) -> tuple[int, int]:
        """(H, W) every method describes."""
        return self.height, self.width

    def validate(self) -> VPRConfig:
        """Self, after checking the settings; UserError naming the first that does not fit."""
        require_size("image size", self.size)
        require_positive(self, "spacing_m")
        require_at_least(self, 1, "first_n", "batch_size", "top_k")
        return self


# vpr_night.studies.profiles checks that each profile's size is the one its depth models train at (the tiny town's
# image size for the tiny profile, whose day model trains at 64x64)
PROFILES = profile_table(
    tiny=VPRConfig(height=64, width=128, batch_size=4),
    demo=VPRConfig(height=64, width=128, batch_size=8),
    reference=VPRConfig(height=64, width=128, batch_size=16),
    paper=VPRConfig(height=256, width=512, first_n=6000, batch_size=16),
)
