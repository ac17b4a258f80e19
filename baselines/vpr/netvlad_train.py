"""Train NetVLAD the NetVLAD way on a day traverse, when no Patch-NetVLAD checkpoint is at hand.

Weak supervision from GPS, NetVLAD's triplet ranking loss of eq. (7) and SGD as pytorch-NetVlad
(baselines.vpr.triplets; lr 1e-4 at the paper profile). Centroids come from faiss k-means on L2-normalised conv5
descriptors (vladv1 initialisation). As Patch-NetVLAD, only conv5_1..conv5_3 and the NetVLAD layer are trained;
conv1..conv4 stay as loaded (ImageNet VGG16 from a local file, or random init), so their outputs are computed once
and cached. The whitening PCA is fitted last and the result saved as a Patch-NetVLAD `.pth.tar`, so it loads like
a downloaded one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from adfa.core.config import profile_table, require_at_least
from adfa.core.fileio import atomic_path, write_json
from adfa.core.preprocessing import Preprocessing
from adfa.core.runs import RunDir
from adfa.data.frame_sampling import spread_indices
from adfa.training.loop import Opening, alone, train
from baselines.vpr.netvlad import NetVLAD, NetVLADModel, load_patchnetvlad
from baselines.vpr.triplets import TripletConfig, TripletTask, describe_cached, epoch_cadence
from baselines.vpr.vgg import FIRST_CONV5, VGG16Conv5, load_vgg16_weights

KIND = "netvlad"
FINAL = "netvlad_wpca.pth.tar"


@dataclasses.dataclass(frozen=True)
class NetVLADTrainConfig(TripletConfig):
    """The triplet training's settings (baselines.vpr.triplets) and NetVLAD's: its clusters, their k-means
    initialisation and the whitening PCA."""

    num_clusters: int = 64
    num_pcs: int = 4096
    kmeans_descriptors: int = 50_000  # Patch-NetVLAD's get_clusters: 50k descriptors, 100 per image
    kmeans_per_image: int = 100
    kmeans_iters: int = 100
    max_pca_frames: int = 10_000      # add_pca.py's nFeatures

    def validate(self) -> NetVLADTrainConfig:
        """Self, after checking the settings; UserError naming the first that does not fit."""
        require_at_least(self, 1, "num_clusters", "num_pcs", "kmeans_descriptors", "kmeans_per_image",
                         "kmeans_iters", "max_pca_frames")
        super().validate()
        return self


PROFILES = profile_table(
    tiny=NetVLADTrainConfig(num_clusters=8, kmeans_descriptors=2000, kmeans_iters=10, epochs=1, n_neg=2,
                            neg_pool=20, batch_size=2, lr=1e-3),
    # minutes of the 2-core CPU: conv1-4 are cached, only conv5 + NetVLAD train
    demo=NetVLADTrainConfig(kmeans_descriptors=20_000, kmeans_iters=30, epochs=3, n_neg=5, neg_pool=200,
                            lr=1e-3),
    reference=NetVLADTrainConfig(kmeans_descriptors=50_000, kmeans_iters=50, epochs=6, n_neg=5, neg_pool=500,
                                 lr=1e-3),
    paper=NetVLADTrainConfig(),
)


class Conv5NetVLAD(torch.nn.Module):
    """conv5_1..conv5_3 + NetVLAD on cached conv4 maps."""

    def __init__(self, model: NetVLADModel):
        super().__init__()
        self.conv5 = model.encoder[FIRST_CONV5:]
        self.pool = model.pool

    def forward(self, conv4: torch.Tensor) -> torch.Tensor:
        return self.pool(self.conv5(conv4.float()))


def _conv4_cache(model: NetVLADModel, batches, device) -> torch.Tensor:
    head = model.encoder[:FIRST_CONV5]
    out = []
    with torch.inference_mode():
        for batch in batches:
            x = (torch.from_numpy(batch).to(device) - model.mean) / model.std
            out.append(head(x).half().cpu())
    return torch.cat(out)


def init_clusters(pool: NetVLAD, local_maps, count: int, cfg: NetVLADTrainConfig, seed: int) -> None:
    """NetVLAD's vladv1 initialisation from faiss k-means on L2-normalised local descriptors: `local_maps` yields
    the (1, C, H, W) conv5 map of each of `count` frames, of which `kmeans_per_image` locations are sampled."""
    import faiss

    rng = np.random.default_rng(seed)
    per_image = max(1, min(cfg.kmeans_per_image, cfg.kmeans_descriptors // count))
    samples = []
    with torch.inference_mode():
        for conv5 in local_maps:
            local = torch.nn.functional.normalize(conv5, dim=1).flatten(2)[0].T.cpu().numpy()
            samples.append(local[rng.choice(len(local), min(per_image, len(local)), replace=False)])
    descs = np.ascontiguousarray(np.concatenate(samples), dtype=np.float32)
    k = min(cfg.num_clusters, len(descs))
    kmeans = faiss.Kmeans(descs.shape[1], k, niter=cfg.kmeans_iters, seed=seed, verbose=False)
    kmeans.train(descs)
    pool.init_from_clusters(kmeans.centroids, descs)


def wpca_sample(task: TripletTask, max_frames: int) -> np.ndarray:
    """The trained network's descriptors of at most `max_frames` training frames, evenly spread: what the
    whitening PCA is fitted on."""
    task.net.eval()
    keep = spread_indices(len(task.features), max_frames)
    return describe_cached(task.net, task.features[keep], task.device).numpy()


class _NetVLADTask(TripletTask):
    """NetVLAD's part of the training loop: conv5 + NetVLAD on cached conv4 maps; checkpoint 0 holds the k-means
    centroids. Epoch k's negatives are drawn from one stream seeded at the run's start (seed + start epoch)."""

    name, cached = "netvlad", "conv1-conv4"

    def __init__(self, sets: list, size: tuple[int, int], cfg: NetVLADTrainConfig, vgg_weights, device, log,
                 validation, seed: int, final: Path):
        super().__init__(sets, size, cfg, device, log, validation, seed, final)
        self.vgg_weights = vgg_weights

    def build_net(self) -> None:
        vgg = VGG16Conv5()
        if self.vgg_weights:
            load_vgg16_weights(vgg, self.vgg_weights)
        self.model = NetVLADModel(self.cfg.num_clusters, num_pcs=None)
        self.model.encoder.load_state_dict(vgg.features.state_dict())
        self.model.to(self.device)
        self.net = Conv5NetVLAD(self.model)

    def cache(self, frames) -> torch.Tensor:
        return _conv4_cache(self.model, frames.batches(self.size, 16), self.device)

    def initialise(self) -> None:
        self.say("netvlad: centroids by faiss k-means")
        maps = (self.net.conv5(self.features[i:i + 1].to(self.device).float()) for i in range(len(self.features)))
        init_clusters(self.net.pool, maps, len(self.features), self.cfg, self.seed)

    def begin(self, start: int, fresh: bool) -> None:
        super().begin(start, fresh)
        self.stream = np.random.default_rng(self.seed + start)

    def mining_rng(self, k: int) -> np.random.Generator:
        return self.stream


def train_netvlad(frames, out: str | Path, size: tuple[int, int], cfg: NetVLADTrainConfig, profile: str,
                  vgg_weights: str | Path | None = None, device: str = "cpu",
                  log: Callable[[str], None] = print, validation=None, seed: int = 0, resume: bool = False) -> Path:
    """Train NetVLAD on `frames` (one vpr_night Frames set, or several traverses of the same streets: then each
    query's positives come from the other traverses) in run folder `out` (with `resume`: continue it, or reuse
    it when finished); returns the Patch-NetVLAD-format checkpoint. `validation` = (queries, database) Frames
    of held-out streets: their R@1 at 25 m is logged before training and after every epoch (`val_r1`). A
    checkpoint's step is its epoch (0: the k-means centroids)."""
    sets = list(frames) if isinstance(frames, (list, tuple)) else [frames]
    run = RunDir(out)
    final = run.path / FINAL
    inputs = {"frames": [f.source for f in sets], "validation": [f.source for f in validation] if validation else None,
              "vgg_weights": str(vgg_weights) if vgg_weights else None}
    task = _NetVLADTask(sets, size, cfg, vgg_weights, device, log, validation, seed, final)
    opening = Opening(KIND, inputs, cfg, seed, resume, Preprocessing(size, normalisation="imagenet").to_dict(), profile)
    if train(run, task, opening, epoch_cadence(cfg, bool(validation)), alone(device)).step is None:
        return final
    model, count, vlads = task.model, len(task.features), wpca_sample(task, cfg.max_pca_frames)
    num_pcs = model.set_wpca(vlads, cfg.num_pcs)
    log(f"netvlad: whitening PCA to {num_pcs} dimensions on {len(vlads)} frames")
    with atomic_path(final) as tmp:
        torch.save({"num_pcs": num_pcs, "state_dict": model.cpu().state_dict()}, tmp)
    write_json(run.path / "trained.json", {"frames": count, "traverse": " + ".join(Path(f.source).name for f in sets),
                                           "epochs": cfg.epochs, "num_pcs": num_pcs,
                                           "vgg_init": Path(vgg_weights).name if vgg_weights else "random init"})
    load_patchnetvlad(final)   # the file must load as any Patch-NetVLAD checkpoint does
    return final
