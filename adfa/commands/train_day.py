"""`adfa train-day`: the day depth model F_d, G_d with its pose network, Monodepth2's way (paper Sec. 3.1)."""

from __future__ import annotations

import argparse

HELP = ("train the day depth model (F_d, G_d and the pose network, or known poses) on (t-1, t, t+1) day frames, "
        "Monodepth2's way")
#: the flags that override the profile's TrainDayConfig field of the same name (and --size its height, width)
SETTINGS = ("steps", "batch_size", "learning_rate", "smoothness_weight", "pose_translation_scale", "pose_zero_init",
            "poses", "pose_unit_m", "activation", "disparity", "pretrained", "num_workers", "stop_at_plateau",
            "select_best")


def configure(parser: argparse.ArgumentParser) -> None:
    from adfa.core import cli
    from adfa.core.config import add_profile_flag, by_profile
    from adfa.data.bad_input import add_frame_flags
    from adfa.data.images import CROPS
    from adfa.nets.depth_decoder import ACTIVATIONS, DISPARITY_RANGES
    from adfa.train_day.config import POSE_SOURCES, PROFILES, TrainDayConfig
    from adfa.training.validation import add_validation_arguments

    defaults = TrainDayConfig()

    parser.add_argument("--traverse", nargs="+", default=["day-train"], metavar="NAME",
                        help="training traverses: night-town names or folders")
    parser.add_argument("--split", metavar="FILE", help="only the frames t listed in this split file")
    parser.add_argument("--crop", choices=sorted(CROPS), help="crop preset before resizing (adfa.data.images.CROPS)")
    add_profile_flag(parser, "settings and night town")
    parser.add_argument("--steps", type=cli.positive_int,
                        help=f"override the profile's number of steps ({by_profile(PROFILES, 'steps')}; 0: "
                             "`epochs` passes over the training set)")
    cli.add_size_flag(parser, "override the profile's network input size (multiples of 32)")
    parser.add_argument("--batch-size", type=cli.positive_int,
                        help=f"override the profile's batch size, all processes together "
                             f"({by_profile(PROFILES, 'batch_size')})")
    parser.add_argument("--learning-rate", type=cli.positive_float, metavar="LR",
                        help=f"override the profile's Adam learning rate ({by_profile(PROFILES, 'learning_rate')})")
    parser.add_argument("--smoothness-weight", type=cli.nonnegative_float,
                        help="override the profile's edge-aware smoothness weight (Monodepth2: 1e-3)")
    parser.add_argument("--pose-translation-scale", type=cli.positive_float,
                        help="override the profile's scale of the pose head's translation (Monodepth2: 0.01)")
    parser.add_argument("--pose-zero-init", action="store_true", default=None,
                        help="start the pose head's last layer at zero: training starts from no motion")
    parser.add_argument("--poses", choices=POSE_SOURCES,
                        help="the motion between frames: the pose network (Monodepth2, the paper) or the traverse's "
                             f"vo/vo.csv or gps/ins.csv, no pose network (profiles: {by_profile(PROFILES, 'poses')})")
    parser.add_argument("--pose-unit", type=cli.positive_float, metavar="METRES", dest="pose_unit_m",
                        help=f"with known poses: metres per network depth unit (default {defaults.pose_unit_m:g})")
    parser.add_argument("--activation", choices=tuple(ACTIVATIONS),
                        help="decoder activation: Monodepth2's elu or the paper's leaky_relu "
                             f"(default {defaults.activation})")
    parser.add_argument("--disparity", choices=tuple(DISPARITY_RANGES),
                        help="disparity range: Monodepth2's depths 0.1-100 (monodepth2) or the paper's 30%% of the "
                             f"width (width30; default {defaults.disparity})")
    parser.add_argument("--pretrained", metavar="FILE",
                        help="a local torchvision ResNet state_dict to start both encoders from")
    parser.add_argument("--num-workers", type=cli.nonnegative_int, help="data loading processes")
    cli.add_run_flags(parser, "day-depth run", resume="continue the run in --out from its last checkpoint",
                  device="cpu or cuda (under torchrun: each process its GPU)")
    add_validation_arguments(parser, "day-val")
    add_frame_flags(parser)


def run(args: argparse.Namespace) -> None:
    from adfa import api
    from adfa.core.config import override, select_profile
    from adfa.data.bad_input import FrameOptions
    from adfa.train_day.config import PROFILES
    from adfa.training.validation import validation_spec

    height, width = args.size or (None, None)
    config = override(select_profile(PROFILES, args.profile), height=height, width=width,
                      **{name: getattr(args, name) for name in SETTINGS})
    api.train_day(args.out, args.traverse, config, profile=args.profile, split=args.split, crop=args.crop,
                  seed=args.seed, resume=args.resume, device=args.device, validation=validation_spec(args),
                  frames=FrameOptions.from_args(args))
