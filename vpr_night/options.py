"""Command-line options shared by `vpr-night index` and `query`, and the objects they resolve to."""

from __future__ import annotations

import argparse
import contextlib
import sys
import warnings
from pathlib import Path

from adfa.cli_tools import UserError
from adfa.config import PROFILE_NAMES, override, select_profile
from vpr_night.config import PROFILES, VPRConfig
from vpr_night.confs import confs

DEFAULT_WORKDIR = Path("runs/vpr")


def add_common(parser: argparse.ArgumentParser, methods_default: tuple[str, ...] = ("ours-c5",)) -> None:
    parser.add_argument("--traverse", required=True,
                        help="day | night (the town's day-ref / night-query, or RobotCar's VPR runs), a traverse "
                             "name under --data-root, or a folder")
    parser.add_argument("--dataset", choices=("nighttown", "robotcar"), default="nighttown")
    parser.add_argument("--data-root", type=Path, help="folder holding the traverses (default: the town of "
                                                      "--profile in the data folder)")
    parser.add_argument("--camera-models", type=Path, help="RobotCar SDK camera models, to undistort")
    parser.add_argument("--skip-bad", action="store_true", help="skip bad frames instead of stopping")
    parser.add_argument("--method", nargs="+", default=list(methods_default), choices=list(confs), metavar="M",
                        help=f"descriptor methods: {', '.join(confs)}")
    parser.add_argument("--profile", choices=PROFILE_NAMES, default="demo")
    parser.add_argument("--size", type=int, nargs=2, metavar=("H", "W"), help="image size (profile's default)")
    parser.add_argument("--spacing", type=float, help="GPS sampling distance in metres (profile: 2)")
    parser.add_argument("--first-n", type=int, help="keep the first N frames before sampling (paper: 6000)")
    parser.add_argument("--batch-size", type=int)
    parser.add_argument("--workdir", type=Path, default=DEFAULT_WORKDIR, help="descriptors, indices and matches")
    parser.add_argument("--weights", action="append", default=[], metavar="NAME=FILE",
                        help="local weights: nv=Patch-NetVLAD .pth.tar, obj-c5=torchvision ResNet50, "
                             "sem-c5=ResNet101 or LW-RefineNet, vgg16=torchvision VGG16 (to train NetVLAD)")
    parser.add_argument("--day-model", type=Path, help="day-depth run (F_d; default: the night run's day model)")
    parser.add_argument("--night-model", type=Path, help="night-encoder run (F_n)")
    parser.add_argument("--train-traverse", nargs="+", default=["day-train", "day-train-2"], metavar="NAME",
                        help="day traverses of the same streets NetVLAD trains on without --weights nv=FILE "
                             "(GPS positives across them)")
    parser.add_argument("--device", default="cpu")


def vpr_config(args) -> VPRConfig:
    config = select_profile(PROFILES, args.profile)
    size = args.size or (None, None)
    return override(config, height=size[0], width=size[1], spacing_m=args.spacing, first_n=args.first_n,
                    batch_size=args.batch_size)


def parse_weights(items: list[str]) -> dict[str, Path]:
    weights = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or name not in {"nv", "obj-c5", "sem-c5", "vgg16"}:
            raise UserError(f"--weights {item!r}: expected NAME=FILE with NAME one of nv, obj-c5, sem-c5, vgg16")
        if not Path(path).is_file():
            raise UserError(f"--weights {name}={path}: file not found")
        weights[name] = Path(path)
    return weights


def frames_for(args, traverse: str, config: VPRConfig):
    from vpr_night.frames import traverse_folder, traverse_frames

    folder = traverse_folder(traverse, args.dataset, args.data_root, args.profile)
    return traverse_frames(folder, config.spacing_m, config.first_n, args.skip_bad, args.camera_models)


def context(args, config: VPRConfig):
    from vpr_night.extractors import Context

    return Context(device=args.device, weights=parse_weights(args.weights), day_model=args.day_model,
                   night_model=args.night_model, workdir=args.workdir, profile=args.profile,
                   size=(config.height, config.width),
                   train_frames=lambda: [frames_for(args, t, config) for t in args.train_traverse])


@contextlib.contextmanager
def warnings_to_stderr(prog: str):
    """Show the library's warnings (k clamped, index settings reduced) as one `prog: warning: ...` line each."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        finally:
            for w in caught:
                print(f"{prog}: warning: {w.message}", file=sys.stderr)
