"""Train NetVLAD the NetVLAD way on a day traverse, when no Patch-NetVLAD checkpoint is at hand.

Weak supervision from GPS (Arandjelovic et al. 2016, Sec. 4): for a query q, potential positives are the
frames within `pos_radius_m` (10 m) and negatives those beyond `neg_radius_m` (25 m). The best positive is
the positive nearest in descriptor space, the negatives the `n_neg` hardest of `neg_pool` sampled ones, and
the loss is the triplet ranking loss of their eq. (7) on squared distances,
    L = sum_j max(0, d^2(q, p*) + m - d^2(q, n_j)),  m = 0.1.
Centroids come from faiss k-means on L2-normalised conv5 descriptors (vladv1 initialisation). As
Patch-NetVLAD, only conv5_1..conv5_3 and the NetVLAD layer are trained; conv1..conv4 stay as loaded
(ImageNet VGG16 from a local file, or random init), so their outputs are computed once and cached.
SGD as pytorch-NetVlad (lr 1e-4 at the paper profile, momentum 0.9, weight decay 1e-3). The whitening PCA
is fitted last and the result saved as a Patch-NetVLAD `.pth.tar`, so it loads like a downloaded one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from adfa.core.config import profile_table, require_at_least, require_positive
from adfa.core.errors import UserError
from adfa.core.fileio import atomic_path, write_json
from adfa.core.preprocessing import Preprocessing
from adfa.core.runs import RunDir
from adfa.data.frame_sampling import spread_indices
from adfa.training.loop import Cadence, Opening, TrainingTask, alone, progress, train
from adfa.training.stopping import Score, StoppingSettings
from baselines.vpr.netvlad import NetVLADModel, load_patchnetvlad
from baselines.vpr.vgg import FIRST_CONV5, VGG16Conv5, load_vgg16_weights

KIND = "netvlad"
FINAL = "netvlad_wpca.pth.tar"


@dataclasses.dataclass(frozen=True)
class NetVLADTrainConfig(StoppingSettings):
    num_clusters: int = 64
    num_pcs: int = 4096
    pos_radius_m: float = 10.0
    neg_radius_m: float = 25.0
    margin: float = 0.1
    n_neg: int = 10
    neg_pool: int = 1000
    kmeans_descriptors: int = 50_000  # Patch-NetVLAD's get_clusters: 50k descriptors, 100 per image
    kmeans_per_image: int = 100
    kmeans_iters: int = 100
    epochs: int = 30
    batch_size: int = 4               # triplet tuples per step
    lr: float = 1e-4
    momentum: float = 0.9
    weight_decay: float = 1e-3
    max_pca_frames: int = 10_000      # add_pca.py's nFeatures
    keep_checkpoints: int = 1         # the newest (epoch) checkpoints kept (adfa.core.runs)

    def validate(self) -> NetVLADTrainConfig:
        """Self, after checking the settings; UserError naming the first that does not fit."""
        require_at_least(self, 1, "num_clusters", "num_pcs", "n_neg", "neg_pool", "kmeans_descriptors",
                         "kmeans_per_image", "kmeans_iters", "epochs", "batch_size", "max_pca_frames",
                         "keep_checkpoints")
        require_positive(self, "pos_radius_m", "margin", "lr")
        require_at_least(self, 0, "momentum", "weight_decay")
        if self.neg_radius_m < self.pos_radius_m:
            raise UserError(f"neg_radius_m {self.neg_radius_m} must be at least pos_radius_m {self.pos_radius_m}: "
                            "a frame cannot be both a positive and a negative")
        if self.neg_pool < self.n_neg:
            raise UserError(f"neg_pool {self.neg_pool} must hold at least n_neg {self.n_neg} negatives")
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


class _Trainable(torch.nn.Module):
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


def _vlads(net: _Trainable, conv4: torch.Tensor, device, batch: int = 32) -> torch.Tensor:
    with torch.inference_mode():
        return torch.cat([net(conv4[i:i + batch].to(device)).cpu() for i in range(0, len(conv4), batch)])


def _init_clusters(net: _Trainable, conv4: torch.Tensor, cfg: NetVLADTrainConfig, seed: int, device) -> None:
    import faiss

    rng = np.random.default_rng(seed)
    per_image = max(1, min(cfg.kmeans_per_image, cfg.kmeans_descriptors // len(conv4)))
    samples = []
    with torch.inference_mode():
        for i in range(len(conv4)):
            local = torch.nn.functional.normalize(net.conv5(conv4[i:i + 1].to(device).float()), dim=1)
            local = local.flatten(2)[0].T.cpu().numpy()
            samples.append(local[rng.choice(len(local), min(per_image, len(local)), replace=False)])
    descs = np.ascontiguousarray(np.concatenate(samples), dtype=np.float32)
    k = min(cfg.num_clusters, len(descs))
    kmeans = faiss.Kmeans(descs.shape[1], k, niter=cfg.kmeans_iters, seed=seed, verbose=False)
    kmeans.train(descs)
    net.pool.init_from_clusters(kmeans.centroids, descs)


# queries whose descriptor distances to every frame are computed at once: one matrix product per block
MINING_BLOCK = 512


def mine_triplets(positions: np.ndarray, vlads: np.ndarray, cfg: NetVLADTrainConfig,
                  rng: np.random.Generator, groups: np.ndarray | None = None) -> list[tuple[int, int, np.ndarray]]:
    """(query, best positive, hardest negatives) for every frame that has positives and enough negatives
    and whose negatives violate the margin (the others give no gradient). With `groups` (the traverse of each
    frame), positives come from another traverse only: the same place under other cars and sun."""
    triplets = []
    order = rng.permutation(len(positions))
    for block in range(0, len(order), MINING_BLOCK):
        queries = order[block:block + MINING_BLOCK]
        for q, feat in zip(queries, squared_distances(vlads[queries], vlads), strict=True):
            triplets += _triplet(int(q), feat, positions, cfg, rng, groups)
    return triplets


def squared_distances(queries: np.ndarray, database: np.ndarray) -> np.ndarray:
    """(Q, N) squared Euclidean distances, as |q|^2 - 2 q.d + |d|^2 by one matrix product."""
    q, d = torch.from_numpy(np.ascontiguousarray(queries)), torch.from_numpy(np.ascontiguousarray(database))
    return ((q * q).sum(1)[:, None] - 2 * q @ d.T + (d * d).sum(1)[None]).numpy()


def _triplet(q: int, feat: np.ndarray, positions: np.ndarray, cfg: NetVLADTrainConfig, rng: np.random.Generator,
             groups: np.ndarray | None) -> list[tuple[int, int, np.ndarray]]:
    """Query q's (query, best positive, hardest negatives), or none; `feat` holds its descriptor distances."""
    gps = np.linalg.norm(positions - positions[q], axis=1)
    other = np.arange(len(positions)) != q if groups is None else groups != groups[q]
    pos = np.flatnonzero((gps <= cfg.pos_radius_m) & other)
    neg = np.flatnonzero(gps > cfg.neg_radius_m)
    if not len(pos) or len(neg) < cfg.n_neg:
        return []
    best_pos = pos[np.argmin(feat[pos])]
    pool = rng.choice(neg, max(cfg.n_neg, min(cfg.neg_pool, len(neg))), replace=False)
    hard = pool[np.argsort(feat[pool])[:cfg.n_neg]]
    return [(q, int(best_pos), hard)] if (feat[hard] < feat[best_pos] + cfg.margin).any() else []


def triplet_loss(q: torch.Tensor, p: torch.Tensor, n: torch.Tensor, margin: float) -> torch.Tensor:
    """NetVLAD eq. (7) on squared distances, averaged over negatives (B, n_neg) and the batch."""
    d_pos = ((q - p) ** 2).sum(-1, keepdim=True)
    d_neg = ((q[:, None] - n) ** 2).sum(-1)
    return torch.relu(d_pos + margin - d_neg).mean()


def held_out_recall(net: _Trainable, queries: torch.Tensor, database: torch.Tensor, query_xy: np.ndarray,
                    database_xy: np.ndarray, device, radius_m: float = 25.0) -> float:
    """R@1 at `radius_m` of held-out queries against a held-out database (cached conv4 maps of each), by
    nearest NetVLAD descriptor: the share of queries whose best match lies within the radius."""
    q, d = _vlads(net, queries, device).numpy(), _vlads(net, database, device).numpy()
    best = np.argmin(squared_distances(q, d), axis=1)
    return float(np.mean(np.linalg.norm(query_xy - database_xy[best], axis=1) <= radius_m))


class _NetVLADTask(TrainingTask):
    """NetVLAD's part of the training loop: a step is an epoch (mining, then the triplet batches); checkpoint 0
    holds the k-means centroids."""

    name, unit = "netvlad", "epoch"

    def __init__(self, sets: list, size: tuple[int, int], cfg: NetVLADTrainConfig, vgg_weights, device, log,
                 validation, seed: int, final: Path):
        self.sets, self.size, self.cfg, self.vgg_weights, self.device = sets, size, cfg, vgg_weights, device
        self.say, self.validation, self.seed, self.final = log, validation, seed, final
        if validation:
            self.score = Score("val_r1", True, validation[0].name)

    def finished(self) -> bool:
        return self.final.exists()

    def build(self) -> None:
        cfg, device, sets = self.cfg, self.device, self.sets
        vgg = VGG16Conv5()
        if self.vgg_weights:
            load_vgg16_weights(vgg, self.vgg_weights)
        self.model = NetVLADModel(cfg.num_clusters, num_pcs=None)
        self.model.encoder.load_state_dict(vgg.features.state_dict())
        self.model.to(device)
        self.net = _Trainable(self.model)
        self.optimiser = torch.optim.SGD(self.net.parameters(), lr=cfg.lr, momentum=cfg.momentum,
                                         weight_decay=cfg.weight_decay)
        names = " + ".join(f"{len(f)} frames of {f.name}" for f in sets)
        self.say(f"netvlad: caching conv1-conv4 of {names} at {self.size[0]}x{self.size[1]}")
        self.conv4 = torch.cat([_conv4_cache(self.model, f.batches(self.size, 16), device) for f in sets])
        self.positions = np.concatenate([f.positions for f in sets])
        self.groups = np.repeat(np.arange(len(sets)), [len(f) for f in sets]) if len(sets) > 1 else None
        self.val_maps = [_conv4_cache(self.model, f.batches(self.size, 16), device)
                         for f in self.validation] if self.validation else None

    def load_state(self, state: dict, step: int) -> None:
        self.model.load_state_dict(state["model"])
        if "optimiser" in state:
            self.optimiser.load_state_dict(state["optimiser"])
        self.tuples = state["tuples"]
        self.say(f"netvlad: resuming after epoch {step}")

    def begin(self, start: int, fresh: bool) -> None:
        if fresh:
            self.say("netvlad: centroids by faiss k-means")
            _init_clusters(self.net, self.conv4, self.cfg, self.seed, self.device)
            self.tuples = 0
        self.rng = np.random.default_rng(self.seed + start)

    def step(self, k: int) -> dict:
        cfg, net, epoch = self.cfg, self.net, k + 1
        net.train()
        triplets = mine_triplets(self.positions, _vlads(net, self.conv4, self.device).numpy(), cfg, self.rng,
                                 self.groups)
        losses = []
        bar = progress(range(0, len(triplets), cfg.batch_size), f"netvlad epoch {epoch}/{cfg.epochs}")
        for start in bar:
            chunk = triplets[start:start + cfg.batch_size]
            index = torch.tensor([i for q, p, negs in chunk for i in (q, p, *negs)])
            vlad = net(self.conv4[index].to(self.device)).view(len(chunk), 2 + cfg.n_neg, -1)
            loss = triplet_loss(vlad[:, 0], vlad[:, 1], vlad[:, 2:], cfg.margin)
            self.optimiser.zero_grad()
            loss.backward()
            self.optimiser.step()
            losses.append(loss.item())
            bar.set_postfix(loss=f"{loss.item():.4f}")
        self.tuples += len(triplets)
        self.epoch = {"epoch": epoch, "samples": self.tuples, "triplets": len(triplets),
                      "loss": float(np.mean(losses)) if losses else None}
        net.eval()
        return {}

    def summary(self, means: dict) -> dict:
        return self.epoch

    def validate(self, step: int) -> dict | None:
        queries, database = self.validation
        r1 = held_out_recall(self.net, *self.val_maps, queries.positions, database.positions, self.device)
        return {"step": step, "epoch": step, "samples": self.tuples, "val_r1": r1}

    def describe(self, record: dict) -> str:
        queries, database = self.validation
        return (f"netvlad epoch {record['epoch']}: held-out R@1 at 25 m {100 * record['val_r1']:.1f}% "
                f"({queries.name} against {database.name})")

    def state(self) -> dict:
        return {"model": self.model.state_dict(), "optimiser": self.optimiser.state_dict(), "tuples": self.tuples}

    def already_trained(self, run: RunDir, step: int, total: int) -> None:
        """A run killed after its last epoch goes straight on to the whitening."""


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
    cadence = Cadence(cfg.epochs, 1, 1, cfg.keep_checkpoints, 1 if validation else None, stopping=cfg.stopping,
                      checkpoint_at_start=True)
    if train(run, task, opening, cadence, alone(device)).step is None:
        return final
    net, model, conv4 = task.net, task.model, task.conv4
    net.eval()
    count = len(conv4)
    keep = spread_indices(count, cfg.max_pca_frames)
    num_pcs = model.set_wpca(_vlads(net, conv4[keep], device).numpy(), cfg.num_pcs)
    log(f"netvlad: whitening PCA to {num_pcs} dimensions on {len(keep)} frames")
    with atomic_path(final) as tmp:
        torch.save({"num_pcs": num_pcs, "state_dict": model.cpu().state_dict()}, tmp)
    write_json(run.path / "trained.json", {"frames": count, "traverse": " + ".join(Path(f.source).name for f in sets),
                                           "epochs": cfg.epochs, "num_pcs": num_pcs,
                                           "vgg_init": Path(vgg_weights).name if vgg_weights else "random init"})
    load_patchnetvlad(final)   # the file must load as any Patch-NetVLAD checkpoint does
    return final
