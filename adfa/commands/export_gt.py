"""`adfa export-gt`: ground-truth depth of a traverse as gt_depths.npz (depth N x H x W, timestamps)."""

from __future__ import annotations

import argparse

HELP = "export ground-truth depth (depth/ or accumulated lms_front scans) to an .npz file"


def configure(parser) -> None:
    from adfa.core.cli import add_size_flag, positive_float, positive_int
    from adfa.core.config import add_profile_flag
    from adfa.core.locks import add_wait_flag
    from adfa.data.bad_input import add_frame_flags
    from adfa.data.ground_truth import GT_SOURCES
    from adfa.data.images import CROPS
    from adfa.data.laser import PIXEL_RULES, Visibility
    from adfa.data.poses import POSE_TABLES

    parser.add_argument("--traverse", default="night-test",
                        help="traverse folder, or a night-town traverse name (made on first use)")
    add_profile_flag(parser, "night-town profile for a traverse name")
    parser.add_argument("--split", help="file of timestamps to export (one per line); default all frames")
    parser.add_argument("--source", choices=GT_SOURCES,
                        help="depth/<ts>.npy, or lms_front scans; default depth where the folder exists")
    parser.add_argument("--poses", choices=POSE_TABLES, default="vo", help="poses for the lidar source")
    parser.add_argument("--window-us", type=positive_float, default=1e7, help="scans within +- this of each image")
    add_size_flag(parser, "output size; default the image's")
    parser.add_argument("--crop", choices=sorted(CROPS), help="crop preset applied before resizing")
    parser.add_argument("--pixel-rule", choices=PIXEL_RULES, default="nearest",
                        help="lidar points sharing a pixel: the nearest (default: the SDK's rule), or the "
                             "front-surface point closest to the pixel centre (exact depth at the pixel centre "
                             "on slanted surfaces such as the far road)")
    parser.add_argument("--visibility-filter", action="store_true",
                        help="drop lidar points hidden from the camera (a nearer non-ground point within a "
                             "k x k neighbourhood, or above it in its column, by more than the margin: "
                             "adfa.data.laser.Visibility). Off by default: the default is the SDK's method, "
                             "which the published RobotCar ground truth (and the paper's numbers) use; on the "
                             "night town it lifts agreement with the exact depth to >= 95%% within 2%% "
                             "(docs/results/gt_agreement.md)")
    parser.add_argument("--visibility-kernel", type=positive_int, default=argparse.SUPPRESS,
                        help=f"neighbourhood side in pixels of --visibility-filter (odd; default {Visibility.kernel})")
    parser.add_argument("--visibility-margin", type=positive_float, default=argparse.SUPPRESS,
                        help=f"relative depth margin of --visibility-filter (default {Visibility.margin:g})")
    parser.add_argument("--max-vantage-m", type=positive_float,
                        help="keep only scans taken within this many metres of the camera (default: every scan "
                             "in the window, as the SDK does); fewer hidden points, less coverage")
    parser.add_argument("--compare-depth", action="store_true",
                        help="report how well the exported GT agrees with depth/ (night town)")
    parser.add_argument("--extrinsics", help="RobotCar SDK extrinsics folder; default the RobotCar values")
    add_frame_flags(parser)
    parser.add_argument("--out", default="gt_depths.npz", help="output .npz")
    add_wait_flag(parser)


def run(args) -> None:
    from adfa import api
    from adfa.core.errors import UserError
    from adfa.data.bad_input import FrameOptions

    visibility = None
    if args.visibility_filter:
        from adfa.data.laser import Visibility

        chosen = {"kernel": "visibility_kernel", "margin": "visibility_margin"}
        visibility = Visibility(**{k: getattr(args, name) for k, name in chosen.items() if hasattr(args, name)})
    elif hasattr(args, "visibility_kernel") or hasattr(args, "visibility_margin"):
        raise UserError("--visibility-kernel and --visibility-margin need --visibility-filter")
    settings = api.GTSettings(source=args.source, poses=args.poses, window_us=args.window_us,
                              size=tuple(args.size) if args.size else None, crop=args.crop,
                              extrinsics_dir=args.extrinsics, pixel_rule=args.pixel_rule, visibility=visibility,
                              max_vantage_m=args.max_vantage_m)
    api.export_gt(args.out, args.traverse, settings, profile=args.profile, split=args.split,
                  compare_depth=args.compare_depth, frames=FrameOptions.from_args(args), wait=args.wait)
