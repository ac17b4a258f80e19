"""`adfa make-town`: render the embedded night town (its day/night traverses in the RobotCar layout)."""

from __future__ import annotations

HELP = "render the embedded night town (day and night traverses with depth, semantics and GPS)"


def configure(parser) -> None:
    from adfa.core.cli import add_size_flag, nonnegative_int
    from adfa.core.config import add_profile_flag
    from adfa.core.locks import add_wait_flag

    add_profile_flag(parser, "town size")
    parser.add_argument("--seed", type=nonnegative_int, default=0, help="one town per seed")
    add_size_flag(parser, "image size, multiples of 32 (default: the profile's)")
    parser.add_argument("--out", default=None, help="output folder (default: the data folder's town-<profile>)")
    parser.add_argument("--preview", action="store_true", help="also write a contact sheet and a route map")
    parser.add_argument("--bayer", action="store_true", help="write raw Bayer GBRG images like RobotCar")
    parser.add_argument("--lidar", action="store_true", help="also simulate lms_front laser scans (SICK LMS-151)")
    parser.add_argument("--day-twins", action="store_true",
                        help="also render each night traverse by day from the same poses (night-train-by-day, ...): "
                             "the ceiling of night adaptation and paired data for train-night --objective paired")
    parser.add_argument("--overwrite", action="store_true", help="replace another town in --out")
    add_wait_flag(parser)


def run(args) -> None:
    from adfa.town.writer import make_town

    out = make_town(args.out, profile=args.profile, seed=args.seed, size=args.size, bayer=args.bayer,
                    overwrite=args.overwrite, preview=args.preview, lidar=args.lidar,
                    day_twins=args.day_twins, wait=args.wait)
    print(out)
