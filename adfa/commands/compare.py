"""`adfa compare`: the paper's Table 1 on the night town (and the Fig. 4 / failure-case figures)."""

from __future__ import annotations

import argparse

HELP = "Table 1: Monodepth2 day/night, CycleGAN, ADFA (other town), ADFA on night-test; figures"

FAILURE_ROW = "adfa"  # whose worst frames failure_cases.png shows, where it is a row
# the run each row's option names (--md2-day RUN, ...), in adfa.evaluation.tables.TABLE1_ROWS order
RUN_OPTIONS = {
    "md2_day": "train-day on day-train",
    "md2_night": "train-day on night-train",
    "cyclegan": "train-cyclegan (night->day, then its day model)",
    "adfa_other": "train-night from a day model trained on a town of another seed (the paper's ADFA-with-KITTI row)",
    "adfa": "train-night from --md2-day's model",
    "paired": "train-night --objective paired from --md2-day's model: a reference row, not ADFA",
}


def configure(parser: argparse.ArgumentParser) -> None:
    from adfa.core.cli import nonnegative_int, positive_float, positive_int
    from adfa.core.config import add_profile_flag
    from adfa.evaluation.protocols import PROTOCOLS

    for row, help in RUN_OPTIONS.items():
        parser.add_argument("--" + row.replace("_", "-"), metavar="RUN", help=help)
    parser.add_argument("--day-twin", metavar="TRAVERSE",
                        help="the test traverse's day twin (adfa make-town --day-twins, e.g. night-test-by-day): "
                             "adds --md2-day on the same frames by day, the ceiling of any adaptation of F_n")
    parser.add_argument("--test", default="night-test", help="test traverse: a night-town name or a folder")
    parser.add_argument("--gt-depths", metavar="NPZ",
                        help="GT from `adfa export-gt` (default: exported from the traverse's depth/ into --out)")
    add_profile_flag(parser, "night-town profile for a traverse name")
    parser.add_argument("--protocol", choices=sorted(PROTOCOLS), default="monodepth2")
    parser.add_argument("--max-depth", type=positive_float, nargs="+", default=[40.0, 60.0], metavar="M")
    parser.add_argument("--figure-frames", type=nonnegative_int, default=4, help="rows of the qualitative figure")
    parser.add_argument("--failure-frames", type=nonnegative_int, default=5, help="worst frames in the failure figure")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="writes table1.{md,csv,json}, bounds.json, fig4_qualitative.png, failure_cases.png")
    parser.add_argument("--batch-size", type=positive_int, default=8)
    parser.add_argument("--device", default="cpu")


def run(args: argparse.Namespace) -> None:
    from pathlib import Path

    from adfa.core.errors import UserError
    from adfa.core.fileio import write_json
    from adfa.core.runs import RunDir
    from adfa.evaluation.comparison import ceiling_bounds, comparison_figures
    from adfa.evaluation.protocols import get_protocol
    from adfa.evaluation.report import to_markdown
    from adfa.evaluation.tables import (
        REFERENCE_ROWS,
        TABLE1_ROWS,
        TestSet,
        evaluate_run,
        open_day_twin,
        open_test_set,
        write_tables,
    )

    chosen = {row: getattr(args, row) for row in RUN_OPTIONS if getattr(args, row)}
    if not chosen:
        raise UserError("name at least one run: --md2-day, --md2-night, --cyclegan, --adfa-other, --adfa, --paired")
    if args.day_twin and not args.md2_day:
        raise UserError("--day-twin evaluates the --md2-day run on the day twin: pass --md2-day too")
    for row, run_dir in chosen.items():
        name, kind, wanted = TABLE1_ROWS[row]
        info = RunDir(run_dir).info()
        if info["kind"] != kind:
            raise UserError(f"{run_dir}: the {name} row needs a {kind!r} run, this is a {info['kind']!r} run")
        objective = info["config"].get("objective", "adversarial") if wanted else None
        if objective != wanted:
            raise UserError(f"{run_dir}: the {name} row needs a train-night run with --objective {wanted}, "
                            f"this one is {objective}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    protocol = get_protocol(args.protocol)
    crops = {run_dir: RunDir(run_dir).crop() for run_dir in chosen.values()}
    if len(set(crops.values())) > 1:
        seen = ", ".join(f"{run}: {crop or 'none'}" for run, crop in crops.items())
        raise UserError(f"the rows' runs see different crops ({seen}); compare models trained on one crop")
    test = open_test_set(args.test, args.profile, args.gt_depths, out).cut(next(iter(crops.values())), protocol,
                                                                           "the compared runs")
    results = {row: evaluate_run(TABLE1_ROWS[row][0], run_dir, test, protocol, args.max_depth, args.batch_size,
                                 args.device) for row, run_dir in chosen.items()}
    if args.day_twin:
        twin = TestSet(open_day_twin(args.day_twin, args.profile), test.gt)
        results["ceiling"] = evaluate_run(TABLE1_ROWS["ceiling"][0], args.md2_day, twin, protocol, args.max_depth,
                                          args.batch_size, args.device, predictor=results["md2_day"].predictor)
    for row, r in results.items():
        r.row.update(id=row, reference=row in REFERENCE_ROWS)
    rows = [r.row for r in results.values()]
    written = write_tables(rows, out, "table1")
    day, ceiling = (results[row].row if row in results else None for row in ("md2_day", "ceiling"))
    bounds = ceiling_bounds(day, ceiling)
    write_json(out / "bounds.json", bounds)
    written += [out / "bounds.json"]
    written += comparison_figures(list(results.values()), test, out, args.figure_frames, args.failure_frames,
                                  failure=results.get(FAILURE_ROW))
    print(f"protocol {protocol.name}; {len(test.gt.timestamps)} frames of {test.traverse.path}")
    print(to_markdown(rows))
    for line in bounds["bounds"]:
        print(f"note {line}")
    print("wrote " + ", ".join(str(p) for p in written))
