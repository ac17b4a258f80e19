"""`adfa adabn`: "Monodepth2 (Day) + AdaBN", a day model with F_d's BatchNorm statistics re-estimated on night
images and no weight trained (adfa.inference.adabn)."""

from __future__ import annotations

import argparse

HELP = "Monodepth2 (Day) + AdaBN: a day model with F_d's BatchNorm statistics re-estimated on night images"


def configure(parser: argparse.ArgumentParser) -> None:
    from adfa.core.cli import positive_int
    from adfa.core.config import add_profile_flag
    from adfa.core.locks import add_wait_flag

    parser.add_argument("--day-model", required=True, metavar="RUN", help="a train-day run (the Monodepth2 (Day) row)")
    parser.add_argument("--traverse", default="night-train",
                        help="the night images: a night-town traverse name or a traverse folder")
    add_profile_flag(parser, "night-town profile for --traverse (default: the day model's)", default=None)
    parser.add_argument("--frames", type=positive_int, metavar="N",
                        help="re-estimate on N frames spread evenly over the traverse (default: all)")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="the run folder to write: a day-depth run that eval-depth, compare --adabn and "
                             "predict read")
    parser.add_argument("--batch-size", type=positive_int, default=8)
    parser.add_argument("--device", default="cpu", help="cpu or cuda")
    parser.add_argument("--overwrite", action="store_true", help="replace an AdaBN run already in --out")
    add_wait_flag(parser)


def run(args: argparse.Namespace) -> None:
    from adfa import api

    api.adabn(args.out, args.day_model, traverse=args.traverse, profile=args.profile, frames=args.frames,
              batch_size=args.batch_size, device=args.device, overwrite=args.overwrite, wait=args.wait)
