"""What an adversarial training run reads: the day model, and the unpaired day and night image sets cut to the
day model's crop and resized to its input size (train-night and train-cyclegan)."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from adfa.core.errors import UserError
from adfa.core.run_kinds import DAY_DEPTH, MONODEPTH2
from adfa.core.runs import RunDir
from adfa.data.images import crop_box

DAY_KINDS = (DAY_DEPTH, MONODEPTH2)  # adfa train-day, adfa import-monodepth2


@dataclass
class Sources:
    day_predictor: Any  # adfa.inference.depth_predictor.DepthPredictor of the day run: .encoder is F_d, .decoder G_d
    day_images: Any  # adfa.data.ImageDataset
    night_images: Any
    inputs: dict[str, Any]  # what run.json keeps as the run's inputs: day_model, day, night
    preprocessing: dict[str, Any]  # the day model's (run.json "preprocessing"), which the adapted run keeps
    problems: list[Any]  # adfa.data.bad_input.Problems of the day and night traverses (what --skip-bad left out)

    @property
    def crop(self) -> str | None:
        """The day model's crop, which both image sets are cut to (None: whole frames)."""
        return self.day_images.crop


def add_source_arguments(parser, day_model_help: str = "a day-depth run (adfa train-day, import-monodepth2)") -> None:
    """The command-line arguments `open_sources` takes: --day-model, --day, --night (train-night,
    ablate-stages and train-cyclegan share them), and `add_frame_flags`' for both traverses."""
    from adfa.data.bad_input import add_frame_flags

    parser.add_argument("--day-model", required=True, metavar="RUN", help=day_model_help)
    parser.add_argument("--day", default="day-train", help="day traverse: a night-town name or a folder")
    parser.add_argument("--night", default="night-train", help="night traverse: a night-town name or a folder")
    add_frame_flags(parser)


def open_sources(day_model: str | Path, day: str, night: str, profile: str, device: str = "cpu",
                 **options: bool) -> Sources:
    """The day run (a "day-depth" or "monodepth2" run) and both traverses (names of the `profile` night town, or
    folders), opened with the `Traverse` keywords `options` (`adfa.data.bad_input.frame_options`). Traverses
    whose images differ in size from each other are both resized to the day model's input size, with a warning.
    Both are cut to the day model's crop first (a traverse it cannot apply to is refused)."""
    from adfa.data import ImageDataset, Traverse, resolve_traverse
    from adfa.inference.predict import input_crop
    from adfa.inference.predictor import load_predictor

    day_info = RunDir(day_model).info()
    kind = day_info["kind"]
    if kind not in DAY_KINDS:
        raise UserError(f"{day_model}: --day-model must be a 'day-depth' or 'monodepth2' run (adfa train-day, "
                        f"adfa import-monodepth2), not {kind!r}")
    predictor = load_predictor(day_model, device)
    size, crop = tuple(predictor.input_size), input_crop(predictor)
    day_traverse = Traverse(resolve_traverse(day, profile), **options)
    night_traverse = Traverse(resolve_traverse(night, profile), **options)
    for traverse in (day_traverse, night_traverse):
        crop_box(crop, *traverse.image_size, f"{traverse.path} (read with the crop of --day-model {day_model})")
    if day_traverse.image_size != night_traverse.image_size:
        print(f"warning: day images ({day_traverse.path}) are {'x'.join(map(str, day_traverse.image_size))}, night "
              f"images ({night_traverse.path}) {'x'.join(map(str, night_traverse.image_size))}; both are resized "
              f"to the day model's input size {size[0]}x{size[1]}", file=sys.stderr)
    inputs = {"day_model": str(Path(day_model).resolve()), "day": str(day_traverse.path.resolve()),
              "night": str(night_traverse.path.resolve())}
    return Sources(predictor, ImageDataset([day_traverse], size, crop), ImageDataset([night_traverse], size, crop),
                   inputs, day_info["preprocessing"], [day_traverse.problems, night_traverse.problems])
