"""`adfa eval-depth`: the paper's Table 1 metrics of a depth run (or of saved predictions) against GT depth."""

from __future__ import annotations

import argparse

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


def run(args: argparse.Namespace) -> None:
    from adfa import api
    from adfa.data.bad_input import FrameOptions

    api.evaluate(args.gt_depths, model=args.model, traverse=args.traverse, pred_depths=args.pred_depths,
                 prior=args.prior, gt_at=args.gt_at, protocol=args.protocol, max_depth=args.max_depth,
                 name=args.name, batch_size=args.batch_size, device=args.device, strict=args.strict,
                 profile=args.profile, frames=FrameOptions.from_args(args), json=args.json)
