"""GPS triplets, NetVLAD's weak supervision (Arandjelovic et al. 2016, Sec. 4), for any descriptor network trained
on feature maps cached once: NetVLAD's conv5 + NetVLAD on VGG16's conv4 (baselines.vpr.netvlad_train), and the
pooling heads on F_d's conv5 (baselines.vpr.head_train).

For a query q, potential positives are the frames within `pos_radius_m` (10 m) and negatives those beyond
`neg_radius_m` (25 m). The best positive is the positive nearest in descriptor space, the negatives the `n_neg`
hardest of `neg_pool` sampled ones, and the loss is the triplet ranking loss of their eq. (7) on squared distances,
    L = sum_j max(0, d^2(q, p*) + m - d^2(q, n_j)),  m = 0.1,
minimised by SGD as pytorch-NetVlad (momentum 0.9, weight decay 1e-3), or by Adam as Radenovic et al. (TPAMI 2018)
train GeM. Held-out scoring: R@1 at 25 m of held-out queries against a held-out database.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch

from adfa.core.config import RECORDED_WHEN_SET, require_at_least, require_choice, require_positive
from adfa.core.errors import UserError
from adfa.core.runs import RunDir
from adfa.training.loop import Cadence, TrainingTask, progress
from adfa.training.stopping import Score, StoppingSettings

OPTIMISERS = ("sgd", "adam")


@dataclasses.dataclass(frozen=True)
class TripletConfig(StoppingSettings):
    """The mining, the loss and the optimiser of GPS-triplet training; a step of the loop is an epoch."""

    pos_radius_m: float = 10.0
    neg_radius_m: float = 25.0
    margin: float = 0.1
    n_neg: int = 10
    neg_pool: int = 1000
    epochs: int = 30
    batch_size: int = 4               # triplet tuples per update
    lr: float = 1e-4
    momentum: float = 0.9             # SGD's
    weight_decay: float = 1e-3
    keep_checkpoints: int = 1         # the newest (epoch) checkpoints kept (adfa.core.runs)
    # sgd: pytorch-NetVlad's; adam: Radenovic et al.'s for GeM and its whitening (recorded only when set)
    optimiser: str = dataclasses.field(default="sgd", metadata=RECORDED_WHEN_SET)

    def validate(self) -> TripletConfig:
        """Self, after checking the settings; UserError naming the first that does not fit."""
        require_choice("optimiser", self.optimiser, OPTIMISERS)
        require_at_least(self, 1, "n_neg", "neg_pool", "epochs", "batch_size", "keep_checkpoints")
        require_positive(self, "pos_radius_m", "margin", "lr")
        require_at_least(self, 0, "momentum", "weight_decay")
        if self.neg_radius_m < self.pos_radius_m:
            raise UserError(f"neg_radius_m {self.neg_radius_m} must be at least pos_radius_m {self.pos_radius_m}: "
                            "a frame cannot be both a positive and a negative")
        if self.neg_pool < self.n_neg:
            raise UserError(f"neg_pool {self.neg_pool} must hold at least n_neg {self.n_neg} negatives")
        return self


def epoch_cadence(cfg: TripletConfig, validated: bool) -> Cadence:
    """The loop's cadence of a triplet training: `epochs` steps, each logged and checkpointed (0: the state before
    the first, NetVLAD's k-means centroids), validated after each where there is held-out data."""
    return Cadence(cfg.epochs, 1, 1, cfg.keep_checkpoints, 1 if validated else None, stopping=cfg.stopping,
                   checkpoint_at_start=True)


# queries whose descriptor distances to every frame are computed at once: one matrix product per block
MINING_BLOCK = 512


def mine_triplets(positions: np.ndarray, descriptors: np.ndarray, cfg: TripletConfig, rng: np.random.Generator,
                  groups: np.ndarray | None = None) -> list[tuple[int, int, np.ndarray]]:
    """(query, best positive, hardest negatives) for every frame that has positives and enough negatives
    and whose negatives violate the margin (the others give no gradient). With `groups` (the traverse of each
    frame), positives come from another traverse only: the same place under other cars and sun."""
    triplets = []
    order = rng.permutation(len(positions))
    for block in range(0, len(order), MINING_BLOCK):
        queries = order[block:block + MINING_BLOCK]
        for q, feat in zip(queries, squared_distances(descriptors[queries], descriptors), strict=True):
            triplets += _triplet(int(q), feat, positions, cfg, rng, groups)
    return triplets


def squared_distances(queries: np.ndarray, database: np.ndarray) -> np.ndarray:
    """(Q, N) squared Euclidean distances, as |q|^2 - 2 q.d + |d|^2 by one matrix product."""
    q, d = torch.from_numpy(np.ascontiguousarray(queries)), torch.from_numpy(np.ascontiguousarray(database))
    return ((q * q).sum(1)[:, None] - 2 * q @ d.T + (d * d).sum(1)[None]).numpy()


def _triplet(q: int, feat: np.ndarray, positions: np.ndarray, cfg: TripletConfig, rng: np.random.Generator,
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


def triplet_update(net: torch.nn.Module, optimiser: torch.optim.Optimizer, maps: torch.Tensor, chunk: list,
                   margin: float, device) -> float:
    """One optimiser step on a batch of mined (q, p*, negatives) tuples of rows of the cached `maps`: eq. (7)'s
    loss (its value returned)."""
    index = torch.tensor([i for q, p, negs in chunk for i in (q, p, *negs)])
    out = net(maps[index].to(device)).view(len(chunk), len(index) // len(chunk), -1)
    loss = triplet_loss(out[:, 0], out[:, 1], out[:, 2:], margin)
    optimiser.zero_grad()
    loss.backward()
    optimiser.step()
    return loss.item()


def describe_cached(net: torch.nn.Module, maps: torch.Tensor, device, batch: int = 32) -> torch.Tensor:
    """The descriptors `net` gives cached feature maps, in batches, without gradients."""
    with torch.inference_mode():
        return torch.cat([net(maps[i:i + batch].to(device)).cpu() for i in range(0, len(maps), batch)])


def held_out_recall(net: torch.nn.Module, queries: torch.Tensor, database: torch.Tensor, query_xy: np.ndarray,
                    database_xy: np.ndarray, device, radius_m: float = 25.0) -> float:
    """R@1 at `radius_m` of held-out queries against a held-out database (cached feature maps of each), by
    nearest descriptor: the share of queries whose best match lies within the radius."""
    q, d = describe_cached(net, queries, device).numpy(), describe_cached(net, database, device).numpy()
    best = np.argmin(squared_distances(q, d), axis=1)
    return float(np.mean(np.linalg.norm(query_xy - database_xy[best], axis=1) <= radius_m))


class TripletTask(TrainingTask):
    """A descriptor network trained by the loop with GPS triplets on feature maps cached once: a step is an epoch
    (mining on every frame's descriptor, then the triplet batches), validated by held-out R@1 at 25 m (`val_r1`).

    Subclasses set `name` and `cached` (what the cache holds, for the log) and implement `build_net()` (sets
    `model`, the module a checkpoint holds, and `net`, cached maps -> descriptors), `cache(frames)` (the maps
    of a Frames set) and `initialise()` (a fresh run's start). `sets`: the training Frames (several traverses of
    the same streets: positives from another one); `validation`: (queries, database) Frames or None."""

    unit = "epoch"
    cached = "feature maps"

    def __init__(self, sets: list, size: tuple[int, int], cfg: TripletConfig, device, log, validation, seed: int,
                 final: Path):
        self.sets, self.size, self.cfg, self.device, self.say = sets, size, cfg, device, log
        self.validation, self.seed, self.final = validation, seed, final
        if validation:
            self.score = Score("val_r1", True, validation[0].name)

    def build_net(self) -> None:
        raise NotImplementedError

    def cache(self, frames) -> torch.Tensor:
        raise NotImplementedError

    def initialise(self) -> None:
        """A fresh run's start, before its first epoch."""

    def mining_rng(self, k: int) -> np.random.Generator:
        """The random draws of epoch k's negatives: a function of (seed, k), so a resumed run draws what an
        unbroken one would."""
        return np.random.default_rng([self.seed, k])

    def finished(self) -> bool:
        return self.final.exists()

    def build(self) -> None:
        cfg = self.cfg
        self.build_net()
        if cfg.optimiser == "adam":
            self.optimiser = torch.optim.Adam(self.net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        else:
            self.optimiser = torch.optim.SGD(self.net.parameters(), lr=cfg.lr, momentum=cfg.momentum,
                                             weight_decay=cfg.weight_decay)
        names = " + ".join(f"{len(f)} frames of {f.name}" for f in self.sets)
        self.say(f"{self.name}: caching {self.cached} of {names} at {self.size[0]}x{self.size[1]}")
        self.features = torch.cat([self.cache(f) for f in self.sets])
        self.positions = np.concatenate([f.positions for f in self.sets])
        self.groups = np.repeat(np.arange(len(self.sets)), [len(f) for f in self.sets]) if len(self.sets) > 1 else None
        self.val_maps = [self.cache(f) for f in self.validation] if self.validation else None

    def load_state(self, state: dict, step: int) -> None:
        self.model.load_state_dict(state["model"])
        if "optimiser" in state:
            self.optimiser.load_state_dict(state["optimiser"])
        self.tuples = state["tuples"]
        self.say(f"{self.name}: resuming after epoch {step}")

    def begin(self, start: int, fresh: bool) -> None:
        if fresh:
            self.initialise()
            self.tuples = 0

    def step(self, k: int) -> dict:
        cfg, net, epoch = self.cfg, self.net, k + 1
        net.train()
        triplets = mine_triplets(self.positions, describe_cached(net, self.features, self.device).numpy(), cfg,
                                 self.mining_rng(k), self.groups)
        losses = []
        bar = progress(range(0, len(triplets), cfg.batch_size), f"{self.name} epoch {epoch}/{cfg.epochs}")
        for start in bar:
            losses.append(triplet_update(net, self.optimiser, self.features, triplets[start:start + cfg.batch_size],
                                         cfg.margin, self.device))
            bar.set_postfix(loss=f"{losses[-1]:.4f}")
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
        return (f"{self.name} epoch {record['epoch']}: held-out R@1 at 25 m {100 * record['val_r1']:.1f}% "
                f"({queries.name} against {database.name})")

    def state(self) -> dict:
        return {"model": self.model.state_dict(), "optimiser": self.optimiser.state_dict(), "tuples": self.tuples}

    def already_trained(self, run: RunDir, step: int, total: int) -> None:
        """A run killed after its last epoch goes straight on to what follows training (the whitening, the file)."""
