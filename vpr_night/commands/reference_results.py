"""Write docs/results/reference.{json,md} from a finished `vpr-night demo --profile reference` workdir."""

from __future__ import annotations

import json
from pathlib import Path

HELP = "reference.json and reference.md (the reference study's tables, figures, targets) from its demo workdir"


def configure(parser) -> None:
    parser.add_argument("--workdir", type=Path, required=True, help="the reference demo's --workdir")
    parser.add_argument("--out", type=Path, default=Path("docs/results"),
                        help="receives reference.json, reference.md and reference-figures/")
    parser.add_argument("--seed", type=int, default=0, help="the reference town's seed")
    parser.add_argument("--other-seed", type=Path, metavar="JSON",
                        help='the models on a town of another seed: {"ADFA": x, "Monodepth2 (Day)": y}, night-test '
                             "Abs Rel at 40 m (default: the demo's depth/seed1-*.json)")
    parser.add_argument("--weights-out", type=Path, metavar="DIR",
                        help="also export the day model and ADFA as float16 weights with a manifest (e.g. "
                             "weights/reference)")
    parser.add_argument("--readme", type=Path, metavar="FILE",
                        help="also rewrite the headline tables in this README's reference-results block "
                             "(e.g. README.md)")


def run(args) -> None:
    import shutil

    from adfa.core.fileio import read_json, write_json, write_text
    from adfa.core.paths import portable
    from vpr_night.studies.reference_results import (
        FIGURES,
        build_reference_results,
        check_reference_workdir,
        reference_markdown,
    )

    check_reference_workdir(args.workdir)       # before anything is read or written
    other = read_json(args.other_seed) if args.other_seed else None
    result = build_reference_results(args.workdir, args.seed, other)
    figures_dir = args.out / "reference-figures"
    figures = {}
    for source, _ in FIGURES:
        path = args.workdir / source
        if path.exists():
            figures_dir.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, figures_dir / path.name)
            figures[source] = f"reference-figures/{path.name}"
    here = Path.cwd()   # the command as recorded: no machine folder (adfa.core.paths.portable)
    command = f"vpr-night reference-results --workdir {portable(args.workdir, here)} --out {portable(args.out, here)}"
    if args.weights_out:
        from vpr_night.studies.reference_results import ship_weights

        manifest = ship_weights(args.workdir, args.weights_out, result, command)
        print(f"weights -> {args.weights_out} ({sum(f['bytes'] for f in manifest['files'].values()) / 1e6:.1f} MB)")
    write_json(args.out / "reference.json", result)
    write_text(args.out / "reference.md", reference_markdown(result, args.workdir, command, figures))
    if args.readme:
        from vpr_night.studies.reference_results import readme_block, replace_readme_block

        write_text(args.readme, replace_readme_block(args.readme.read_text(), readme_block(result), str(args.readme)))
    for target in result["targets"]:
        print(f"{'met ' if target['met'] else 'MISS'} {target['target']}: {target['value']}")
    print(json.dumps({k: result[k] for k in ("town", "weights")}), f"-> {args.out / 'reference.json'}")
