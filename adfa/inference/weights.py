"""Shipped weights: a trained run reduced to what prediction needs, in float16, with a manifest.

`export_weights(run, out)` writes `out/` as a run folder that every command taking a run reads unchanged:
`run.json` (the run's record, `adfa.core.runs`; a night-encoder run's `inputs.day_model` rewritten relative to
`out`, e.g. `../md2-day`, and every absolute path among its inputs and settings in `adfa.core.paths.portable`
form) and `checkpoints/step-N.pt`, the networks alone (no optimiser, schedule or RNG
states; the discriminators dropped), floating tensors in float16 and loaded back into float32 networks.
It never replaces a run, nor exported weights without `overwrite`, and a folder is never half of two exports.
The manifest that lists shipped weights is `adfa.inference.manifest`'s.

Format (pinned by tests/test_weights.py): checkpoints as `adfa.core.fileio.save_checkpoint` writes them (with the
sha256 of their content, verified on load), loadable with `torch.load(weights_only=True)`; day-depth state
keys `day_encoder`, `depth_decoder`; night-encoder state key `night_encoder`.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from adfa.core.errors import UserError
from adfa.core.fileio import (
    atomic_folder,
    load_checkpoint,
    read_json,
    save_checkpoint,
    write_json,
)
from adfa.core.locks import locked, out_entries
from adfa.core.paths import portable, portable_record
from adfa.core.run_kinds import DAY_DEPTH, MONODEPTH2, NIGHT_ENCODER
from adfa.core.runs import RunDir, code_version
from adfa.inference.manifest import covering_manifest

# the networks a run kind's loader reads (the pose networks where the day model trained with one: its loader
# builds them from the config)
NETWORKS = {DAY_DEPTH: ("day_encoder", "depth_decoder", "pose_encoder", "pose_decoder"),
            NIGHT_ENCODER: ("night_encoder",)}
REQUIRED = {DAY_DEPTH: ("day_encoder", "depth_decoder"), NIGHT_ENCODER: ("night_encoder",)}
DAY_MODELS = (DAY_DEPTH, MONODEPTH2)  # the run kinds a night encoder's day model may be


def _half(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {k: v.detach().cpu().half() if v.is_floating_point() else v.detach().cpu() for k, v in state.items()}


def export_weights(run_dir: str | os.PathLike, out: str | os.PathLike, day_model: str | None = None, *,
                   overwrite: bool = False, wait: bool = False) -> Path:
    """Write the float16 weights of `run_dir`'s newest checkpoint into the folder `out`; `day_model` replaces
    a night-encoder run's day-model path (relative to `out`). Returns the checkpoint written.

    Every input is checked before anything is written, and `out` is never a run's own folder, inside it or
    around it. `out` must be new, empty, or (with `overwrite`) exported weights no manifest lists: a training
    run is never replaced. Under `out`'s lock (`wait`: for another writer), the export is staged beside `out`,
    loaded back as a predictor, and only then takes `out`'s place (`adfa.core.fileio.atomic_folder`)."""
    run, out = RunDir(run_dir), Path(out)
    check_apart(run.path, out)
    info = run.info()
    kind = info["kind"]
    if kind not in NETWORKS:
        raise UserError(f"{run.path}: a {kind!r} run; shipped weights are made of {', '.join(NETWORKS)} runs")
    latest = run.require_checkpoint()
    state, meta = load_checkpoint(latest, kind)
    missing = [n for n in REQUIRED[kind] if n not in state]
    if missing:
        raise UserError(f"{latest}: holds no {', '.join(missing)} weights")
    inputs = portable_record(info["inputs"], out)
    config = portable_record(info.get("config", {}), out)   # path-valued settings (train-day's --pretrained)
    if day_model is not None:
        _check_day_model(out, day_model)
        inputs["day_model"] = day_model
    elif kind == NIGHT_ENCODER:
        raise UserError("a night-encoder run's weights need `day_model`: the shipped day model's folder, relative "
                        "to the output (e.g. ../md2-day)")
    with locked(out, folder=False, wait=wait):
        _check_replaceable(out, overwrite)
        with atomic_folder(out) as staging:
            staged = RunDir(staging)
            write_json(staged.info_path, {**info, "inputs": inputs, "config": config,
                                          "exported_from": portable(run.path, out), "exported_by": code_version()})
            kept = {k: v for k, v in meta.items() if k in ("step", "config", "total_steps", "adapt_stages")}
            if isinstance(kept.get("config"), dict):
                kept["config"] = portable_record(kept["config"], out)
            save_checkpoint(staged.checkpoint_path(int(meta["step"])), kind,
                            {n: _half(state[n]) for n in NETWORKS[kind] if n in state}, kept)
            _check_loads(staging, run.path)
    return RunDir(out).checkpoint_path(int(meta["step"]))


def check_apart(run: Path, out: Path, flag: str = "--run") -> None:
    """`out` is neither the run's folder (given as `flag`) nor inside it nor around it: writing `out` never
    replaces a run."""
    r, o = run.resolve(), out.resolve()
    if r == o:
        raise UserError(f"--out {out} is the {flag} folder: writing into it would replace the run's checkpoints; "
                        "choose another --out")
    if r in o.parents:
        raise UserError(f"--out {out} lies inside the {flag} folder {run}; choose a folder outside the run")
    if o in r.parents:
        raise UserError(f"{flag} {run} lies inside --out {out}, which would be replaced; choose another --out")


def _check_day_model(out: Path, day_model: str) -> None:
    """A night run's `day_model` (relative to `out`) names a day model's run folder outside `out`."""
    path = (out / day_model).resolve()  # as it resolves once `out` exists (an absolute `day_model` stays)
    where = f"--day-model {day_model} (relative to --out)"
    if path == out.resolve() or out.resolve() in path.parents:
        raise UserError(f"{where}: lies inside --out, which the export replaces; export the day model beside it")
    try:
        day_kind = RunDir(path).info()["kind"]
    except UserError as err:
        raise UserError(f"{where}: {err}") from None
    if day_kind not in DAY_MODELS:
        raise UserError(f"{where}: {path} holds a {day_kind!r} run; a night encoder's day model is a "
                        f"{' or '.join(map(repr, DAY_MODELS))} run")


def _check_replaceable(out: Path, overwrite: bool) -> None:
    """`out` is new or empty, or exported weights (run.json with `exported_from`, checkpoints/) that `overwrite`
    replaces and no manifest lists."""
    covering = covering_manifest(out)
    if covering is not None:
        raise UserError(f"--out {out}: shipped weights listed in {covering[0]}; re-export them all with "
                        "`vpr-night reference-results --weights-out`, or remove the manifest first")
    entries = out_entries(out)
    if not entries:
        return
    try:
        record = read_json(out / "run.json") if (out / "run.json").is_file() else None
    except UserError:
        record = None
    if isinstance(record, dict) and "exported_from" not in record:
        raise UserError(f"--out {out}: holds a {record.get('kind')!r} training run; export-weights never "
                        "overwrites a run: choose another --out")
    others = [name for name in entries if name not in ("run.json", "checkpoints")]
    if not isinstance(record, dict) or others:
        raise UserError(f"--out {out}: not empty and not exported weights (holds {(others or entries)[0]}); "
                        "choose another --out")
    if not overwrite:
        raise UserError(f"--out {out}: already holds exported weights (of {record['exported_from']}); pass "
                        "--overwrite to replace them")


def _check_loads(staging: Path, run: Path) -> None:
    """The staged export loads as a predictor (its relative day model resolves as it will from `out`)."""
    from adfa.inference.predictor import load_predictor

    try:
        load_predictor(staging)
    except UserError as err:
        raise UserError(f"--run {run}: the exported weights would not load ({err}); nothing was written") from None
