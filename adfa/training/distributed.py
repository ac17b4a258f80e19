"""One code path for a single process and for `torchrun --nproc_per_node N` (gloo on CPU, NCCL on GPU)."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch
import torch.distributed as dist

from adfa.core.errors import UserError


@dataclass(frozen=True)
class Context:
    rank: int
    world_size: int
    device: torch.device

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.world_size > 1


def setup(device: str) -> Context:
    """Join the process group that torchrun describes in the environment, or run alone."""
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise UserError("--device cuda: no CUDA device is available")
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local = int(os.environ.get("LOCAL_RANK", "0"))
    cuda = device.startswith("cuda")
    dev = torch.device("cuda", local) if cuda else torch.device(device)
    if cuda:
        torch.cuda.set_device(dev)
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if cuda else "gloo", rank=rank, world_size=world)
    return Context(rank, world, dev)


def teardown(ctx: Context) -> None:
    if ctx.distributed and dist.is_initialized():
        dist.destroy_process_group()


def on_main(ctx: Context, fn: Callable[[], Any]) -> Any:
    """Run `fn` on rank 0 only and hand its result to every rank; a UserError there is raised on all ranks."""
    result, error = None, None
    if ctx.is_main:
        try:
            result = fn()
        except UserError as err:
            error = str(err)
    if ctx.distributed:
        box = [result, error]
        dist.broadcast_object_list(box, src=0)
        result, error = box
    if error is not None:
        raise UserError(error)
    return result


def mean_over_ranks(ctx: Context, values: dict[str, torch.Tensor]) -> dict[str, float]:
    """The mean over ranks of each scalar, as floats (one all-reduce for all of them)."""
    keys = sorted(values)
    stacked = torch.stack([values[k].detach().float().to(ctx.device) for k in keys])
    if ctx.distributed:
        dist.all_reduce(stacked)
        stacked /= ctx.world_size
    return dict(zip(keys, stacked.tolist(), strict=True))


def gather(ctx: Context, obj: Any) -> list[Any]:
    """Every rank's `obj`, in rank order (on every rank)."""
    if not ctx.distributed:
        return [obj]
    out: list[Any] = [None] * ctx.world_size
    dist.all_gather_object(out, obj)
    return out
