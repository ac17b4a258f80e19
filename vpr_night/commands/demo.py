"""Run the whole pipeline on the embedded night town and write `<workdir>/report.md`."""

from __future__ import annotations

from pathlib import Path

HELP = ("the one-command demo: night town, day model, ADFA and baselines, depth tables, place recognition "
        "and the recall curve, with a report")


def configure(parser) -> None:
    from vpr_night.studies.demo import OPTIONAL_ROWS
    from vpr_night.studies.profiles import DEMO_PROFILES

    parser.add_argument("--profile", default="demo", choices=DEMO_PROFILES,
                        help="tiny: toy sizes, minutes; demo: the 128x256 town, 64x128 models, ~25-50 minutes; "
                             "reference: the reference study, hours, always --full")
    parser.add_argument("--workdir", type=Path, help="where runs, tables and pictures go (default: runs/<profile>)")
    parser.add_argument("--full", action="store_true",
                        help="also the stage ablation (Table 2) and the other-town ADFA row of Table 1")
    parser.add_argument("--stop-after", metavar="STAGE", help="stop after this stage (rerun without it to go on)")
    parser.add_argument("--without", nargs="+", default=[], metavar="ROW", choices=OPTIONAL_ROWS,
                        help="a full study without these extra rows, to fit its budget (the results say so): "
                             + "; ".join(f"{name}: {what}" for name, (_, what) in OPTIONAL_ROWS.items()))


def run(args) -> None:
    from vpr_night.studies.demo import build_stages, record_cuts, record_profile, run_stages
    from vpr_night.studies.report import write_report

    workdir = args.workdir or Path("runs") / args.profile
    without = tuple(args.without)
    stages = build_stages(args.profile, workdir, full=args.full, without=without)
    workdir.mkdir(parents=True, exist_ok=True)
    record_profile(workdir, args.profile)
    record_cuts(workdir, without)
    run_stages(stages, workdir, stop_after=args.stop_after)
    if args.stop_after:
        return
    print(f"report: {write_report(args.profile, workdir, [stage.name for stage in stages])}")
