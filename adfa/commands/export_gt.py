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
    from adfa.core.errors import UserError
    from adfa.data import Traverse, read_split, resolve_traverse
    from adfa.data.bad_input import frame_options, skip_summary
    from adfa.data.ground_truth import GTSettings, export_gt

    visibility = None
    if args.visibility_filter:
        from adfa.data.laser import Visibility

        chosen = {"kernel": "visibility_kernel", "margin": "visibility_margin"}
        visibility = Visibility(**{k: getattr(args, name) for k, name in chosen.items() if hasattr(args, name)})
    elif hasattr(args, "visibility_kernel") or hasattr(args, "visibility_margin"):
        raise UserError("--visibility-kernel and --visibility-margin need --visibility-filter")
    traverse = Traverse(resolve_traverse(args.traverse, args.profile), **frame_options(args))
    for stamp, reason in traverse.skipped:
        print(f"skipped {stamp}: {reason}")
    stamps = None
    if args.split:
        stamps = read_split(args.split)
        known = set(traverse.timestamps.tolist())
        missing = [int(s) for s in stamps if int(s) not in known]
        if missing and not args.skip_bad:
            raise UserError(f"{args.split}: {len(missing)} timestamps are not frames of {traverse.path} "
                            f"(first {missing[0]}); pass --skip-bad to leave them out")
        if missing:
            print(f"left out {len(missing)} split timestamps that are not usable frames")
            stamps = [int(s) for s in stamps if int(s) in known]
    source = args.source or ("depth" if (traverse.path / "depth").is_dir() else "lidar")
    settings = GTSettings(source=source, poses=args.poses, window_us=args.window_us,
                          size=tuple(args.size) if args.size else None, crop=args.crop,
                          extrinsics_dir=args.extrinsics, pixel_rule=args.pixel_rule, visibility=visibility,
                          max_vantage_m=args.max_vantage_m)
    summary = export_gt(traverse, args.out, settings, stamps=stamps, compare_depth=args.compare_depth,
                        wait=args.wait)
    print(f"wrote {args.out}: {summary['frames']} frames at {summary['size'][0]}x{summary['size'][1]} from {source}"
          f"{f' ({args.poses} poses)' if source == 'lidar' else ''}; ground truth covers "
          f"{100 * summary['coverage_mean']:.1f}% of pixels on average (min {100 * summary['coverage_min']:.1f}%), "
          f"{summary['frames_without_gt']} frames have none")
    if args.compare_depth:
        print(f"agreement with depth/: {100 * summary['within_2pct']:.1f}% of covered pixels within 2%, "
              f"{100 * summary['within_5pct']:.1f}% within 5%")
    if args.skip_bad:
        print(skip_summary([traverse.problems]))
