"""`adfa train-cyclegan`: the CycleGAN baseline of Table 1, a night -> day translator in front of a day model."""

from __future__ import annotations

import argparse

HELP = "train the CycleGAN night->day translator (baseline); the run predicts depth through its day model"


def configure(parser: argparse.ArgumentParser) -> None:
    from adfa.core.cli import add_run_flags, positive_int
    from adfa.core.config import add_profile_flag, by_profile
    from adfa.training.sources import add_source_arguments
    from adfa.training.validation import add_validation_arguments
    from baselines.depth.cyclegan import PROFILES

    add_source_arguments(parser, "the day-depth run that turns translated images into depth (sets the image size)")
    add_profile_flag(parser, "settings and night town")
    parser.add_argument("--steps", type=positive_int,
                        help=f"override the profile's number of steps ({by_profile(PROFILES, 'steps')})")
    add_run_flags(parser, "cyclegan run")
    add_validation_arguments(parser, "night-val")


def run(args: argparse.Namespace) -> None:
    from adfa.core.cli import stopping_overrides
    from adfa.core.config import override, select_profile
    from adfa.core.errors import UserError
    from adfa.core.runs import RunDir
    from adfa.data.bad_input import frame_options, skip_summary
    from adfa.training.sources import open_sources
    from adfa.training.validation import FrozenDecoderValidation, validation_from_args
    from baselines.depth.cyclegan import PROFILES
    from baselines.depth.cyclegan_train import CURVE_FILE, train_cyclegan

    config = override(select_profile(PROFILES, args.profile), steps=args.steps, **stopping_overrides(args))
    sources = open_sources(args.day_model, args.day, args.night, args.profile, args.device, **frame_options(args))
    height, width = sources.day_predictor.input_size
    if height % 4 or width % 4:
        raise UserError(f"{args.day_model}: input size {height}x{width}; the CycleGAN generator needs multiples of 4")
    run_dir = RunDir(args.out)
    held_out = validation_from_args(args, args.profile, sources.day_predictor.input_size, sources.crop)
    validation = None if held_out is None else FrozenDecoderValidation(held_out, sources.day_predictor)
    train_cyclegan(run_dir, sources.day_images, sources.night_images, config, sources.inputs,
                   sources.preprocessing, args.profile, seed=args.seed, resume=args.resume, device=args.device,
                   validation=validation,
                   day_encoder=sources.day_predictor.encoder)
    print(f"cyclegan: {run_dir.path}; training curve {run_dir.path / CURVE_FILE}")
    if args.skip_bad:
        print(skip_summary(sources.problems))
