"""Command-line options shared by `vpr-night index`, `query` and `export-vpr-folder`, and what they resolve to:
the frames, the `VPRConfig` settings and the extractors' `Context` that `vpr_night.api` takes."""

from __future__ import annotations

import argparse
import contextlib
import sys
import warnings
from pathlib import Path

from adfa.core.cli import add_size_flag, positive_float, positive_int
from adfa.core.config import add_profile_flag, by_profile, override, select_profile
from adfa.core.errors import UserError
from adfa.core.locks import add_wait_flag
from adfa.data.bad_input import add_frame_flags, skip_summary
from adfa.data.resolve import DATASETS as TRAVERSE_DATASETS
from vpr_night.methods import HEAD_TRAININGS, confs
from vpr_night.settings import PROFILES, VPRConfig

DEFAULT_WORKDIR = Path("runs/vpr")
DATASETS = (*TRAVERSE_DATASETS, "vpr-folder")
WEIGHT_NAMES = ("nv", "obj-c5", "sem-c5", "vgg16", *HEAD_TRAININGS)   # --weights NAME=FILE


def add_source(parser: argparse.ArgumentParser) -> None:
    """Where the frames come from (one of --traverse, --images with --gps, --dataset vpr-folder) and how they
    are sampled."""
    parser.add_argument("--traverse",
                        help="day | night (the town's day-ref / night-query, or RobotCar's VPR runs), a traverse "
                             "name under --data-root, or a folder (./NAME where a folder shares a traverse's name)")
    parser.add_argument("--dataset", choices=DATASETS, default="nighttown",
                        help="vpr-folder: --data-root holds a VPR dataset's database/ and queries/")
    parser.add_argument("--data-root", type=Path, help="folder holding the traverses (default: the town of "
                                                      "--profile in the data folder) or the VPR dataset")
    parser.add_argument("--images", type=Path, metavar="DIR", help="a plain image folder (with --gps)")
    parser.add_argument("--gps", type=Path, metavar="CSV",
                        help="the image folder's GPS table: image,latitude,longitude[,timestamp]")
    add_frame_flags(parser)
    add_profile_flag(parser, "settings and night town")
    parser.add_argument("--spacing", type=positive_float,
                        help=f"GPS sampling distance in metres ({by_profile(PROFILES, 'spacing_m')}; not for "
                             "vpr-folder, whose images are all kept)")
    parser.add_argument("--first-n", type=positive_int, help="keep the first N frames before sampling (paper: 6000)")


def add_common(parser: argparse.ArgumentParser, methods_default: tuple[str, ...] = ("ours-c5",)) -> None:
    add_source(parser)
    parser.add_argument("--method", nargs="+", default=list(methods_default), choices=list(confs), metavar="M",
                        help=f"descriptor methods: {', '.join(confs)}")
    add_size_flag(parser, "image size (default: the profile's)")
    parser.add_argument("--batch-size", type=positive_int,
                        help=f"images per batch (default: the profile's, {by_profile(PROFILES, 'batch_size')})")
    parser.add_argument("--workdir", type=Path, default=DEFAULT_WORKDIR,
                        help="descriptors, indices and matches (one writer at a time)")
    add_wait_flag(parser)
    parser.add_argument("--weights", action="append", default=[], metavar="NAME=FILE",
                        help="local weights: nv=Patch-NetVLAD .pth.tar, obj-c5=torchvision ResNet50, "
                             "sem-c5=ResNet101 or LW-RefineNet, vgg16=torchvision VGG16 (to train NetVLAD), "
                             "ours-vlad / ours-gem=a head of train-baseline (for ours-* and md2-*)")
    parser.add_argument("--day-model", type=Path, help="day-depth run (F_d; default: the night run's day model)")
    parser.add_argument("--night-model", type=Path, help="night-encoder run (F_n)")
    parser.add_argument("--train-traverse", nargs="+", default=["day-train", "day-train-2"], metavar="NAME",
                        help="day traverses of the same streets NetVLAD trains on without --weights nv=FILE "
                             "(GPS positives across them)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--save-descriptors", action="store_true",
                        help="also write <workdir>/<method>/database_descriptors.npy (index) or "
                             "queries_descriptors.npy (query), float32 rows in frames.csv's order")
    parser.add_argument("--no-labels", action="store_true",
                        help="--dataset vpr-folder without positions: the file names are not read for UTM "
                             "coordinates; query writes matches (ranks, no metres) and strips, but no recall")


def sampling_config(args) -> VPRConfig:
    return override(select_profile(PROFILES, args.profile), spacing_m=args.spacing, first_n=args.first_n)


def vpr_config(args) -> VPRConfig:
    size = args.size or (None, None)
    return override(sampling_config(args), height=size[0], width=size[1], batch_size=args.batch_size)


def parse_weights(items: list[str]) -> dict[str, Path]:
    weights = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or name not in WEIGHT_NAMES:
            raise UserError(f"--weights {item!r}: expected NAME=FILE with NAME one of {', '.join(WEIGHT_NAMES)}")
        if not Path(path).is_file():
            raise UserError(f"--weights {name}={path}: file not found")
        weights[name] = Path(path)
    return weights


def frames_for(args, role: str, config: VPRConfig):
    """The frames of the source the arguments name: `role` ("database" or "queries") picks the folder of a
    VPR dataset."""
    from vpr_night.frames import image_folder_frames

    given = [flag for flag, value in (("--traverse", args.traverse), ("--images", args.images)) if value]
    if args.dataset == "vpr-folder":
        given.append("--dataset vpr-folder")
    if len(given) != 1:
        raise UserError(f"name the frames once: {' or '.join(given)}" if given else
                        "name the frames: --traverse NAME, --images DIR --gps CSV or --dataset vpr-folder")
    if (args.gps is None) != (args.images is None):
        raise UserError("--images DIR and --gps CSV go together")
    refuse_traverse_flags(args)
    if getattr(args, "no_labels", False) and args.dataset != "vpr-folder":
        raise UserError("--no-labels is for --dataset vpr-folder (a traverse and --images --gps have positions)")
    if args.images:
        return image_folder_frames(args.images, args.gps, config.spacing_m, config.first_n, args.skip_bad)
    if args.dataset == "vpr-folder":
        from vpr_night.vpr_folder import vpr_folder_frames

        if args.data_root is None:
            raise UserError("--dataset vpr-folder needs --data-root DIR (the folder holding database/ and queries/)")
        return vpr_folder_frames(args.data_root, role, args.first_n, args.skip_bad,   # not the profile's: all kept
                                 labels=not getattr(args, "no_labels", False))
    return traverse_frames_for(args, args.traverse, config)


def refuse_traverse_flags(args) -> None:
    """Refuse the flags that only a traverse takes when the frames are an image folder or a VPR folder
    (--first-n and --skip-bad apply to every form)."""
    form = "--images" if args.images else "--dataset vpr-folder" if args.dataset == "vpr-folder" else None
    flags = {"--camera-models": args.camera_models is not None, "--resize-odd-frames": args.resize_odd_frames,
             "--spacing": form == "--dataset vpr-folder" and args.spacing is not None}
    given = [flag for flag, value in flags.items() if value]
    if form and given:
        raise UserError(f"{given[0]} does not apply to {form} (its images are used as stored, every one of a VPR "
                        "folder kept); it is for --traverse")


def traverse_frames_for(args, traverse: str, config: VPRConfig):
    """The frames of a traverse: of --dataset (the night town where it names a VPR dataset)."""
    from adfa.data.resolve import resolve_traverse
    from vpr_night.frames import traverse_frames

    dataset, root = (args.dataset, args.data_root) if args.dataset in TRAVERSE_DATASETS else ("nighttown", None)
    folder = resolve_traverse(traverse, args.profile, root, dataset)
    return traverse_frames(folder, config.spacing_m, config.first_n, args.skip_bad, args.camera_models,
                           args.resize_odd_frames)


def report_skipped(args, frames) -> None:
    """With --skip-bad, a warning naming each file the frames left out, and the one-line summary."""
    if args.skip_bad and frames.problems is not None:
        for _, reason in frames.problems.items:
            print(f"vpr-night {args.command}: warning: skipped {reason}", file=sys.stderr)
        print(skip_summary([frames.problems]))


def context(args, config: VPRConfig):
    from vpr_night.extractors import Context

    return Context(device=args.device, weights=parse_weights(args.weights), day_model=args.day_model,
                   night_model=args.night_model, workdir=args.workdir, profile=args.profile,
                   size=(config.height, config.width),
                   train_frames=lambda: [traverse_frames_for(args, t, config) for t in args.train_traverse])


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


def add_sequence_flags(parser) -> None:
    """--sequence L and its settings (`vpr_night.sequence`: SeqSLAM with OpenSeqSLAM's defaults)."""
    from adfa.core.cli import nonnegative_int, positive_float, positive_int
    from vpr_night.sequence import VELOCITY, WINDOW
    from vpr_night.sequence_search import CANDIDATES, EXHAUSTIVE_MAX

    parser.add_argument("--sequence", type=positive_int, metavar="L",
                        help="also match sequences (SeqSLAM): score each query by the best straight trajectory "
                             "through the contrast-normalised distances of the L query frames ending at it (fewer "
                             "for the first L-1 queries); writes <workdir>/<method>+seqL/matches.csv")
    parser.add_argument("--sequence-velocity", type=positive_float, nargs=2, metavar=("VMIN", "VMAX"),
                        help=f"reference frames per query frame (default: OpenSeqSLAM's {VELOCITY[0]:g}-"
                             f"{VELOCITY[1]:g} times the ratio of the traverses' median GPS steps, 1 at the same "
                             "spacing)")
    parser.add_argument("--sequence-window", type=positive_int, metavar="R",
                        help=f"references of the local contrast normalisation (default: R_window = {WINDOW})")
    parser.add_argument("--sequence-candidates", type=nonnegative_int, metavar="K",
                        help="search only the trajectories through each query frame's top K references of the "
                             f"index (default: exhaustive up to {EXHAUSTIVE_MAX:,} references, else {CANDIDATES}; "
                             "0: exhaustive); prints what that loses against the exhaustive search unless "
                             "--skip-exact")


def sequence_flags(args) -> dict:
    """The keywords of `vpr_night.api.search_sequences` that --sequence and its settings give ({} without
    --sequence), checked before anything is described; a setting without --sequence is refused."""
    from adfa.core.errors import UserError
    from vpr_night.sequence import VELOCITY, WINDOW, SequenceParams

    given = [flag for flag in ("velocity", "window", "candidates") if getattr(args, f"sequence_{flag}") is not None]
    if given and args.sequence is None:
        raise UserError(f"--sequence-{given[0]} needs --sequence L")
    if not args.sequence:
        return {}
    SequenceParams(args.sequence, *(args.sequence_velocity or VELOCITY), args.sequence_window or WINDOW).validate()
    velocity = tuple(args.sequence_velocity) if args.sequence_velocity else None
    return {"length": args.sequence, "candidates": args.sequence_candidates, "velocity": velocity,
            "window": args.sequence_window}
