"""Helpers shared by the depth tests: image traverses from arrays, a day-depth run folder with untrained
weights, and a day/night pair of traverses."""

import numpy as np
import torch

from adfa.core.config import config_to_dict
from adfa.core.fileio import save_checkpoint
from adfa.core.preprocessing import Preprocessing
from adfa.core.run_kinds import DAY_DEPTH
from adfa.core.runs import RunDir
from adfa.data import Traverse
from adfa.data.layout import TraverseWriter
from adfa.inference.predictor import load_predictor
from adfa.nets.day_depth import DayDepthModel


def write_image_traverse(root, images):
    """A traverse folder of images only (stereo.timestamps, stereo/left/<ts>.png): {timestamp: RGB}."""
    writer = TraverseWriter(root)
    for stamp, rgb in images.items():
        writer.write_image(stamp, rgb)
    writer.write_timestamps(sorted(images))
    return Traverse(root)


def make_day_run(path, config, crop=None):
    """A day-depth run folder whose one checkpoint holds the seed-0 untrained networks of `config`, trained (its
    run.json says) on the `crop` preset of its frames."""
    torch.manual_seed(0)
    model = DayDepthModel(config.architecture)
    run = RunDir(path)
    run.start(DAY_DEPTH, {}, config, 0, False,
              preprocessing=Preprocessing((config.height, config.width), crop).to_dict(), profile="tiny")
    save_checkpoint(run.checkpoint_path(1), DAY_DEPTH, {n: getattr(model, n).state_dict() for n in model.network_names},
                    {"step": 1, "config": config_to_dict(config), "world_size": 1})
    return path


def write_day_night(root, night_size=(40, 60)):
    """day-train: bright random images 32x48; night-train: dark ones with lamps, of another size."""
    rng = np.random.default_rng(0)
    day = write_image_traverse(root / "day-train", {
        1000 + t: rng.integers(60, 256, (32, 48, 3), dtype=np.uint8) for t in range(4)})
    night_images = {}
    for t in range(4):
        image = rng.integers(0, 40, (*night_size, 3), dtype=np.uint8)
        image[5:9, 10:14] = 255
        night_images[2000 + t] = image
    return day, write_image_traverse(root / "night-train", night_images)


def make_night_run(path, day_run):
    """A night-encoder run whose F_n is F_d with every weight nudged."""
    encoder = load_predictor(day_run).encoder
    torch.manual_seed(1)
    state = {k: v + 0.01 * torch.randn_like(v) if v.is_floating_point() else v
             for k, v in encoder.state_dict().items()}
    run = RunDir(path)
    run.start("night-encoder", {"day_model": str(day_run)}, {"steps": 2}, 0, False,
              preprocessing=RunDir(day_run).info()["preprocessing"], profile="tiny")
    save_checkpoint(run.checkpoint_path(2), "night-encoder",
                    {"night_encoder": state, "discriminators": {"x": torch.zeros(3)}},
                    {"step": 2, "total_steps": 2, "adapt_stages": [3, 4, 5]})
    return path
