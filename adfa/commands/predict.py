"""`adfa predict`: depth maps (.npy, metres) and magma PNGs for a folder of images or a traverse."""

from __future__ import annotations

import argparse

HELP = "predict depth (.npy metres + magma PNG per image, at the image's size, of the model's crop) with a depth run"


def configure(parser: argparse.ArgumentParser) -> None:
    from adfa.core.cli import positive_int
    from adfa.core.config import add_profile_flag
    from adfa.core.locks import add_wait_flag
    from adfa.data.bad_input import add_frame_flags

    parser.add_argument("--model", required=True, metavar="RUN", help="a depth run folder (day, ADFA or CycleGAN)")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--images", metavar="DIR", help="a folder of .png/.jpg images")
    parser.add_argument("--gps", metavar="CSV", help="with --images: its GPS table (image,latitude,longitude"
                                                     "[,timestamp]); outputs are named by timestamp where it has one")
    source.add_argument("--traverse", metavar="NAME",
                        help="a night-town traverse name or a traverse folder (outputs named by timestamp)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder (rerun to resume)")
    parser.add_argument("--batch-size", type=positive_int, default=8)
    parser.add_argument("--device", default="cpu", help="cpu or cuda")
    add_profile_flag(parser, "night-town profile for --traverse (default: the run's)", default=None)
    parser.add_argument("--overwrite", action="store_true", help="predict again images already in --out")
    add_frame_flags(parser)  # for --traverse
    add_wait_flag(parser)


def run(args: argparse.Namespace) -> None:
    from adfa import api
    from adfa.data.bad_input import FrameOptions

    api.predict(args.model, args.out, images=args.images, gps=args.gps, traverse=args.traverse, profile=args.profile,
                batch_size=args.batch_size, device=args.device, overwrite=args.overwrite, wait=args.wait,
                frames=FrameOptions.from_args(args))
