"""Train a pooling head (baselines.vpr.heads: NetVLAD + WPCA, or GeM + learnt whitening) on the frozen F_d's conv5,
for `ours-vlad` / `ours-gem`: `vpr-night train-baseline --method ours-vlad --day-model RUN`.

As NetVLAD is trained (baselines.vpr.triplets): GPS triplets across day-train and day-train-2 (positives from the
other traverse), NetVLAD's eq. (7), one step of the loop an epoch, R@1 at 25 m of the held-out validation pair
after each; but Adam (the profiles' optimiser: NetVLAD's SGD barely moved either head's loss). F_d is not
trained, so its conv5 maps of every frame (cut to the day run's crop) are computed once and cached. The vlad
head's centroids come from faiss k-means on the cached local descriptors (checkpoint 0) and its whitening PCA is
fitted last; the result is HEAD_FILE, recording the day model and the sha256 of F_d's weights.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import torch

from adfa.core.config import profile_table, require_choice, require_positive
from adfa.core.fileio import state_digest
from adfa.core.paths import portable
from adfa.core.precision import autocast
from adfa.core.preprocessing import Preprocessing
from adfa.core.run_kinds import VPR_HEAD
from adfa.core.runs import RunDir
from adfa.training.loop import Opening, alone, train
from baselines.vpr.heads import HEAD_FILE, HEADS, load_head, new_head, save_head
from baselines.vpr.netvlad_train import NetVLADTrainConfig, init_clusters, wpca_sample
from baselines.vpr.triplets import TripletTask, epoch_cadence


@dataclasses.dataclass(frozen=True)
class HeadTrainConfig(NetVLADTrainConfig):
    """NetVLAD's training settings (its clusters, k-means and whitening serve the vlad head) and the head's: which
    one (HEADS) and GeM's initial p."""

    head: str = "vlad"
    gem_p: float = 3.0

    def validate(self) -> HeadTrainConfig:
        """Self, after checking the settings; UserError naming the first that does not fit."""
        require_choice("head", self.head, HEADS)
        require_positive(self, "gem_p")
        super().validate()
        return self


def _profiles(head: str, epochs: int, **sized) -> dict[str, HeadTrainConfig]:
    """A head's profiles: Adam (lr 1e-3, weight decay 1e-6 as cirtorch's) on NetVLAD's mining settings, batches of 16
    triplets; `sized` the demo's and reference's head settings, `epochs` the reference's."""
    adam = {"head": head, "optimiser": "adam", "lr": 1e-3, "weight_decay": 1e-6}
    return profile_table(
        tiny=HeadTrainConfig(**adam, num_clusters=8, kmeans_descriptors=2000, kmeans_iters=10, epochs=2, n_neg=2,
                             neg_pool=20, batch_size=2),
        demo=HeadTrainConfig(**adam, **sized, kmeans_iters=30, epochs=10, n_neg=5, neg_pool=200, batch_size=16),
        reference=HeadTrainConfig(**adam, **sized, kmeans_iters=50, epochs=epochs, n_neg=5, neg_pool=500,
                                  batch_size=16),
        paper=HeadTrainConfig(**adam),
    )


# Sized on the 2-core AMD EPYC host (one torch thread, nice 10, beside the reference study), on random 512x2x4 maps
# of the reference town's ~4,400 day-train + day-train-2 frames at 2 m (~3,000 triplets an epoch) and ~450 + 450
# validation frames: an epoch of the vlad head 40-48 s, its WPCA 60-70 s, one of the gem head 7.7 s (demo-size,
# ~550 frames: 2.1 s and 0.75 s); F_d's conv5 cache 20 ms a frame, ~2 min. So the reference profile trains each head
# in ~11 (vlad, 10 epochs) and ~7 minutes (gem, 40). The vlad head has 32 clusters (16,384-d VLADs; a 64x128 frame's
# conv5 has 8 locations) and fits WPCA on 2,048 frames (to 2,047 dimensions): 4,400 frames of 64 clusters took
# 10 minutes for the SVD alone.
PROFILES = {"vlad": _profiles("vlad", 10, num_clusters=32, max_pca_frames=2048), "gem": _profiles("gem", 40)}


class _HeadTask(TripletTask):
    """A head's part of the training loop, on cached F_d conv5 maps."""

    cached = "F_d conv5"

    def __init__(self, sets: list, size: tuple[int, int], cfg: HeadTrainConfig, encoder, crop: str | None, device,
                 log, validation, seed: int, final: Path):
        super().__init__(sets, size, cfg, device, log, validation, seed, final)
        self.encoder, self.crop, self.name = encoder, crop, f"ours-{cfg.head}"

    def build_net(self) -> None:
        cfg = self.cfg
        self.model = self.net = new_head(cfg.head, cfg.num_clusters, p=cfg.gem_p).to(self.device)

    def cache(self, frames) -> torch.Tensor:
        """F_d's conv5 of the frames, under the networks' autocast as the extractor describes (float32 here)."""
        maps = []
        with torch.inference_mode(), autocast(True, self.device):
            for batch in frames.batches(self.size, 16, 0, self.crop):
                maps.append(self.encoder(torch.from_numpy(batch).to(self.device))[-1].float().cpu())
        return torch.cat(maps)

    def initialise(self) -> None:
        if self.cfg.head == "vlad":
            self.say(f"{self.name}: centroids by faiss k-means")
            count = len(self.features)
            init_clusters(self.net.pool, (self.features[i:i + 1] for i in range(count)), count, self.cfg, self.seed)


def train_head(frames: list, out: str | Path, day_model: str | Path, size: tuple[int, int], cfg: HeadTrainConfig,
               profile: str, device: str = "cpu", log: Callable[[str], None] = print, validation=None, seed: int = 0,
               resume: bool = False) -> Path:
    """Train the head `cfg.head` on F_d's conv5 (the day-depth run `day_model`) of `frames` (Frames of traverses of
    the same streets) at `size`, in run folder `out` (with `resume`: continue it, or reuse it when finished);
    `validation` = (queries, database) Frames of held-out streets, scored before training and after every epoch.
    Returns HEAD_FILE."""
    from adfa.inference.predictor import load_predictor

    run = RunDir(out)
    final = run.path / HEAD_FILE
    encoder = load_predictor(day_model, device).encoder.eval()
    crop = RunDir(day_model).crop()
    inputs = {"day_model": str(day_model), "frames": [f.source for f in frames],
              "validation": [f.source for f in validation] if validation else None}
    task = _HeadTask(frames, size, cfg, encoder, crop, device, log, validation, seed, final)
    opening = Opening(VPR_HEAD, inputs, cfg, seed, resume, Preprocessing(size, crop).to_dict(), profile)
    if train(run, task, opening, epoch_cadence(cfg, bool(validation)), alone(device)).step is None:
        return final
    num_pcs = None
    if cfg.head == "vlad":
        vlads = wpca_sample(task, cfg.max_pca_frames)
        num_pcs = task.model.set_wpca(vlads, cfg.num_pcs)
        log(f"{task.name}: whitening PCA to {num_pcs} dimensions on {len(vlads)} frames")
    save_head(final, task.model.cpu(), {"head": cfg.head, "num_clusters": cfg.num_clusters, "num_pcs": num_pcs,
                                        "day_model": portable(day_model, run.path),
                                        "day_encoder_sha256": state_digest(encoder.state_dict())})
    load_head(final)   # the file must load as the extractor loads it
    return final
