"""`adfa train-night`: ADFA's night encoder F_n, adversarially adapted to a frozen day model (paper Sec. 3.2)."""

from __future__ import annotations

import argparse

HELP = "train the night encoder F_n against per-stage PatchGAN discriminators (ADFA); F_d, G_d stay frozen"


def configure(parser: argparse.ArgumentParser) -> None:
    from adfa.core.cli import add_run_flags, positive_float, positive_int
    from adfa.core.config import add_profile_flag, by_profile
    from adfa.losses.adversarial import PATCH_REDUCTIONS
    from adfa.train_night.config import OBJECTIVES, PROFILES, NightConfig, night_rate
    from adfa.training.sources import add_source_arguments
    from adfa.training.validation import add_validation_arguments

    defaults = NightConfig()

    add_source_arguments(parser)
    parser.add_argument("--adapt-stages", metavar="LIST",
                        help="encoder stages cnv-i with a discriminator, e.g. 3,4,5 (default: the profile's; "
                             "--objective paired matches all five)")
    parser.add_argument("--objective", choices=OBJECTIVES, default=defaults.objective,
                        help="adversarial: ADFA (paper eq. 3); paired: a reference, not ADFA, that matches "
                             "F_n(night frame) to F_d(the same frame by day), with --day the night traverse's day "
                             "twin (adfa make-town --day-twins; e.g. --day night-train-by-day)")
    add_profile_flag(parser, "settings and night town")
    parser.add_argument("--steps", type=positive_int,
                        help=f"override the profile's number of steps ({by_profile(PROFILES, 'steps')})")
    parser.add_argument("--batch-size", type=positive_int,
                        help=f"override the profile's batch size ({by_profile(PROFILES, 'batch_size')})")
    parser.add_argument("--learning-rate", type=positive_float, metavar="LR",
                        help="override Adam's rate for the discriminators, and for F_n unless --night-learning-rate "
                             f"(default {defaults.lr:g}; paper: 1e-4)")
    parser.add_argument("--night-learning-rate", type=positive_float, metavar="LR",
                        help=f"override F_n's rate (default {night_rate(defaults):g})")
    parser.add_argument("--betas", type=float, nargs=2, metavar=("B1", "B2"),
                        help="override Adam's betas for F_n and the discriminators "
                             f"(default {' '.join(map(str, defaults.betas))})")
    parser.add_argument("--patch-reduction", choices=PATCH_REDUCTIONS,
                        help=f"{defaults.patch_reduction} (default) or the paper's sum of the losses over each D_i's "
                             "patches")
    parser.add_argument("--adapt-bn", action="store_true",
                        help="F_n's BatchNorm follows the night batches (AdaBN-like); default: F_d's statistics")
    add_run_flags(parser, "night-encoder run")
    add_validation_arguments(parser, "night-val")


def run(args: argparse.Namespace) -> None:
    from adfa import api
    from adfa.core.cli import stopping_overrides
    from adfa.core.config import override, require_betas, select_profile
    from adfa.data.bad_input import FrameOptions
    from adfa.train_night.config import PROFILES
    from adfa.train_night.networks import parse_stages
    from adfa.training.validation import validation_spec

    stages = parse_stages(args.adapt_stages) if args.adapt_stages else None
    if stages is None and args.objective == "paired":
        stages = (1, 2, 3, 4, 5)  # the decoder reads all five through its skips
    if args.betas:
        require_betas(args.betas, "--betas")  # named as the user typed it, before the config's own check
    config = override(select_profile(PROFILES, args.profile), steps=args.steps, batch_size=args.batch_size,
                      adapt_stages=stages, patch_reduction=args.patch_reduction,
                      adapt_bn=True if args.adapt_bn else None, lr=args.learning_rate,
                      night_lr=args.night_learning_rate, objective=args.objective,
                      betas=tuple(args.betas) if args.betas else None, **stopping_overrides(args))
    api.train_night(args.out, args.day_model, config, day=args.day, night=args.night, profile=args.profile,
                    seed=args.seed, resume=args.resume, device=args.device, validation=validation_spec(args),
                    frames=FrameOptions.from_args(args))
