"""Endless shuffled batches of unpaired images (key `color`, (3, H, W) in [0, 1]) for adversarial training.

Epoch e visits the images in the order of a permutation seeded by seed + e (full batches only), so batch k of
a run is known without loading batches 0..k-1: a resumed run sees exactly the batches an unbroken one would.
"""

from __future__ import annotations

from collections.abc import Iterator

import torch
from torch.utils.data import DataLoader, Dataset

from adfa.core.errors import UserError


def _batch_indices(n: int, batch_size: int, seed: int, start: int) -> Iterator[list[int]]:
    per_epoch = n // batch_size
    epoch, offset = divmod(start, per_epoch)
    while True:
        perm = torch.randperm(n, generator=torch.Generator().manual_seed(seed + epoch)).tolist()
        for b in range(offset, per_epoch):
            yield perm[b * batch_size:(b + 1) * batch_size]
        epoch, offset = epoch + 1, 0


def endless_batches(dataset: Dataset, batch_size: int, seed: int, name: str, start: int = 0, num_workers: int = 0,
                    device: str | torch.device = "cpu") -> Iterator[torch.Tensor]:
    """(B, 3, H, W) batches of `dataset`'s `color` forever, beginning with batch number `start`."""
    if len(dataset) < batch_size:
        raise UserError(f"{name}: {len(dataset)} images, fewer than one batch of {batch_size}")
    loader = DataLoader(dataset, batch_sampler=_batch_indices(len(dataset), batch_size, seed, start),
                        num_workers=num_workers)
    for batch in loader:
        yield batch["color"].to(device, non_blocking=True)
