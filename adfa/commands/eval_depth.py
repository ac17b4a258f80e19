"""`adfa eval-depth`: the paper's Table 1 metrics of a depth run (or of saved predictions) against GT depth."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

HELP = "evaluate depth against ground truth (abs_rel ... a3, median scaling, per protocol and cap)"


def configure(parser: argparse.ArgumentParser) -> None:
    from adfa.core.cli import positive_float, positive_int
    from adfa.core.config import add_profile_flag
    from adfa.data.bad_input import add_frame_flags
    from adfa.evaluation.protocols import PROTOCOLS

    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--model", metavar="RUN", help="a depth run folder: predicts the GT frames of --traverse")
    source.add_argument("--pred-depths", metavar="NPY",
                        help="N x h x w float32 depths in the GT file's order (resized to the GT's size), or an "
                             "`adfa predict` output folder of <timestamp>.npy")
    source.add_argument("--prior", metavar="NPZ",
                        help="the median-depth prior: every frame predicted as the per-pixel median of this GT file "
                             "(e.g. `adfa export-gt` of day-train), a baseline that ignores the image")
    source.add_argument("--gt-at", type=positive_int, nargs=2, metavar=("H", "W"),
                        help="the resolution floor: --gt-depths itself reduced to H x W (disparity area-averaged, "
                             "as a network predicts): what that output size alone costs")
    parser.add_argument("--traverse", metavar="NAME", help="traverse of the GT frames (with --model), e.g. night-test")
    parser.add_argument("--gt-depths", required=True, metavar="NPZ", help="GT from `adfa export-gt`")
    parser.add_argument("--max-depth", type=positive_float, nargs="+", default=[40.0, 60.0], metavar="M",
                        help="caps in metres, one table block each")
    parser.add_argument("--protocol", choices=sorted(PROTOCOLS), default="monodepth2",
                        help="masks, clipping order, crop and cap of a published evaluation")
    parser.add_argument("--json", metavar="FILE", help="write the results as JSON")
    parser.add_argument("--name", help="method name in the table (default: the run or predictions file name)")
    parser.add_argument("--batch-size", type=positive_int, default=8)
    parser.add_argument("--device", default="cpu", help="cpu or cuda")
    parser.add_argument("--strict", action="store_true",
                        help="refuse non-finite or negative GT and non-finite or non-positive predictions instead of "
                             "counting them and scoring those pixels as missing")
    add_profile_flag(parser, "night-town profile for --traverse (default: the run's)", default=None)
    add_frame_flags(parser)  # for the traverse of --model: GT frames it leaves out are not evaluated


def summary_lines(result: dict) -> list[str]:
    """Counts and scale-ratio statistics per cap, under the table."""
    counts = result["counts"]
    lines = [f"frames {counts['frames']}, excluded by the protocol {counts['excluded']}; invalid pixels: "
             f"GT {counts['gt_nonfinite_pixels']} non-finite and {counts['gt_negative_pixels']} negative, "
             f"predictions {counts['pred_invalid_pixels']} non-finite or non-positive"
             + ("; raw RobotCar GT cropped" if counts["gt_cropped"] else "")]
    for key, per_cap in counts["per_cap"].items():
        ratios = result["scale_ratios"][key]
        lines.append(f"{key} m: {per_cap['evaluated']} frames evaluated, {per_cap['skipped_no_gt']} without GT "
                     f"and {per_cap['skipped_bad_predictions']} with too few valid predictions skipped, "
                     f"{per_cap['pixels']} pixels; scale ratio median {ratios['median']:.3f}, "
                     f"std/median {ratios['std_rel']:.3f}")
    return lines


def run(args: argparse.Namespace) -> None:
    from adfa.core.errors import UserError
    from adfa.core.fileio import write_json
    from adfa.evaluation.depth_files import load_gt_depths, load_pred_depths
    from adfa.evaluation.evaluate import evaluate_depths
    from adfa.evaluation.gt_crop import gt_for_crop
    from adfa.evaluation.protocols import get_protocol
    from adfa.evaluation.report import result_row, to_markdown

    gt = load_gt_depths(args.gt_depths)
    warning = gt.check_valid(args.strict)
    if warning:
        print(warning, file=sys.stderr)
    protocol = get_protocol(args.protocol)
    if args.model:
        from adfa.data.bad_input import frame_options, skip_summary
        from adfa.inference.predict import input_crop, load_model, open_traverse, predict_traverse, run_profile

        if not args.traverse:
            raise UserError("--model needs --traverse (the traverse the GT frames come from)")
        predictor = load_model(args.model, args.device)
        gt = gt_for_crop(gt, input_crop(predictor), protocol, args.model)
        traverse = open_traverse(args.traverse, args.profile or run_profile(args.model), **frame_options(args))
        if args.skip_bad:
            keep = np.isin(gt.timestamps, traverse.timestamps)
            gt = dataclasses.replace(gt, depth=gt.depth[keep], timestamps=gt.timestamps[keep])
        pred = predict_traverse(predictor, traverse, gt.timestamps, args.batch_size)
        what = f"{args.model} on {args.traverse} vs {gt.path}"
    elif args.prior:
        from adfa.evaluation.prior import median_depth_prior

        prior = median_depth_prior(load_gt_depths(args.prior).depth, args.prior)
        pred = np.broadcast_to(prior, (len(gt.depth), *prior.shape))
        what = f"the median prior of {args.prior} vs {gt.path}"
    elif args.gt_at:
        from adfa.evaluation.resolution import reduced_ground_truth

        pred = reduced_ground_truth(gt.depth, tuple(args.gt_at))
        what = f"{gt.path} reduced to {args.gt_at[0]}x{args.gt_at[1]}"
    else:
        from adfa.inference.predict import folder_crop

        gt = gt_for_crop(gt, folder_crop(Path(args.pred_depths)), protocol, args.pred_depths)
        pred = load_pred_depths(args.pred_depths, gt.timestamps)
        what = f"{args.pred_depths} vs {gt.path}"
    evaluation = evaluate_depths(gt.depth, pred, protocol, args.max_depth, gt.timestamps, what, progress=True,
                                 strict=args.strict)
    name = args.name or (f"median prior ({Path(args.prior).stem})" if args.prior
                         else f"ground truth at {args.gt_at[0]}x{args.gt_at[1]}" if args.gt_at
                         else Path(args.model or args.pred_depths).name)
    result = result_row(name, evaluation, model=args.model, pred_depths=args.pred_depths, prior=args.prior,
                        gt_at=args.gt_at,
                        traverse=args.traverse, gt_depths=str(gt.path))
    print(f"protocol {protocol.name} ({protocol.source})")
    print(to_markdown([result]))
    print("\n".join(summary_lines(result)))
    if args.json:
        write_json(args.json, result)
    if args.model and args.skip_bad:
        print(skip_summary([traverse.problems]))
