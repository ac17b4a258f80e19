"""`vpr-night export-vpr-folder`: a traverse (or image folder) as a VPR dataset's database/ or queries/."""

from __future__ import annotations

from pathlib import Path

HELP = "write a traverse's GPS-sampled frames as a VPR-dataset folder (@UTM_east@UTM_north@...@.jpg)"


def configure(parser) -> None:
    from adfa.core.cli import number
    from adfa.core.locks import add_wait_flag
    from vpr_night.cli_args import add_source

    add_source(parser)
    parser.add_argument("--as", dest="role", required=True, choices=("database", "queries"),
                        help="the dataset folder to write: database (references) or queries")
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="the VPR dataset folder")
    parser.add_argument("--quality", type=number(int, 1, 100), default=95, help="JPEG quality, 1-100")
    add_wait_flag(parser)


def run(args) -> None:
    from adfa.core.errors import UserError
    from adfa.core.locks import locked
    from vpr_night.cli_args import frames_for, report_skipped, sampling_config
    from vpr_night.vpr_folder import export_vpr_folder

    if args.dataset == "vpr-folder":
        raise UserError("export-vpr-folder writes a VPR dataset; read it from --traverse or --images --gps")
    frames = frames_for(args, args.role, sampling_config(args))
    with locked(args.out, wait=args.wait):
        folder = export_vpr_folder(frames, args.out, args.role, args.quality)
    print(f"{len(frames)} frames of {frames.source} (every ~{sampling_config(args).spacing_m:g} m) -> {folder}")
    report_skipped(args, frames)
