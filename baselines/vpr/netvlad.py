"""NetVLAD (Arandjelovic et al., CVPR 2016) on VGG16 conv5_3, with whitening PCA: the paper's `NV`.

Module names follow Patch-NetVLAD's checkpoints (`state_dict` keys `encoder.0..28`, `pool.centroids`,
`pool.conv.weight` [+ `pool.conv.bias` for vladv2], `WPCA.0.weight/bias`), so its `.pth.tar` files load
strictly. The VLAD of a conv5 map x (local descriptors x_i, L2-normalised) is, per cluster k (NetVLAD eq. 4),
    V_k = sum_i a_k(x_i) (x_i - c_k),   a_k(x_i) = softmax_k(w_k . x_i + b_k),
intra-normalised per cluster, flattened (cluster-major) and L2-normalised; WPCA is a 1x1 convolution
(= a linear map) to `num_pcs` dimensions followed by L2 normalisation.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from adfa.core.errors import UserError
from adfa.core.fileio import read_torch_file
from baselines.vpr.vgg import CONV5_CHANNELS, vgg16_conv5_layers

NUM_CLUSTERS = 64
NUM_PCS = 4096


class NetVLAD(nn.Module):
    def __init__(self, num_clusters: int = NUM_CLUSTERS, dim: int = CONV5_CHANNELS, vladv2: bool = False):
        super().__init__()
        self.conv = nn.Conv2d(dim, num_clusters, 1, bias=vladv2)
        self.centroids = nn.Parameter(torch.rand(num_clusters, dim))

    @property
    def out_dim(self) -> int:
        return self.centroids.numel()

    def init_from_clusters(self, centroids: np.ndarray, descriptors: np.ndarray) -> None:
        """vladv1 initialisation from k-means `centroids` of L2-normalised conv5 `descriptors`: w_k = alpha
        c_k/|c_k|, with alpha so that the best and second-best assignments differ by a factor 100 on average
        (as pytorch-NetVlad and Patch-NetVLAD do)."""
        assign = centroids / np.linalg.norm(centroids, axis=1, keepdims=True)
        dots = np.sort(assign @ descriptors.T, axis=0)[::-1]
        alpha = float(-np.log(0.01) / np.mean(dots[0] - dots[1]))
        with torch.no_grad():
            self.centroids.copy_(torch.from_numpy(centroids))
            self.conv.weight.copy_(torch.from_numpy(alpha * assign)[:, :, None, None])
            if self.conv.bias is not None:
                self.conv.bias.zero_()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.normalize(x, dim=1).flatten(2)                                   # (N, C, L)
        soft = F.softmax(self.conv.forward(x[..., None]).squeeze(-1), dim=1)   # (N, K, L)
        vlad = torch.einsum("nkl,ncl->nkc", soft, x) - soft.sum(-1, keepdim=True) * self.centroids
        return F.normalize(F.normalize(vlad, dim=2).flatten(1), dim=1)


class Whitened:
    """The whitening PCA after a module's `pool` (a NetVLAD layer): `WPCA`, a 1x1 convolution (Patch-NetVLAD's
    key names), present once fitted or loaded."""

    pool: NetVLAD

    def wpca(self, vlad: torch.Tensor) -> torch.Tensor:
        """The 1x1 WPCA convolution as the matrix product it is, in float32 even under autocast: torch's CPU
        path for a 1x1 convolution on a 1x1 map was 8x slower, and autocast would re-cast its 134M weights to
        bfloat16 on every batch (more time than VGG16's convolutions in bfloat16)."""
        conv = self.WPCA[0]
        with torch.autocast(vlad.device.type, enabled=False):
            return F.normalize(F.linear(vlad.float(), conv.weight.flatten(1), conv.bias), dim=1)

    def whitened(self, vlad: torch.Tensor) -> torch.Tensor:
        """`vlad` through WPCA and L2 normalisation once there is one, else as it is."""
        return self.wpca(vlad) if hasattr(self, "WPCA") else vlad

    def add_wpca(self, num_pcs: int) -> None:
        """An unfitted WPCA to `num_pcs` dimensions (for loading a fitted one)."""
        self.WPCA = nn.Sequential(nn.Conv2d(self.pool.out_dim, num_pcs, 1))

    def set_wpca(self, vlads: np.ndarray, num_pcs: int) -> int:
        """Fit whitening PCA on VLAD vectors (rows), as Patch-NetVLAD's add_pca.py: W = diag(1/sqrt(lambda))
        U^T, b = -W mu. With fewer vectors than `num_pcs`, the rank (rows - 1) is the limit; returns the
        number of components kept."""
        mu = vlads.mean(axis=0)
        centred = (vlads - mu).astype(np.float64)
        _, s, vt = np.linalg.svd(centred, full_matrices=False)   # Gram-sized SVD when rows < dims
        keep = int(min(num_pcs, max(1, len(vlads) - 1), int((s > 1e-6 * s[0]).sum())))
        lams = s[:keep] ** 2 / max(1, len(vlads) - 1)
        w = vt[:keep] / np.sqrt(lams + 1e-9)[:, None]
        self.add_wpca(keep)
        conv = self.WPCA[0]
        with torch.no_grad():
            conv.weight.copy_(torch.from_numpy(w).float()[:, :, None, None])
            conv.bias.copy_(torch.from_numpy(-(w @ mu)).float())
        return keep


class NetVLADModel(Whitened, nn.Module):
    """VGG16 conv5_3 (`encoder`) -> NetVLAD (`pool`) -> WPCA (optional until fitted)."""

    def __init__(self, num_clusters: int = NUM_CLUSTERS, num_pcs: int | None = NUM_PCS, vladv2: bool = False):
        super().__init__()
        self.encoder = nn.Sequential(*vgg16_conv5_layers())
        self.pool = NetVLAD(num_clusters, CONV5_CHANNELS, vladv2)
        if num_pcs:
            self.add_wpca(num_pcs)
        self.register_buffer("mean", torch.tensor((0.485, 0.456, 0.406)).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor((0.229, 0.224, 0.225)).view(1, 3, 1, 1), persistent=False)

    def conv5(self, images: torch.Tensor) -> torch.Tensor:
        """images (B, 3, H, W) in [0, 1] (ImageNet normalisation inside) -> conv5_3 before ReLU."""
        return self.encoder((images - self.mean) / self.std)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.whitened(self.pool(self.conv5(images)))


def load_patchnetvlad(path: str | Path) -> NetVLADModel:
    """A NetVLADModel from a Patch-NetVLAD `.pth.tar` (or a bare state_dict with the same keys)."""
    path = Path(path)
    checkpoint = read_torch_file(path, "NetVLAD checkpoint not found (nothing is downloaded at run time)")
    state = checkpoint.get("state_dict", checkpoint) if isinstance(checkpoint, dict) else None
    if not isinstance(state, dict) or "pool.centroids" not in state:
        raise UserError(f"{path}: not a Patch-NetVLAD checkpoint (no state_dict with pool.centroids)")
    num_pcs = state["WPCA.0.bias"].shape[0] if "WPCA.0.bias" in state else None
    model = NetVLADModel(state["pool.centroids"].shape[0], num_pcs, vladv2="pool.conv.bias" in state)
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as err:
        raise UserError(f"{path}: does not fit VGG16 + NetVLAD + WPCA: {err}") from None
    return model
