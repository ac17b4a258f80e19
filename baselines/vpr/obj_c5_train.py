"""Train Obj-C5's ResNet50 for object recognition on crops of the night town's objects, by day.

The paper's Obj-C5 is an ImageNet classifier; no ImageNet weights reach this machine, so the network learns
the town's own object classes instead: each connected region of an object class in a frame's semantic map
(at least `min_area` pixels) is cut out with 10% context around its bounding box, made square and resized to
`crop_size`. Training frames come from day traverses only (ImageNet is day images too); held-out accuracy
is measured on crops of another traverse (day-test: streets no training traverse drives). Batches draw the
classes uniformly (the town has many more building crops than signs), with horizontal flips and brightness
jitter. The result is a torchvision-format ResNet50 state_dict (its fc has one output per class), which
`--weights obj-c5=FILE` loads as it would ImageNet's.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from tqdm import tqdm

from adfa.core.config import profile_table, require_at_least
from adfa.core.errors import UserError
from adfa.data.frame_sampling import spread_indices
from adfa.inference.predict import images_to_batch
from adfa.nets.resnet import IMAGENET_MEAN, IMAGENET_STD, ResNetEncoder
from adfa.town.classes import SEMANTIC_CLASSES
from baselines.vpr.supervised import SupervisedConfig, SupervisedProfile, Task

KIND = "obj-c5-classifier"
OBJECT_CLASSES = ("building", "window", "vegetation", "pole", "traffic-sign", "street-lamp", "car")


@dataclasses.dataclass(frozen=True)
class ObjectCropsConfig:
    crop_size: int = 64
    min_area: int = 48          # pixels of the region in the stored image
    max_frames: int = 4000      # training frames, spread evenly over the traverses
    max_per_frame: int = 6      # the largest regions of each frame
    val_frames: int = 300

    def validate(self) -> ObjectCropsConfig:
        """Self, after checking the settings; UserError naming the first that does not fit."""
        require_at_least(self, 8, "crop_size")
        require_at_least(self, 1, "min_area", "max_frames", "max_per_frame", "val_frames")
        return self


@dataclasses.dataclass
class Crops:
    images: np.ndarray   # (N, S, S, 3) uint8
    labels: np.ndarray   # (N,) int64 indices into OBJECT_CLASSES

    def __len__(self) -> int:
        return len(self.labels)


def frame_crops(image: np.ndarray, labels: np.ndarray, cfg: ObjectCropsConfig) -> list[tuple[np.ndarray, int]]:
    """(crop, class index) of the object regions of one frame (image and label map of the same size)."""
    h, w = labels.shape
    found = []
    for index, name in enumerate(OBJECT_CLASSES):
        count, _, stats, _ = cv2.connectedComponentsWithStats((labels == SEMANTIC_CLASSES[name]).astype(np.uint8))
        for x, y, bw, bh, area in stats[1:count]:
            if area >= cfg.min_area:
                found.append((int(area), index, x, y, bw, bh))
    crops = []
    for _, index, x, y, bw, bh in sorted(found, reverse=True)[:cfg.max_per_frame]:
        side = int(max(bw, bh) * 1.1) + 2
        cx, cy = x + bw / 2, y + bh / 2
        x0, y0 = int(np.clip(cx - side / 2, 0, max(w - side, 0))), int(np.clip(cy - side / 2, 0, max(h - side, 0)))
        patch = image[y0:y0 + side, x0:x0 + side]
        crops.append((cv2.resize(patch, (cfg.crop_size, cfg.crop_size), interpolation=cv2.INTER_AREA), index))
    return crops


def collect_crops(traverses, max_frames: int, cfg: ObjectCropsConfig, desc: str) -> Crops:
    """Object crops of up to `max_frames` frames spread over `traverses` (adfa.data.Traverse, stored size)."""
    frames = [(t, i) for t in traverses for i in range(len(t))]
    picks = spread_indices(len(frames), max_frames)
    images, labels = [], []
    for k in tqdm(picks, desc=desc, unit="frame"):
        traverse, i = frames[k]
        for crop, index in frame_crops(traverse.load_image(i), traverse.semantic(i), cfg):
            images.append(crop)
            labels.append(index)
    if not labels:
        raise UserError(f"{', '.join(str(t.path) for t in traverses)}: no object regions of "
                        f"{cfg.min_area}+ pixels in the semantic maps")
    return Crops(np.stack(images), np.asarray(labels, dtype=np.int64))


def classifier() -> ResNetEncoder:
    """ResNet50 with ImageNet input normalisation and one output per object class."""
    return ResNetEncoder(50, fc=True, num_classes=len(OBJECT_CLASSES), mean=IMAGENET_MEAN, std=IMAGENET_STD)


class _Classify(nn.Module):
    def __init__(self, net: ResNetEncoder):
        super().__init__()
        self.net = net

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.net.classify(images)


def balanced_batch(crops: Crops, step: int, batch_size: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Batch `step`: classes drawn uniformly (among those present), then a crop of each; flips and jitter."""
    rng = np.random.default_rng([seed, step])
    present = np.unique(crops.labels)
    classes = rng.choice(present, batch_size)
    picks = np.array([rng.choice(np.flatnonzero(crops.labels == c)) for c in classes])
    images = images_to_batch(crops.images[picks])
    flip = torch.from_numpy(rng.random(batch_size) < 0.5)
    images[flip] = images[flip].flip(-1)
    gain = torch.from_numpy(rng.uniform(0.7, 1.3, (batch_size, 1, 1, 1)).astype(np.float32))
    return (images * gain).clamp_(0, 1), torch.from_numpy(crops.labels[picks])


def accuracy(model: nn.Module, crops: Crops, batch: int = 64) -> dict[str, float]:
    """Held-out top-1 accuracy over all crops and its mean over the classes present."""
    device = next(model.parameters()).device
    predicted = torch.cat([model(images_to_batch(crops.images[i:i + batch]).to(device)).argmax(1).cpu()
                           for i in range(0, len(crops), batch)]).numpy()
    right = predicted == crops.labels
    per_class = [right[crops.labels == c].mean() for c in np.unique(crops.labels)]
    return {"val_accuracy": float(right.mean()), "val_class_accuracy": float(np.mean(per_class))}


def object_task(train: Crops, held_out: Crops, config: SupervisedConfig, seed: int = 0) -> Task:
    model = _Classify(classifier())
    return Task(KIND, model, lambda step: balanced_batch(train, step, config.batch_size, seed),
                F.cross_entropy, lambda m: accuracy(m, held_out), lambda m: m.net.state_dict(),
                "val_class_accuracy")


PROFILES = profile_table(
    tiny=SupervisedProfile(ObjectCropsConfig(crop_size=32, min_area=8, max_frames=20, val_frames=10),
                           SupervisedConfig(steps=3, batch_size=4, val_every=2, log_every=1, checkpoint_every=2)),
    demo=SupervisedProfile(ObjectCropsConfig(max_frames=1000, val_frames=200),
                           SupervisedConfig(steps=150, batch_size=16, val_every=50, checkpoint_every=50)),
    reference=SupervisedProfile(ObjectCropsConfig(), SupervisedConfig(steps=1500, batch_size=16, val_every=250)),
    paper=SupervisedProfile(ObjectCropsConfig(crop_size=128, max_frames=20_000),
                            SupervisedConfig(steps=30_000, batch_size=64, val_every=1000)),
)
