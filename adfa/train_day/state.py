"""What a day-depth checkpoint holds: the networks (four; two with known poses), Adam, the LR schedule, the
step and RNG states.

Everything is tensors, numbers, strings and containers of them, so `torch.load(weights_only=True)` reads it.
RNG states are kept per rank (each process draws its own noise and augmentation).
"""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from adfa.nets.day_depth import fit_networks


def rng_state() -> dict[str, Any]:
    """This process's torch, CUDA, NumPy and Python RNG states."""
    _, keys, pos, has_gauss, cached = np.random.get_state()
    state = {"torch": torch.get_rng_state(), "numpy_keys": torch.from_numpy(keys.astype(np.int64)),
             "numpy_rest": [int(pos), int(has_gauss), float(cached)], "python": list(random.getstate()[1]),
             "python_gauss": random.getstate()[2]}
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    pos, has_gauss, cached = state["numpy_rest"]
    np.random.set_state(("MT19937", state["numpy_keys"].numpy().astype(np.uint32), pos, has_gauss, cached))
    random.setstate((3, tuple(state["python"]), state["python_gauss"]))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def checkpoint_state(model: nn.Module, optimizer: torch.optim.Optimizer, scheduler: Any,
                     rng_states: list[dict[str, Any]]) -> dict[str, Any]:
    """What a day-depth checkpoint holds: the networks, Adam, the schedule and every rank's RNG states."""
    state = {name: getattr(model, name).state_dict() for name in model.network_names}
    state.update(optimizer=optimizer.state_dict(), scheduler=scheduler.state_dict(), rng=rng_states)
    return state


def restore(state: dict[str, Any], step: int, where: Path, model: nn.Module, optimizer: torch.optim.Optimizer,
            scheduler: Any, rank: int, world_size: int) -> None:
    """Continue from a checkpoint's `state` of `step`: networks, optimiser, schedule and this rank's RNG."""
    fit_networks(state, model, where)
    optimizer.load_state_dict(state["optimizer"])
    scheduler.load_state_dict(state["scheduler"])
    if len(state["rng"]) == world_size:
        set_rng_state(state["rng"][rank])
    else:  # another number of processes: no state to take over, so a fresh deterministic one
        torch.manual_seed(step * 1000 + rank)
