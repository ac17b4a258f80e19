"""Descriptor extractors, found by name (hloc's way): `vpr_night.extractors.<name>.Extractor`.

An extractor maps images (B, 3, H, W) in [0, 1] of one domain ("day" references or "night" queries) to
descriptors (B, D); `weights` says where its weights came from (every table and legend shows it),
`fingerprint()` identifies them for the descriptor cache and `crop` is the crop preset its model was trained on
(frames are cut to it before they are resized; None: whole frames). Its settings are its class's `default_conf`
merged with the caller's conf, checked once by `merge_conf` (unknown keys, `choices`, types).
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
from collections.abc import Callable
from pathlib import Path
from typing import Any

from adfa.core.errors import UserError

DOMAINS = ("day", "night")
# the settings every extractor has: its module, the method's name and display label, the descriptor norm
COMMON_CONF: dict[str, Any] = {"extractor": "", "method": "", "label": "", "normalize": "l2"}
COMMON_CHOICES: dict[str, tuple] = {"normalize": ("l2", "none")}


@dataclasses.dataclass
class Context:
    """What extractors may need beyond their configuration."""

    device: str = "cpu"
    weights: dict[str, Path] = dataclasses.field(default_factory=dict)  # --weights: nv, ..., ours-vlad, ours-gem
    day_model: Path | None = None      # a day-depth run (F_d)
    night_model: Path | None = None    # a night-encoder run (F_n)
    workdir: Path = Path("runs/vpr")   # where baselines trained here are kept
    profile: str = "demo"
    size: tuple[int, int] = (64, 128)  # (H, W) every method describes
    train_frames: Callable[[], Any] | None = None  # [day-train Frames, ...], for NetVLAD without a weights file


def merge_conf(conf: dict[str, Any], default_conf: dict[str, Any], choices: dict[str, tuple]) -> dict[str, Any]:
    """`conf` over the common and the extractor's defaults; a UserError names an unknown key, a missing method,
    a value outside `choices` or of another type than its default. `label` defaults to the method's name."""
    defaults = {**COMMON_CONF, **default_conf}
    name = conf.get("method") or conf.get("extractor") or "extractor"
    unknown = sorted(set(conf) - set(defaults))
    if unknown:
        raise UserError(f"{name}: unknown setting(s) {', '.join(unknown)}; {conf.get('extractor')} takes "
                        f"{', '.join(defaults)}")
    merged = {**defaults, "label": conf.get("method", ""), **conf}
    if not merged["method"]:
        raise UserError(f"{name}: the conf names no method")
    for key, value in merged.items():
        allowed = {**COMMON_CHOICES, **choices}.get(key)
        if allowed is not None and value not in allowed:
            raise UserError(f"{name}: {key} must be one of {', '.join(map(str, allowed))}, got {value!r}")
        if type(value) is not type(defaults[key]):
            raise UserError(f"{name}: {key} must be {type(defaults[key]).__name__}, got {value!r}")
    return merged


class BaseExtractor:
    """Subclasses set `self.weights`, implement `features(images, domain)` and declare their settings in
    `default_conf` (with allowed values in `choices`).

    The networks run under bfloat16 autocast where the device multiplies bf16 natively (adfa.core.precision;
    `VPR_NIGHT_BF16=0` turns it off), and then on channels-last images (on CPU 1.2-1.4x faster in bf16, but
    1.3x slower in fp32); descriptors are flattened and L2-normalised in float32.
    The precision is part of the configuration, so cached descriptors of the other precision are not reused.
    """

    weights: str = ""
    crop: str | None = None
    default_conf: dict[str, Any] = {}
    choices: dict[str, tuple] = {}

    def __init__(self, conf: dict[str, Any], ctx: Context):
        from adfa.core.precision import bf16_supported

        self.conf = {**merge_conf(conf, self.default_conf, self.choices),
                     "precision": "bf16" if bf16_supported(ctx.device) else "fp32"}
        self.ctx = ctx

    def fingerprint(self) -> dict[str, Any]:
        return {"weights": self.weights}

    def features(self, images, domain: str):
        raise NotImplementedError

    def __call__(self, images, domain: str):
        import torch
        import torch.nn.functional as F

        from adfa.core.precision import autocast

        if domain not in DOMAINS:
            raise ValueError(f"domain must be one of {DOMAINS}, got {domain!r}")
        bf16 = self.conf["precision"] == "bf16"
        layout = torch.channels_last if bf16 else torch.contiguous_format
        with torch.inference_mode():
            with autocast(bf16, self.ctx.device):
                out = self.features(images.to(self.ctx.device, memory_format=layout), domain)
            out = out.flatten(1).float()
            if self.conf["normalize"] == "l2":
                out = F.normalize(out, dim=1)
        return out.cpu()


def file_fingerprint(path: Path) -> str:
    from vpr_night.store import file_digest

    return f"{path.name}:{file_digest(path)}"


def get_extractor(name: str) -> type[BaseExtractor]:
    """The Extractor class of module `vpr_night.extractors.<name>`."""
    if not name or importlib.util.find_spec(f"{__name__}.{name}") is None:
        raise UserError(f"unknown extractor {name!r}: no module vpr_night.extractors.{name}")
    return importlib.import_module(f"{__name__}.{name}").Extractor


def load_extractor(conf: dict[str, Any], ctx: Context) -> BaseExtractor:
    """The extractor `conf["extractor"]` names, built with `conf` (a method's, `vpr_night.methods.method_conf`)."""
    return get_extractor(conf.get("extractor", ""))(conf, ctx)
