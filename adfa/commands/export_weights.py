"""`adfa export-weights`: a trained run as shipped weights (float16 networks, a run folder any command reads)."""

from __future__ import annotations

HELP = "write a day-depth or night-encoder run's networks as float16 weights (e.g. weights/reference/adfa)"


def configure(parser) -> None:
    from adfa.core.locks import add_wait_flag

    parser.add_argument("--run", required=True, metavar="RUN", help="a train-day or train-night run folder")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="the weights folder to write: a new or empty folder outside --run (a run folder is "
                             "never overwritten)")
    parser.add_argument("--day-model", metavar="PATH",
                        help="night-encoder runs: the exported day model's folder, relative to --out (../md2-day)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the weights an earlier export wrote into --out (not weights a manifest lists)")
    add_wait_flag(parser)


def run(args) -> None:
    from adfa.inference.weights import export_weights

    path = export_weights(args.run, args.out, args.day_model, overwrite=args.overwrite, wait=args.wait)
    print(f"{args.run} -> {path} ({path.stat().st_size / 1e6:.1f} MB)")
