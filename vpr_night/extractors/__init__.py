"""Descriptor extractors, found by name (hloc's way): `vpr_night.extractors.<name>.Extractor`.

An extractor maps images (B, 3, H, W) in [0, 1] of one domain ("day" references or "night" queries) to
descriptors (B, D); `weights` says where its weights came from (every table and legend shows it),
`fingerprint()` identifies them for the descriptor cache and `crop` is the crop preset its model was trained on
(frames are cut to it before they are resized; None: whole frames).
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

DOMAINS = ("day", "night")


@dataclasses.dataclass
class Context:
    """What extractors may need beyond their configuration."""

    device: str = "cpu"
    weights: dict[str, Path] = dataclasses.field(default_factory=dict)  # "nv", "obj-c5", "sem-c5", "vgg16"
    day_model: Path | None = None      # a day-depth run (F_d)
    night_model: Path | None = None    # a night-encoder run (F_n)
    workdir: Path = Path("runs/vpr")   # where baselines trained here are kept
    profile: str = "demo"
    size: tuple[int, int] = (64, 128)  # (H, W) every method describes
    train_frames: Callable[[], Any] | None = None  # [day-train Frames, ...], for NetVLAD without a weights file


class BaseExtractor:
    """Subclasses set `self.weights` and implement `features(images, domain)`.

    The networks run under bfloat16 autocast where the device multiplies bf16 natively (adfa.precision;
    `VPR_NIGHT_BF16=0` turns it off), and then on channels-last images (on CPU 1.2-1.4x faster in bf16, but
    1.3x slower in fp32); descriptors are flattened and L2-normalised in float32.
    The precision is part of the configuration, so cached descriptors of the other precision are not reused.
    """

    weights: str = ""
    crop: str | None = None

    def __init__(self, conf: dict[str, Any], ctx: Context):
        from adfa.precision import bf16_supported

        self.conf = {**conf, "precision": "bf16" if bf16_supported(ctx.device) else "fp32"}
        self.ctx = ctx

    def fingerprint(self) -> dict[str, Any]:
        return {"weights": self.weights}

    def features(self, images, domain: str):
        raise NotImplementedError

    def __call__(self, images, domain: str):
        import torch
        import torch.nn.functional as F

        from adfa.precision import autocast

        if domain not in DOMAINS:
            raise ValueError(f"domain must be one of {DOMAINS}, got {domain!r}")
        bf16 = self.conf["precision"] == "bf16"
        layout = torch.channels_last if bf16 else torch.contiguous_format
        with torch.inference_mode():
            with autocast(bf16, self.ctx.device):
                out = self.features(images.to(self.ctx.device, memory_format=layout), domain)
            out = out.flatten(1).float()
            if self.conf.get("normalize", "l2") == "l2":
                out = F.normalize(out, dim=1)
        return out.cpu()


def file_fingerprint(path: Path) -> str:
    from vpr_night.store import file_digest

    return f"{path.name}:{file_digest(path)}"


def get_extractor(name: str) -> type[BaseExtractor]:
    module = importlib.import_module(f"{__name__}.{name}")
    return module.Extractor
