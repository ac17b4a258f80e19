"""The order of training samples: resumable at any step and sharded over the processes of a run.

Epoch e visits the samples in the permutation seeded by seed + e (full batches only). Global batch k is
split into equal consecutive parts, one per rank, so batch k is known without loading batches 0..k-1: a
resumed run sees exactly the samples an unbroken one would (the role of DistributedSampler + set_epoch).
"""

from __future__ import annotations

from collections.abc import Iterator

import torch
from torch.utils.data import Sampler

from adfa.core.errors import UserError


class StepBatches(Sampler[list[int]]):
    """This rank's index lists for the global steps start..total-1 of batch size `batch_size` (all ranks)."""

    def __init__(self, num_samples: int, batch_size: int, seed: int, start: int, total: int,
                 rank: int = 0, world_size: int = 1):
        self.check(num_samples, batch_size, world_size)
        self.num_samples, self.batch_size, self.seed = num_samples, batch_size, seed
        self.start, self.total = start, total
        self.per_rank = batch_size // world_size
        self.offset = rank * self.per_rank

    @staticmethod
    def check(num_samples: int, batch_size: int, world_size: int) -> None:
        """UserError unless the samples fill a batch and the batch splits evenly over the processes."""
        if batch_size % world_size:
            raise UserError(f"batch size {batch_size} does not split over {world_size} processes")
        if num_samples < batch_size:
            raise UserError(f"{num_samples} training samples, fewer than one batch of {batch_size}")

    @property
    def steps_per_epoch(self) -> int:
        return self.num_samples // self.batch_size

    def __len__(self) -> int:
        return max(0, self.total - self.start)

    def __iter__(self) -> Iterator[list[int]]:
        perm, perm_epoch = None, -1
        for step in range(self.start, self.total):
            epoch, k = divmod(step, self.steps_per_epoch)
            if epoch != perm_epoch:
                perm = torch.randperm(self.num_samples, generator=torch.Generator().manual_seed(self.seed + epoch))
                perm_epoch = epoch
            first = k * self.batch_size + self.offset
            yield perm[first:first + self.per_rank].tolist()
