"""Run-folder helpers shared by the adversarial trainers (train-night, train-cyclegan): the recorded config,
keeping only the newest checkpoint, finding what to resume from, reading the logged steps once each."""

from __future__ import annotations

import json
from typing import Any

from adfa.config import config_to_dict
from adfa.fileio import load_checkpoint, save_checkpoint
from adfa.runs import RunDir


def json_config(sources: dict[str, Any], config: Any) -> dict[str, Any]:
    """run.json's config: `sources` plus the training config under "train", as JSON reads it back (tuples
    become lists), so that a resumed run compares equal."""
    return json.loads(json.dumps({**sources, "train": config_to_dict(config)}))


def save_latest(run: RunDir, kind: str, step: int, state: dict[str, Any], meta: dict[str, Any]) -> None:
    """Write checkpoints/step-N.pt atomically, then remove the older ones (a kill in between keeps both)."""
    path = run.checkpoint_path(step)
    save_checkpoint(path, kind, state, {"step": step, **meta})
    for old in run.checkpoint_dir.glob("step-*.pt"):
        if old != path:
            old.unlink()


def resume_point(run: RunDir, kind: str, resume: bool, device: str = "cpu") -> tuple[dict | None, int]:
    """(state, step) of the newest checkpoint when resuming, else (None, 0)."""
    latest = run.latest_checkpoint() if resume else None
    if latest is None:
        return None, 0
    state, meta = load_checkpoint(latest, kind, map_location=str(device))
    return state, int(meta["step"])


def step_records(run: RunDir, key: str) -> list[dict[str, Any]]:
    """The logged records holding `key`, one per step (a resumed run re-logs the steps after its checkpoint:
    the later record wins), in step order."""
    by_step = {r["step"]: r for r in run.read_log() if key in r}
    return [by_step[s] for s in sorted(by_step)]
