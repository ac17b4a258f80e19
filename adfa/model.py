"""Depth predictors from run folders, whatever trained them: `load_predictor(run_dir, device)`.

The run's `run.json` kind picks the loader in `LOADERS`; "day-depth" is G_d(F_d(I)) of an `adfa train-day`
run, "monodepth2" that of a published Monodepth2 model (`adfa import-monodepth2`). A checkpoint from another
architecture or a config this version does not know is a UserError naming the mismatch.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from importlib.metadata import entry_points
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

from adfa.cli_tools import UserError
from adfa.runs import RunDir


class DepthPredictor:
    """Depth = `depth_unit_m` / disparity of `decoder(encoder(images))` at the model's `input_size` (H, W).

    Images of another size are resized (bilinear) to `input_size` and the depth back to theirs. Monocular
    depth has the scale of the training sequences only (unit 1); a model trained with known poses predicts
    metres. Evaluation median-scales either per image.
    """

    def __init__(self, encoder: nn.Module, decoder: nn.Module, input_size: tuple[int, int], disparity: str,
                 device: str | torch.device = "cpu", depth_unit_m: float = 1.0, resize: str = "area"):
        self.encoder = encoder.to(device).eval()
        self.decoder = decoder.to(device).eval()
        self.input_size = tuple(input_size)
        self.disparity = disparity
        self.depth_unit_m = depth_unit_m
        self.resize = resize  # the filter that brings images to input_size (adfa.data.images.RESIZE_FILTERS)
        self.device = torch.device(device)

    @torch.no_grad()
    def predict_disparity(self, images: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) in [0, 1] -> the decoder's sigmoid disparity (B, 1, h, w) at `input_size`."""
        if images.ndim != 4 or images.shape[1] != 3:
            raise UserError(f"predict_depth takes (B, 3, H, W) images, got shape {tuple(images.shape)}")
        x = images.to(self.device, torch.float32)
        if tuple(x.shape[-2:]) != self.input_size:
            x = F.interpolate(x, self.input_size, mode="bilinear", align_corners=False)
        return self.decoder(self.encoder(x))[0]

    @torch.no_grad()
    def predict_depth(self, images: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) in [0, 1] -> depth (B, 1, H, W)."""
        from adfa.nets.depth_decoder import disp_to_depth

        disp = self.predict_disparity(images)
        if tuple(disp.shape[-2:]) != tuple(images.shape[-2:]):
            disp = F.interpolate(disp, images.shape[-2:], mode="bilinear", align_corners=False)
        return disp_to_depth(disp, self.disparity)[1] * self.depth_unit_m


def _load_day_depth(run: RunDir, info: dict, device: str | torch.device) -> DepthPredictor:
    from adfa.config import config_from_dict
    from adfa.train_day import state
    from adfa.train_day.config import TrainDayConfig
    from adfa.train_day.networks import DayDepthModel

    try:
        # the checkpoint brings the weights: the pretrained file it started from need not exist any more
        config = dataclasses.replace(config_from_dict(TrainDayConfig, info["config"]), pretrained="").validate()
    except (UserError, TypeError) as err:
        raise UserError(f"{run.info_path}: the run's config does not fit this version: {err}") from None
    model = DayDepthModel(config)
    state.load_networks(run.require_checkpoint(), model, map_location=str(device))
    return DepthPredictor(model.day_encoder, model.depth_decoder, (config.height, config.width),
                          config.disparity, device, config.depth_unit_m)


def _load_night_encoder(run: RunDir, info: dict, device: str | torch.device) -> DepthPredictor:
    """G_d(F_n(I)) of an `adfa train-night` run: its day run's predictor with F_n as the encoder."""
    from adfa.train_night.predictor import load_night_predictor

    return load_night_predictor(run.path, device)


def _load_monodepth2(run: RunDir, info: dict, device: str | torch.device) -> DepthPredictor:
    """G_d(F_d(I)) of a Monodepth2 model imported by `adfa import-monodepth2`."""
    from adfa.monodepth2 import load_monodepth2_run

    return load_monodepth2_run(run, info, device)


LOADERS: dict[str, Callable[[RunDir, dict, str | torch.device], DepthPredictor]] = {
    "day-depth": _load_day_depth,
    "night-encoder": _load_night_encoder,
    "monodepth2": _load_monodepth2,
}


def _loader(kind: str):
    """The loader of a run kind: built in, or contributed through the `adfa.predictors` entry points (the
    CycleGAN cascade lives in `baselines`, which builds on `adfa`)."""
    if kind in LOADERS:
        return LOADERS[kind]
    plugins = {ep.name: ep for ep in entry_points(group="adfa.predictors")}
    if kind in plugins:
        load = plugins[kind].load()
        return lambda run, info, device: load(run.path, device)
    known = sorted({*LOADERS, *plugins})
    raise UserError(f"no depth predictor for runs of kind {kind!r} (known: {', '.join(known)})")


def load_predictor(run_dir: str | Path, device: str | torch.device = "cpu") -> DepthPredictor:
    """The depth predictor of the run in `run_dir`, on `device`, in eval mode, with the run's `preprocessing`
    (`adfa.preprocessing.Preprocessing`: the crop every consumer cuts from a frame before resizing it)."""
    from adfa.preprocessing import Preprocessing

    run = RunDir(run_dir)
    info = run.info()
    try:
        loader = _loader(info.get("kind"))
    except UserError as err:
        raise UserError(f"{run.info_path}: {err}") from None
    predictor = loader(run, info, device)
    recorded = info["preprocessing"]
    predictor.preprocessing = Preprocessing.from_dict(recorded) if recorded else Preprocessing(predictor.input_size)
    return predictor
