"""Pooling heads on a depth encoder's conv5 (ResNet18 layer4: 512 channels after its ReLU), for `ours-vlad`,
`ours-gem` and their F_d controls `md2-vlad`, `md2-gem`.

- vlad: NetVLAD (Arandjelovic et al. 2016, eq. 4; baselines.vpr.netvlad) over the conv5 map, K * 512 dimensions,
  then the whitening PCA Patch-NetVLAD fits after training (add_pca.py) to at most 4096, L2-normalised.
- gem: generalised-mean pooling (Radenovic et al., TPAMI 2018, Sec. 3.1), per channel k
      f_k = (1/|X| sum_{x in X} x_k^p)^(1/p),  p learnt, from 3,
  L2-normalised, then their learnt whitening (a linear layer, trained end to end from the identity) and L2 again:
  512 dimensions.

A trained head is one file (HEAD_FILE in its run folder, read with `torch.load(weights_only=True)`): the run kind,
its record (the head's settings and the F_d it was trained on: the day run and the sha256 of F_d's weights,
`adfa.core.fileio.state_digest`) and its state_dict.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from adfa.core.errors import UserError
from adfa.core.fileio import atomic_path, read_torch_file
from adfa.core.run_kinds import VPR_HEAD
from baselines.vpr.netvlad import NetVLAD, Whitened

HEADS = ("vlad", "gem")
CONV5_CHANNELS = 512   # ResNet18's layer4
HEAD_FILE = "head.pt"


class GeM(nn.Module):
    """Generalised-mean pooling with a learnt exponent p: (N, C, H, W) -> (N, C); p = 1 is average pooling, p -> inf
    max pooling."""

    def __init__(self, p: float = 3.0, eps: float = 1e-6):
        super().__init__()
        self.p = nn.Parameter(torch.tensor(float(p)))
        self.eps = eps

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.clamp(min=self.eps).pow(self.p).mean(dim=(2, 3)).pow(1.0 / self.p)


class GeMHead(nn.Module):
    """GeM -> L2 -> learnt whitening -> L2."""

    def __init__(self, dim: int = CONV5_CHANNELS, p: float = 3.0):
        super().__init__()
        self.pool = GeM(p)
        self.whiten = nn.Linear(dim, dim)
        with torch.no_grad():
            self.whiten.weight.copy_(torch.eye(dim))
            self.whiten.bias.zero_()

    def forward(self, conv5: torch.Tensor) -> torch.Tensor:
        return F.normalize(self.whiten(F.normalize(self.pool(conv5.float()), dim=1)), dim=1)


class VLADHead(Whitened, nn.Module):
    """NetVLAD -> WPCA and L2 (once fitted)."""

    def __init__(self, num_clusters: int, dim: int = CONV5_CHANNELS, num_pcs: int | None = None):
        super().__init__()
        self.pool = NetVLAD(num_clusters, dim)
        if num_pcs:
            self.add_wpca(num_pcs)

    def forward(self, conv5: torch.Tensor) -> torch.Tensor:
        return self.whitened(self.pool(conv5.float()))


def new_head(head: str, num_clusters: int, num_pcs: int | None = None, p: float = 3.0) -> nn.Module:
    """An untrained head of type `head` (HEADS): `num_clusters` and `num_pcs` (its fitted WPCA, None before) for
    vlad, the initial `p` for gem."""
    if head not in HEADS:
        raise UserError(f"head {head!r}: choose one of {', '.join(HEADS)}")
    return VLADHead(num_clusters, num_pcs=num_pcs) if head == "vlad" else GeMHead(p=p)


def save_head(path: Path, head: nn.Module, record: dict[str, Any]) -> Path:
    """The trained head's file, written atomically: `record` holds its settings (head, num_clusters, num_pcs) and the
    F_d it was trained on (day_model, day_encoder_sha256)."""
    with atomic_path(path) as tmp:
        torch.save({"kind": VPR_HEAD, "record": record,
                    "state_dict": {k: v.detach().cpu() for k, v in head.state_dict().items()}}, tmp)
    return path


def load_head(path: Path) -> tuple[nn.Module, dict[str, Any]]:
    """(the head, its record) of a file `save_head` wrote; a UserError names a file of anything else."""
    found = read_torch_file(path, "head file not found (vpr-night train-baseline --method ours-vlad or ours-gem "
                                  "writes one)", "head file")
    if not isinstance(found, dict) or found.get("kind") != VPR_HEAD:
        raise UserError(f"{path}: not a trained head (vpr-night train-baseline --method ours-vlad or ours-gem "
                        "writes one)")
    record = found["record"]
    head = new_head(record["head"], record["num_clusters"], record["num_pcs"])
    try:
        head.load_state_dict(found["state_dict"], strict=True)
    except RuntimeError as err:
        raise UserError(f"{path}: does not fit a {record['head']} head: {err}") from None
    return head.eval(), record
