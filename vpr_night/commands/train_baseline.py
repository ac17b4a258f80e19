"""Train a place-recognition baseline for its own task on the town's day traverses, when no published
weights are at hand: NetVLAD (GPS positives across day traverses of the same streets), Obj-C5's ResNet50
(object recognition on crops) or Sem-C5's ResNet101 (semantic segmentation). Each logs a held-out score during
training and writes a weights file that `vpr-night index/query --weights METHOD=FILE` takes."""

from __future__ import annotations

from pathlib import Path

HELP = "train NetVLAD, Obj-C5 or Sem-C5 for its own task on day traverses (weights for --weights)"


def configure(parser) -> None:
    from adfa.core.cli import add_run_flags, positive_int
    from adfa.core.config import add_profile_flag
    from adfa.data.bad_input import add_frame_flags
    from vpr_night.baseline_training import METHODS

    parser.add_argument("--method", required=True, choices=METHODS,
                        help="nv: NetVLAD (for nv and nv-c5); obj-c5: ResNet50 classifier; sem-c5: ResNet101 "
                             "segmenter")
    parser.add_argument("--traverse", nargs="+", default=["day-train", "day-train-2"], metavar="NAME",
                        help="day training traverses (night-town names or folders); nv needs two of the same "
                             "streets for its cross-traverse positives")
    parser.add_argument("--val-traverse", metavar="NAME",
                        help="held-out traverse scored during training (default: day-val; nv: its queries, "
                             "default night-val-query-by-day, which drives day-val-ref's streets by day)")
    parser.add_argument("--val-database", default="day-val-ref", metavar="NAME",
                        help="nv only: the held-out references the --val-traverse queries are matched against")
    add_profile_flag(parser, "training settings and night town")
    parser.add_argument("--steps", type=positive_int, help="override the profile's steps (obj-c5, sem-c5)")
    parser.add_argument("--vgg16", type=Path, help="nv: start from this torchvision VGG16 state_dict")
    add_run_flags(parser, "baseline run", resume="continue the run in --out (a finished one is reused)",
                  out_type=Path)
    add_frame_flags(parser)


def run(args) -> None:
    from adfa.core.cli import stopping_overrides
    from adfa.data.bad_input import FrameOptions
    from vpr_night import api

    api.train_baseline(api.BaselineSettings(
        args.method, args.out, tuple(args.traverse), args.val_traverse, args.val_database, args.profile, args.steps,
        args.vgg16, args.seed, args.resume, args.device, FrameOptions.from_args(args),
        **stopping_overrides(args)))
