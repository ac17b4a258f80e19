"""`adfa compare`: the paper's Table 1 on the night town (and the Fig. 4 / failure-case figures)."""

from __future__ import annotations

import argparse

HELP = ("Table 1: Monodepth2 day/night (+ AdaBN), CycleGAN, ADFA (other town), ADFA on night-test, with bootstrap "
        "intervals and Abs Rel per class; figures")

# the run each row's option names (--md2-day RUN, ...), in adfa.evaluation.tables.TABLE1_ROWS order
RUN_OPTIONS = {
    "md2_day": "train-day on day-train",
    "adabn": "adfa adabn of --md2-day's model (F_d's BatchNorm statistics re-estimated on night-train)",
    "md2_night": "train-day on night-train",
    "cyclegan": "train-cyclegan (night->day, then its day model)",
    "adfa_other": "train-night from a day model trained on a town of another seed (the paper's ADFA-with-KITTI row)",
    "adfa": "train-night from --md2-day's model",
    "paired": "train-night --objective paired from --md2-day's model: a reference row, not ADFA",
}


def configure(parser: argparse.ArgumentParser) -> None:
    from adfa.core.cli import nonnegative_int, positive_float, positive_int
    from adfa.core.config import add_profile_flag
    from adfa.evaluation.protocols import PROTOCOLS

    for row, help in RUN_OPTIONS.items():
        parser.add_argument("--" + row.replace("_", "-"), metavar="RUN", help=help)
    parser.add_argument("--day-twin", metavar="TRAVERSE",
                        help="the test traverse's day twin (adfa make-town --day-twins, e.g. night-test-by-day): "
                             "adds --md2-day on the same frames by day, the ceiling of any adaptation of F_n")
    parser.add_argument("--test", default="night-test", help="test traverse: a night-town name or a folder")
    parser.add_argument("--gt-depths", metavar="NPZ",
                        help="GT from `adfa export-gt` (default: exported from the traverse's depth/ into --out)")
    add_profile_flag(parser, "night-town profile for a traverse name")
    parser.add_argument("--protocol", choices=sorted(PROTOCOLS), default="monodepth2")
    parser.add_argument("--max-depth", type=positive_float, nargs="+", default=[40.0, 60.0], metavar="M")
    parser.add_argument("--figure-frames", type=nonnegative_int, default=4, help="rows of the qualitative figure")
    parser.add_argument("--failure-frames", type=nonnegative_int, default=5, help="worst frames in the failure figure")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="writes table1.{md,csv,json}, bounds.json, fig4_qualitative.png, failure_cases.png")
    parser.add_argument("--batch-size", type=positive_int, default=8)
    parser.add_argument("--device", default="cpu")


def run(args: argparse.Namespace) -> None:
    from adfa import api

    api.compare(args.out, {row: getattr(args, row) for row in RUN_OPTIONS}, day_twin=args.day_twin, test=args.test,
                gt_depths=args.gt_depths, profile=args.profile, protocol=args.protocol, max_depth=args.max_depth,
                figure_frames=args.figure_frames, failure_frames=args.failure_frames, batch_size=args.batch_size,
                device=args.device)
