"""What a model does to an image before its network sees it, recorded in every run's run.json.

`Preprocessing` is the one record of it: the crop preset (`adfa.data.images.CROPS`, or none), the network's input
size (H, W), the resize filter (`adfa.data.images.RESIZE_FILTERS`) and the input normalisation (which lives in
the encoder: Monodepth2's (x - 0.45) / 0.225 for the depth networks, ImageNet's mean and std for the
classifiers). A run adapted from another (train-night, train-cyclegan) takes its day model's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Preprocessing:
    size: tuple[int, int]
    crop: str | None = None
    resize: str = "area"
    normalisation: str = "monodepth2"

    def to_dict(self) -> dict[str, Any]:
        return {"crop": self.crop, "size": list(self.size), "resize": self.resize, "normalisation": self.normalisation}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Preprocessing:
        return cls(tuple(data["size"]), data.get("crop"), data.get("resize", "area"),
                   data.get("normalisation", "monodepth2"))
