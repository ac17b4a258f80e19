"""`adfa ablate-stages`: the paper's Table 2, which encoder stages to adapt (Sec. 4.3)."""

from __future__ import annotations

import argparse

HELP = "Table 2: train-night with all stages, w/o cnv-1, w/o cnv-1,2, w/o cnv-1,2,3; night-test depth at 40 m"

def configure(parser: argparse.ArgumentParser) -> None:
    from adfa.core.cli import positive_float, positive_int
    from adfa.core.config import add_profile_flag
    from adfa.evaluation.protocols import PROTOCOLS
    from adfa.training.sources import add_source_arguments

    add_source_arguments(parser)
    parser.add_argument("--test", default="night-test", help="test traverse: a night-town name or a folder")
    parser.add_argument("--gt-depths", metavar="NPZ",
                        help="GT from `adfa export-gt` (default: exported from the traverse's depth/ into --out)")
    add_profile_flag(parser, "training settings and night town")
    parser.add_argument("--steps", type=positive_int, help="override the profile's steps of each training")
    parser.add_argument("--protocol", choices=sorted(PROTOCOLS), default="monodepth2")
    parser.add_argument("--max-depth", type=positive_float, nargs="+", default=[40.0], metavar="M")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="one night-encoder run per row (continued where it stopped) and table2.{md,csv,json}")
    parser.add_argument("--batch-size", type=positive_int, default=8, help="prediction batch size")
    parser.add_argument("--device", default="cpu")


def run(args: argparse.Namespace) -> None:
    from adfa import api
    from adfa.core.config import override, select_profile
    from adfa.core.errors import UserError
    from adfa.data.bad_input import FrameOptions
    from adfa.train_night.config import PROFILES

    config = override(select_profile(PROFILES, args.profile), steps=args.steps)
    if config.steps < 1:
        raise UserError("--steps must be at least 1")
    api.ablate_stages(args.out, args.day_model, config, day=args.day, night=args.night, test=args.test,
                      gt_depths=args.gt_depths, profile=args.profile, protocol=args.protocol,
                      max_depth=args.max_depth, batch_size=args.batch_size, device=args.device,
                      frames=FrameOptions.from_args(args))
