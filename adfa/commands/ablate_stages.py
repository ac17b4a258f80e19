"""`adfa ablate-stages`: the paper's Table 2, which encoder stages to adapt (Sec. 4.3)."""

from __future__ import annotations

import argparse

HELP = "Table 2: train-night with all stages, w/o cnv-1, w/o cnv-1,2, w/o cnv-1,2,3; night-test depth at 40 m"

#: (row name, run folder, adapted stages), the paper's rows
VARIANTS = (("Full conv layers", "all-stages", (1, 2, 3, 4, 5)),
            ("without cnv-1", "without-cnv1", (2, 3, 4, 5)),
            ("without cnv-1,2", "without-cnv1-2", (3, 4, 5)),
            ("without cnv-1,2,3", "without-cnv1-3", (4, 5)))


def configure(parser: argparse.ArgumentParser) -> None:
    from adfa.core.cli import positive_float, positive_int
    from adfa.core.config import add_profile_flag
    from adfa.evaluation.protocols import PROTOCOLS
    from adfa.training.sources import add_source_arguments

    add_source_arguments(parser)
    parser.add_argument("--test", default="night-test", help="test traverse: a night-town name or a folder")
    parser.add_argument("--gt-depths", metavar="NPZ",
                        help="GT from `adfa export-gt` (default: exported from the traverse's depth/ into --out)")
    add_profile_flag(parser, "training settings and night town")
    parser.add_argument("--steps", type=positive_int, help="override the profile's steps of each training")
    parser.add_argument("--protocol", choices=sorted(PROTOCOLS), default="monodepth2")
    parser.add_argument("--max-depth", type=positive_float, nargs="+", default=[40.0], metavar="M")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="one night-encoder run per row (continued where it stopped) and table2.{md,csv,json}")
    parser.add_argument("--batch-size", type=positive_int, default=8, help="prediction batch size")
    parser.add_argument("--device", default="cpu")


def run(args: argparse.Namespace) -> None:
    import copy
    from pathlib import Path

    from adfa.core.config import override, select_profile
    from adfa.core.errors import UserError
    from adfa.core.runs import RunDir
    from adfa.data.bad_input import frame_options, skip_summary
    from adfa.evaluation.protocols import get_protocol
    from adfa.evaluation.report import to_markdown
    from adfa.evaluation.tables import evaluate_run, open_test_set, write_tables
    from adfa.inference.predict import input_crop
    from adfa.train_night.config import PROFILES
    from adfa.train_night.loop import train_night
    from adfa.training.sources import open_sources

    base = override(select_profile(PROFILES, args.profile), steps=args.steps)
    if base.steps < 1:
        raise UserError("--steps must be at least 1")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    protocol = get_protocol(args.protocol)
    sources = open_sources(args.day_model, args.day, args.night, args.profile, args.device, **frame_options(args))
    test = open_test_set(args.test, args.profile, args.gt_depths, out).cut(  # fail early on a bad test set
        input_crop(sources.day_predictor), protocol, args.day_model)
    rows = []
    for name, folder, stages in VARIANTS:
        print(f"{name}: adapting cnv-{','.join(map(str, stages))} -> {out / folder}")
        run_dir = RunDir(out / folder)
        nets = train_night(run_dir, sources.day_predictor.encoder, sources.day_images, sources.night_images,
                           override(base, adapt_stages=stages), sources.inputs, sources.preprocessing,
                           args.profile, resume=True, device=args.device)
        # G_d(F_n): the day predictor with the F_n just trained (what load_predictor would rebuild from the run)
        predictor = copy.copy(sources.day_predictor)
        predictor.encoder = nets.night_encoder.eval()
        rows.append(evaluate_run(name, run_dir.path, test, protocol, args.max_depth, args.batch_size,
                                 args.device, predictor).row)
    written = write_tables(rows, out, "table2")
    print(to_markdown(rows))
    print("wrote " + ", ".join(str(p) for p in written))
    if args.skip_bad:
        print(skip_summary(sources.problems))
