"""Train a place-recognition baseline for its own task on the town's day traverses, when no published
weights are at hand: NetVLAD (GPS positives across day traverses of the same streets), Obj-C5's ResNet50
(object recognition on crops) or Sem-C5's ResNet101 (semantic segmentation). Each logs a held-out score during
training and writes a weights file that `vpr-night index/query --weights METHOD=FILE` takes."""

from __future__ import annotations

from pathlib import Path

HELP = "train NetVLAD, Obj-C5 or Sem-C5 for its own task on day traverses (weights for --weights)"
METHODS = ("nv", "obj-c5", "sem-c5")


def configure(parser) -> None:
    from adfa.core.cli import add_run_flags, positive_int
    from adfa.core.config import add_profile_flag
    from adfa.data.bad_input import add_frame_flags

    parser.add_argument("--method", required=True, choices=METHODS,
                        help="nv: NetVLAD (for nv and nv-c5); obj-c5: ResNet50 classifier; sem-c5: ResNet101 "
                             "segmenter")
    parser.add_argument("--traverse", nargs="+", default=["day-train", "day-train-2"], metavar="NAME",
                        help="day training traverses (night-town names or folders); nv needs two of the same "
                             "streets for its cross-traverse positives")
    parser.add_argument("--val-traverse", metavar="NAME",
                        help="held-out traverse scored during training (default: day-test; nv: its queries, "
                             "default night-query-by-day, which drives day-ref's streets by day)")
    parser.add_argument("--val-database", default="day-ref", metavar="NAME",
                        help="nv only: the held-out references the --val-traverse queries are matched against")
    add_profile_flag(parser, "training settings and night town")
    parser.add_argument("--steps", type=positive_int, help="override the profile's steps (obj-c5, sem-c5)")
    parser.add_argument("--vgg16", type=Path, help="nv: start from this torchvision VGG16 state_dict")
    add_run_flags(parser, "baseline run", resume="continue the run in --out (a finished one is reused)",
                  out_type=Path)
    add_frame_flags(parser)


def _traverses(names, args, problems: list):
    """The traverses `names`, opened with the frame flags; what each leaves out is added to `problems`."""
    from adfa.data import Traverse, resolve_traverse
    from adfa.data.bad_input import frame_options

    traverses = [Traverse(resolve_traverse(name, args.profile), **frame_options(args)) for name in names]
    problems.extend(t.problems for t in traverses)
    return traverses


def _train_netvlad(args, problems: list) -> Path:
    from adfa.data import resolve_traverse
    from baselines.vpr.netvlad_train import PROFILES, train_netvlad
    from vpr_night.frames import traverse_frames
    from vpr_night.settings import PROFILES as VPR_PROFILES

    vpr = VPR_PROFILES[args.profile]

    def frames(name):
        chosen = traverse_frames(resolve_traverse(name, args.profile), vpr.spacing_m, skip_bad=args.skip_bad,
                                 camera_models=args.camera_models, resize_odd_frames=args.resize_odd_frames)
        problems.append(chosen.problems)
        return chosen

    validation = (frames(args.val_traverse or "night-query-by-day"), frames(args.val_database))
    return train_netvlad([frames(t) for t in args.traverse], args.out, (vpr.height, vpr.width),
                         PROFILES[args.profile], args.profile, args.vgg16, args.device, validation=validation,
                         seed=args.seed, resume=args.resume)


def _train_supervised(args, problems: list) -> Path:
    import dataclasses

    from adfa.core.config import override, select_profile
    from adfa.core.preprocessing import Preprocessing
    from adfa.core.runs import RunDir
    from baselines.vpr.supervised import train_supervised

    train = _traverses(args.traverse, args, problems)
    held_out = _traverses([args.val_traverse or "day-test"], args, problems)
    if args.method == "obj-c5":
        from baselines.vpr.obj_c5_train import PROFILES, collect_crops, object_task

        chosen = select_profile(PROFILES, args.profile)
        data, config = chosen.data, override(chosen.train, steps=args.steps)
        task = object_task(collect_crops(train, data.max_frames, data, "object crops"),
                           collect_crops(held_out, data.val_frames, data, "held-out crops"), config, args.seed)
        settings, size = {"crops": dataclasses.asdict(data)}, (data.crop_size, data.crop_size)
    else:
        from baselines.vpr.sem_c5_train import PROFILES, collect_frames, segmentation_task

        chosen = select_profile(PROFILES, args.profile)
        data, config = chosen.data, override(chosen.train, steps=args.steps)
        task = segmentation_task(collect_frames(train, data.max_frames, data.size, "labelled frames"),
                                 collect_frames(held_out, data.val_frames, data.size, "held-out frames"), data,
                                 config, args.seed)
        settings, size = {"segmentation": dataclasses.asdict(data)}, data.size
    inputs = {"traverses": [str(t.path) for t in train], "val_traverse": str(held_out[0].path)}
    preprocessing = Preprocessing(size, normalisation="imagenet").to_dict()
    return train_supervised(RunDir(args.out), task, config, inputs, settings, preprocessing, args.profile,
                            seed=args.seed, resume=args.resume, device=args.device)


def run(args) -> None:
    from adfa.data.bad_input import skip_summary

    problems = []
    path = (_train_netvlad if args.method == "nv" else _train_supervised)(args, problems)
    print(f"{args.method}: {path}\nuse it with: --weights {args.method}={path}")
    if args.skip_bad:
        print(skip_summary(problems))
