"""`adfa predict`: depth maps (.npy, metres) and magma PNGs for a folder of images or a traverse."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "predict depth (.npy metres + magma PNG per image, at the image's size, of the model's crop) with a depth run"


def configure(parser: argparse.ArgumentParser) -> None:
    from adfa.core.cli import positive_int
    from adfa.core.config import add_profile_flag
    from adfa.core.locks import add_wait_flag
    from adfa.data.bad_input import add_frame_flags

    parser.add_argument("--model", required=True, metavar="RUN", help="a depth run folder (day, ADFA or CycleGAN)")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--images", metavar="DIR", help="a folder of .png/.jpg images")
    parser.add_argument("--gps", metavar="CSV", help="with --images: its GPS table (image,latitude,longitude"
                                                     "[,timestamp]); outputs are named by timestamp where it has one")
    source.add_argument("--traverse", metavar="NAME",
                        help="a night-town traverse name or a traverse folder (outputs named by timestamp)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder (rerun to resume)")
    parser.add_argument("--batch-size", type=positive_int, default=8)
    parser.add_argument("--device", default="cpu", help="cpu or cuda")
    add_profile_flag(parser, "night-town profile for --traverse (default: the run's)", default=None)
    parser.add_argument("--overwrite", action="store_true", help="predict again images already in --out")
    add_frame_flags(parser)  # for --traverse
    add_wait_flag(parser)


def image_folder(images: str, gps: str | None) -> tuple[list[Path], list[str]]:
    """(image files, output names) of an image folder: every image by name, or with a GPS table its images in
    frame order, named by timestamp where the table has them."""
    from adfa.data.gps_table import read_gps_table
    from adfa.data.image_files import list_images

    if gps is None:
        paths = list_images(images)
        return paths, [path.stem for path in paths]
    table = read_gps_table(images, gps)
    stems = [str(t) for t in table.timestamps] if table.has_timestamps else [path.stem for path in table.paths]
    return table.paths, stems


def run(args: argparse.Namespace) -> None:
    import adfa.inference.predict as p
    from adfa.core.errors import UserError
    from adfa.core.locks import locked
    from adfa.data.bad_input import frame_options, skip_summary
    from adfa.data.image_files import read_image
    from adfa.data.images import crop_box

    if args.gps and not args.images:
        raise UserError("--gps goes with --images (a traverse brings its own gps/ins.csv)")
    predictor = p.load_model(args.model, args.device)
    size, resize, crop = tuple(predictor.input_size), p.input_resize(predictor), p.input_crop(predictor)
    if args.images:
        paths, stems = image_folder(args.images, args.gps)
        source = str(Path(args.images).resolve())

        def load(i):
            return read_image(paths[i], size, resize, crop)
    else:
        traverse = p.open_traverse(args.traverse, args.profile or p.run_profile(args.model), **frame_options(args))
        stems = [str(int(t)) for t in traverse.timestamps]
        source = str(getattr(traverse, "path", args.traverse))

        top, bottom, left, right = crop_box(crop, *traverse.image_size, str(traverse.path))

        def load(i):
            return traverse.load_image(i, size=size, crop=crop, resize=resize), (bottom - top, right - left)
    with locked(args.out, wait=args.wait):
        p.open_output(Path(args.out), {"model": str(Path(args.model).resolve()), "source": source,
                                       "input_size": list(size),
                                       "preprocessing": p.input_preprocessing(predictor).to_dict()}, args.overwrite)
        done = p.predict_to_folder(predictor, stems, load, args.out, args.batch_size, args.overwrite)
    print(f"adfa predict: {done} images predicted, {len(stems) - done} already in {args.out}")
    if args.traverse and args.skip_bad:
        print(skip_summary([traverse.problems]))
