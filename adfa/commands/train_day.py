"""`adfa train-day`: the day depth model F_d, G_d with its pose network, Monodepth2's way (paper Sec. 3.1)."""

from __future__ import annotations

import argparse

HELP = ("train the day depth model (F_d, G_d and the pose network, or known poses) on (t-1, t, t+1) day frames, "
        "Monodepth2's way")


def configure(parser: argparse.ArgumentParser) -> None:
    from adfa.core.cli import (
        add_run_flags,
        add_size_flag,
        nonnegative_float,
        nonnegative_int,
        positive_float,
        positive_int,
    )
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
    parser.add_argument("--steps", type=positive_int,
                        help=f"override the profile's number of steps ({by_profile(PROFILES, 'steps')}; 0: "
                             "`epochs` passes over the training set)")
    add_size_flag(parser, "override the profile's network input size (multiples of 32)")
    parser.add_argument("--batch-size", type=positive_int,
                        help=f"override the profile's batch size, all processes together "
                             f"({by_profile(PROFILES, 'batch_size')})")
    parser.add_argument("--learning-rate", type=positive_float, metavar="LR",
                        help=f"override the profile's Adam learning rate ({by_profile(PROFILES, 'learning_rate')})")
    parser.add_argument("--smoothness-weight", type=nonnegative_float,
                        help="override the profile's edge-aware smoothness weight (Monodepth2: 1e-3)")
    parser.add_argument("--pose-translation-scale", type=positive_float,
                        help="override the profile's scale of the pose head's translation (Monodepth2: 0.01)")
    parser.add_argument("--pose-zero-init", action="store_true", default=None,
                        help="start the pose head's last layer at zero: training starts from no motion")
    parser.add_argument("--poses", choices=POSE_SOURCES,
                        help="the motion between frames: the pose network (Monodepth2, the paper) or the traverse's "
                             f"vo/vo.csv or gps/ins.csv, no pose network (profiles: {by_profile(PROFILES, 'poses')})")
    parser.add_argument("--pose-unit", type=positive_float, metavar="METRES", dest="pose_unit_m",
                        help=f"with known poses: metres per network depth unit (default {defaults.pose_unit_m:g})")
    parser.add_argument("--activation", choices=tuple(ACTIVATIONS),
                        help="decoder activation: Monodepth2's elu or the paper's leaky_relu "
                             f"(default {defaults.activation})")
    parser.add_argument("--disparity", choices=tuple(DISPARITY_RANGES),
                        help="disparity range: Monodepth2's depths 0.1-100 (monodepth2) or the paper's 30%% of the "
                             f"width (width30; default {defaults.disparity})")
    parser.add_argument("--pretrained", metavar="FILE",
                        help="a local torchvision ResNet state_dict to start both encoders from")
    parser.add_argument("--num-workers", type=nonnegative_int, help="data loading processes")
    add_run_flags(parser, "day-depth run", resume="continue the run in --out from its last checkpoint",
                  device="cpu or cuda (under torchrun: each process its GPU)")
    add_validation_arguments(parser, "day-test")
    add_frame_flags(parser)


def run(args: argparse.Namespace) -> None:
    from pathlib import Path

    from adfa.core.config import override, select_profile
    from adfa.core.preprocessing import Preprocessing
    from adfa.core.runs import RunDir
    from adfa.data import Traverse, TripletDataset, read_split, resolve_traverse
    from adfa.data.bad_input import frame_options, skip_summary
    from adfa.train_day.config import PROFILES
    from adfa.train_day.loop import LOSS_CURVE, describe_run, train_day
    from adfa.training.distributed import on_main, setup, teardown
    from adfa.training.validation import validation_from_args

    height, width = args.size or (None, None)
    config = override(select_profile(PROFILES, args.profile), steps=args.steps, batch_size=args.batch_size,
                      height=height, width=width,
                      learning_rate=args.learning_rate, smoothness_weight=args.smoothness_weight,
                      pose_translation_scale=args.pose_translation_scale, pose_zero_init=args.pose_zero_init,
                      poses=args.poses, pose_unit_m=args.pose_unit_m,
                      activation=args.activation, disparity=args.disparity, pretrained=args.pretrained,
                      num_workers=args.num_workers).validate()
    ctx = setup(args.device)
    try:
        # rank 0 first: a night-town name makes the town on first use, once
        folders = on_main(ctx, lambda: [resolve_traverse(t, args.profile) for t in args.traverse])
        stamps = read_split(args.split) if args.split else None
        traverses = [Traverse(folder, **frame_options(args)) for folder in folders]
        size = (config.height, config.width)
        dataset = TripletDataset(traverses, size, augment=config.augment, crop=args.crop,
                                 timestamps=stamps, pose_source=config.poses if config.known_poses else None)
        if ctx.is_main:
            print(f"train-day: {len(dataset)} samples from {', '.join(map(str, folders))} "
                  f"({dataset.dropped_static} static frames left out); {describe_run(config, len(dataset))}")
        run_dir = RunDir(args.out)
        validation = on_main(ctx, lambda: validation_from_args(args, args.profile, size, args.crop))
        inputs = {"traverses": [str(f.resolve()) for f in folders],
                  "split": str(Path(args.split).resolve()) if args.split else None}
        preprocessing = Preprocessing(size, args.crop).to_dict()
        result = train_day(run_dir, config, dataset, ctx, inputs, preprocessing, profile=args.profile, seed=args.seed,
                           resume=args.resume, validation=validation)
        if ctx.is_main:
            print(f"day model: {run_dir.path} (step {result.step}, loss {result.record.get('loss', float('nan')):.4f});"
                  f" loss curve {run_dir.path / LOSS_CURVE}")
            if args.skip_bad:
                print(skip_summary([t.problems for t in traverses]))
    finally:
        teardown(ctx)
