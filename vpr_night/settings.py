"""Place-recognition settings and their profiles (tiny: tests, demo: the 2-core CPU, reference: the reference
study, paper: Sec. 4.1)."""

from __future__ import annotations

from dataclasses import dataclass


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


PROFILES = {
    "tiny": VPRConfig(height=64, width=128, batch_size=4),   # the tiny town's image size
    # the demo's depth models train at 64x128 (adfa.train_day PROFILES["demo"])
    "demo": VPRConfig(height=64, width=128, batch_size=8),
    "reference": VPRConfig(height=64, width=128, batch_size=16),
    "paper": VPRConfig(height=256, width=512, first_n=6000, batch_size=16),
}
