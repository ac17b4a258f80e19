"""Depth predictors from run folders, whatever trained them: `load_predictor(run_dir, device)`.

The run's `run.json` kind picks its loader among the `adfa.predictors` entry points (pyproject.toml), each a
`load(run_dir, device) -> predictor`: "day-depth" is G_d(F_d(I)) of an `adfa train-day` run, "night-encoder"
G_d(F_n(I)) of an `adfa train-night` run, "monodepth2" that of a published Monodepth2 model
(`adfa import-monodepth2`), and "cyclegan" the CycleGAN cascade, which `baselines` contributes the same way. A
checkpoint from another architecture or a config this version does not know is a UserError naming the mismatch.
Shipped weights (a folder that a manifest.json beside it lists, `adfa.inference.weights.verify_weights`) load only with
every file as the manifest records it.
"""

from __future__ import annotations

from importlib.metadata import entry_points
from pathlib import Path

import torch

from adfa.core.errors import UserError
from adfa.core.runs import RunDir
from adfa.inference.depth_predictor import DepthPredictor

PREDICTORS = "adfa.predictors"  # the entry-point group of the depth predictors, by run kind


def load_day_depth(run_dir: str | Path, device: str | torch.device = "cpu") -> DepthPredictor:
    """G_d(F_d(I)) of an `adfa train-day` run."""
    from adfa.nets.day_depth import DayDepthArchitecture, DayDepthModel, load_networks

    run = RunDir(run_dir)
    try:
        arch = DayDepthArchitecture.from_run_config(run.info()["config"])
    except (UserError, TypeError) as err:
        raise UserError(f"{run.info_path}: the run's config does not fit this version: {err}") from None
    model = DayDepthModel(arch)
    load_networks(run.require_checkpoint(), model, map_location=str(device))
    return DepthPredictor(model.day_encoder, model.depth_decoder, (arch.height, arch.width), arch.disparity,
                          device, arch.depth_unit_m)


def load_night_encoder_run(run_dir: str | Path, device: str | torch.device = "cpu") -> DepthPredictor:
    """G_d(F_n(I)) of an `adfa train-night` run: its day run's predictor with F_n as the encoder."""
    from adfa.inference.night_encoder import load_night_encoder

    run = RunDir(run_dir)
    predictor = load_predictor(run.day_model(), device)
    predictor.encoder = load_night_encoder(run, predictor.encoder, device)
    return predictor


def _loader(kind: str):
    """The `adfa.predictors` entry point of a run kind."""
    plugins = {ep.name: ep for ep in entry_points(group=PREDICTORS)}
    if kind not in plugins:
        raise UserError(f"no depth predictor for runs of kind {kind!r} (known: {', '.join(sorted(plugins))})")
    return plugins[kind].load()


def load_predictor(run_dir: str | Path, device: str | torch.device = "cpu") -> DepthPredictor:
    """The depth predictor of the run in `run_dir`, on `device`, in eval mode, with the run's `preprocessing`
    (`adfa.core.preprocessing.Preprocessing`: the crop every consumer cuts from a frame before resizing it)."""
    from adfa.core.preprocessing import Preprocessing
    from adfa.inference.manifest import verify_weights

    verify_weights(run_dir)
    run = RunDir(run_dir)
    info = run.info()
    try:
        loader = _loader(info.get("kind"))
    except UserError as err:
        raise UserError(f"{run.info_path}: {err}") from None
    predictor = loader(run.path, device)
    recorded = info["preprocessing"]
    predictor.preprocessing = Preprocessing.from_dict(recorded) if recorded else Preprocessing(predictor.input_size)
    return predictor
