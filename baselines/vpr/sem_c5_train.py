"""Train Sem-C5's ResNet101 encoder for semantic segmentation on the night town's day semantics.

The paper's Sem-C5 is RefineNet's encoder trained on Cityscapes, which holds day images only; here the
encoder learns the town's 11 classes by day. The decoder is a light top-down path in RefineNet's spirit: a
1x1 projection of each stage (layer1..layer4) to `width` channels, summed from coarse to fine with bilinear
upsampling, a 3x3 convolution and a 1x1 classifier at 1/4 resolution, upsampled to the input. Pixel-wise
cross-entropy, pixels without a class (255) ignored. Held out: mean IoU on day-test frames (streets no
training traverse drives). The result is the encoder's state_dict in torchvision's names, which
`--weights sem-c5=FILE` loads as it would a RefineNet or ImageNet ResNet101.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from tqdm import tqdm

from adfa.core.config import profile_table, require_at_least, require_size
from adfa.data.frame_sampling import spread_indices
from adfa.inference.predict import images_to_batch
from adfa.nets.resnet import IMAGENET_MEAN, IMAGENET_STD, ResNetEncoder
from adfa.town.classes import NO_CLASS, SEMANTIC_CLASSES
from baselines.vpr.supervised import SupervisedConfig, SupervisedProfile, Task

KIND = "sem-c5-segmenter"
NUM_CLASSES = len(SEMANTIC_CLASSES)


@dataclasses.dataclass(frozen=True)
class SegmentationConfig:
    size: tuple[int, int] = (64, 128)   # (H, W) the network sees (the VPR profile's size)
    max_frames: int = 4000
    val_frames: int = 200
    width: int = 128

    def validate(self) -> SegmentationConfig:
        """Self, after checking the settings; UserError naming the first that does not fit."""
        require_size("segmentation size", self.size)
        require_at_least(self, 1, "max_frames", "val_frames", "width")
        return self


class Segmenter(nn.Module):
    """ResNet101 encoder + top-down decoder -> class logits (B, K, H, W) at the input size."""

    def __init__(self, width: int = 128):
        super().__init__()
        self.encoder = ResNetEncoder(101, mean=IMAGENET_MEAN, std=IMAGENET_STD)
        self.lateral = nn.ModuleList(nn.Conv2d(c, width, 1) for c in self.encoder.num_ch_enc[1:])
        self.smooth = nn.Sequential(nn.Conv2d(width, width, 3, padding=1), nn.BatchNorm2d(width), nn.ReLU(True))
        self.classifier = nn.Conv2d(width, NUM_CLASSES, 1)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        stages = self.encoder(images)[1:]  # layer1 (1/4) .. layer4 (1/32)
        x = self.lateral[-1](stages[-1])
        for lateral, stage in zip(reversed(self.lateral[:-1]), reversed(stages[:-1]), strict=True):
            x = lateral(stage) + F.interpolate(x, stage.shape[-2:], mode="bilinear", align_corners=False)
        logits = self.classifier(self.smooth(x))
        return F.interpolate(logits, images.shape[-2:], mode="bilinear", align_corners=False)


@dataclasses.dataclass
class LabelledFrames:
    images: np.ndarray   # (N, H, W, 3) uint8
    labels: np.ndarray   # (N, H, W) uint8 class ids, 255 none


def collect_frames(traverses, max_frames: int, size: tuple[int, int], desc: str) -> LabelledFrames:
    """Images and semantic maps of up to `max_frames` frames spread over `traverses`, at `size`."""
    frames = [(t, i) for t in traverses for i in range(len(t))]
    picks = spread_indices(len(frames), max_frames)
    images, labels = [], []
    for k in tqdm(picks, desc=desc, unit="frame"):
        traverse, i = frames[k]
        images.append(traverse.load_image(i, size=size))
        labels.append(traverse.semantic(i, size=size))
    return LabelledFrames(np.stack(images), np.stack(labels))


def frame_batch(data: LabelledFrames, step: int, batch_size: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Batch `step`: random frames, flipped together with their labels half of the time."""
    rng = np.random.default_rng([seed, step])
    picks = rng.choice(len(data.labels), batch_size)
    images, labels = images_to_batch(data.images[picks]), torch.from_numpy(data.labels[picks]).long()
    flip = torch.from_numpy(rng.random(batch_size) < 0.5)
    images[flip], labels[flip] = images[flip].flip(-1), labels[flip].flip(-1)
    return images, labels


def segmentation_loss(logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    return F.cross_entropy(logits, labels, ignore_index=NO_CLASS)


def mean_iou(model: nn.Module, data: LabelledFrames, batch: int = 16) -> dict[str, float]:
    """Held-out mean IoU over the classes present in the labels, and pixel accuracy."""
    device = next(model.parameters()).device
    confusion = np.zeros((NUM_CLASSES, NUM_CLASSES), np.int64)
    for i in range(0, len(data.labels), batch):
        predicted = model(images_to_batch(data.images[i:i + batch]).to(device)).argmax(1).cpu().numpy()
        truth = data.labels[i:i + batch]
        known = truth != NO_CLASS
        confusion += np.bincount(truth[known].astype(np.int64) * NUM_CLASSES + predicted[known],
                                 minlength=NUM_CLASSES ** 2).reshape(NUM_CLASSES, NUM_CLASSES)
    present = confusion.sum(1) > 0
    iou = np.diag(confusion) / np.maximum(confusion.sum(0) + confusion.sum(1) - np.diag(confusion), 1)
    return {"val_miou": float(iou[present].mean()),
            "val_pixel_accuracy": float(np.diag(confusion).sum() / max(confusion.sum(), 1))}


def segmentation_task(train: LabelledFrames, held_out: LabelledFrames, seg: SegmentationConfig,
                      config: SupervisedConfig, seed: int = 0) -> Task:
    return Task(KIND, Segmenter(seg.width), lambda step: frame_batch(train, step, config.batch_size, seed),
                segmentation_loss, lambda m: mean_iou(m, held_out), lambda m: m.encoder.state_dict(), "val_miou")


PROFILES = profile_table(
    tiny=SupervisedProfile(SegmentationConfig(max_frames=16, val_frames=8, width=16),
                           SupervisedConfig(steps=3, batch_size=2, val_every=2, log_every=1, checkpoint_every=2)),
    demo=SupervisedProfile(SegmentationConfig(max_frames=1000, val_frames=100),
                           SupervisedConfig(steps=100, batch_size=8, val_every=50, checkpoint_every=50)),
    reference=SupervisedProfile(SegmentationConfig(), SupervisedConfig(steps=600, batch_size=16, val_every=150)),
    paper=SupervisedProfile(SegmentationConfig(size=(256, 512), max_frames=20_000),
                            SupervisedConfig(steps=40_000, batch_size=8, val_every=2000)),
)
