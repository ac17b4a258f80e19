"""Train a place-recognition baseline for its own task on the town's day traverses, when no published
weights are at hand: NetVLAD (GPS positives across day traverses of the same streets), Obj-C5's ResNet50
(object recognition on crops), Sem-C5's ResNet101 (semantic segmentation), or a NetVLAD or GeM head on a day
model's F_d (ours-vlad, ours-gem, with GPS positives as NetVLAD). Each logs a held-out score during training and
writes a weights file that `vpr-night index/query --weights METHOD=FILE` takes."""

from __future__ import annotations

from pathlib import Path

HELP = "train NetVLAD, Obj-C5, Sem-C5 or a head on F_d (ours-vlad, ours-gem) on day traverses (for --weights)"


def configure(parser) -> None:
    from adfa.core.cli import add_run_flags, positive_int
    from adfa.core.config import add_profile_flag
    from adfa.data.bad_input import add_frame_flags
    from vpr_night.baseline_training import METHODS

    parser.add_argument("--method", required=True, choices=METHODS,
                        help="nv: NetVLAD (for nv and nv-c5); obj-c5: ResNet50 classifier; sem-c5: ResNet101 "
                             "segmenter; ours-vlad, ours-gem: a NetVLAD or GeM head on --day-model's F_d (for "
                             "ours-* and md2-*)")
    parser.add_argument("--day-model", type=Path, metavar="RUN",
                        help="ours-vlad, ours-gem only: the day-depth run (F_d) whose conv5 the head pools")
    parser.add_argument("--traverse", nargs="+", default=["day-train", "day-train-2"], metavar="NAME",
                        help="day training traverses (night-town names or folders); nv and the heads need two of "
                             "the same streets for their cross-traverse positives")
    parser.add_argument("--val-traverse", metavar="NAME",
                        help="held-out traverse scored during training (default: day-val; nv and the heads: its "
                             "queries, default night-val-query-by-day, which drives day-val-ref's streets by day)")
    parser.add_argument("--val-database", default="day-val-ref", metavar="NAME",
                        help="nv and the heads: the held-out references the --val-traverse queries are matched "
                             "against")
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
        **stopping_overrides(args), day_model=args.day_model))
