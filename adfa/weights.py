"""Shipped weights: a trained run reduced to what prediction needs, in float16, with a manifest.

`export_weights(run, out)` writes `out/` as a run folder that every command taking a run reads unchanged:
`run.json` (the run's record, `adfa.runs`; a night-encoder run's `inputs.day_model` rewritten relative to
`out`, e.g. `../md2-day`) and `checkpoints/step-N.pt`, the networks alone (no optimiser, schedule or RNG
states; the discriminators dropped), floating tensors in float16 and loaded back into float32 networks.
`write_manifest` records each file's sha256 beside what made it; `verify_manifest` checks them.

Format (pinned by tests/test_weights.py): checkpoints as `adfa.fileio.save_checkpoint` writes them (with the
sha256 of their content, verified on load), loadable with `torch.load(weights_only=True)`; day-depth state
keys `day_encoder`, `depth_decoder`; night-encoder state key `night_encoder`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

from adfa.cli_tools import UserError
from adfa.fileio import TEMP_MARK, file_sha256, load_checkpoint, read_json, save_checkpoint, write_json
from adfa.locks import LOCK_NAME
from adfa.runs import RunDir, code_version

MANIFEST = "manifest.json"
# the networks a run kind's loader reads (the pose networks where the day model trained with one: its loader
# builds them from the config)
NETWORKS = {"day-depth": ("day_encoder", "depth_decoder", "pose_encoder", "pose_decoder"),
            "night-encoder": ("night_encoder",)}
REQUIRED = {"day-depth": ("day_encoder", "depth_decoder"), "night-encoder": ("night_encoder",)}


def _half(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {k: v.detach().cpu().half() if v.is_floating_point() else v.detach().cpu() for k, v in state.items()}


def export_weights(run_dir: str | os.PathLike, out: str | os.PathLike, day_model: str | None = None) -> Path:
    """Write the float16 weights of `run_dir`'s newest checkpoint into the folder `out`; `day_model` replaces
    a night-encoder run's day-model path (relative to `out`). Returns the checkpoint written."""
    run, out = RunDir(run_dir), RunDir(out)
    info = run.info()
    kind = info["kind"]
    if kind not in NETWORKS:
        raise UserError(f"{run.path}: a {kind!r} run; shipped weights are made of {', '.join(NETWORKS)} runs")
    latest = run.require_checkpoint()
    state, meta = load_checkpoint(latest, kind)
    missing = [n for n in REQUIRED[kind] if n not in state]
    if missing:
        raise UserError(f"{latest}: holds no {', '.join(missing)} weights")
    inputs = dict(info["inputs"])
    if day_model is not None:
        inputs["day_model"] = day_model
    elif kind == "night-encoder":
        raise UserError("a night-encoder run's weights need `day_model`: the shipped day model's folder, relative "
                        "to the output (e.g. ../md2-day)")
    out.path.mkdir(parents=True, exist_ok=True)
    for old in out.checkpoint_dir.glob("step-*.pt"):
        old.unlink()
    write_json(out.info_path, {**info, "inputs": inputs, "exported_from": str(run.path.resolve()),
                               "exported_by": code_version()})
    path = out.checkpoint_path(int(meta["step"]))
    save_checkpoint(path, kind, {n: _half(state[n]) for n in NETWORKS[kind] if n in state},
                    {k: v for k, v in meta.items() if k in ("step", "config", "total_steps", "adapt_stages")})
    return path


def write_manifest(root: str | os.PathLike, folders: list[str], record: dict[str, Any]) -> Path:
    """`root/manifest.json`: the sha256 and size of every file in the weight folders (not their locks nor a
    killed writer's temporaries), plus `record` (the command, commit, town and metrics that made them)."""
    root = Path(root)
    files = {str(p.relative_to(root)): {"sha256": file_sha256(p), "bytes": p.stat().st_size}
             for name in folders for p in sorted((root / name).rglob("*"))
             if p.is_file() and p.name != LOCK_NAME and TEMP_MARK not in p.name}
    path = root / MANIFEST
    write_json(path, {**record, "files": files})
    return path


def verify_manifest(root: str | os.PathLike) -> dict[str, Any]:
    """The manifest of `root`, after checking that every file it lists exists with its recorded sha256."""
    root = Path(root)
    manifest = read_json(root / MANIFEST)
    for name, entry in manifest["files"].items():
        path = root / name
        if not path.is_file():
            raise UserError(f"{path}: listed in {root / MANIFEST} but missing")
        if file_sha256(path) != entry["sha256"]:
            raise UserError(f"{path}: sha256 differs from {root / MANIFEST} (damaged or replaced)")
    return manifest
