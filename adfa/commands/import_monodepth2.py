"""`adfa import-monodepth2`: a published Monodepth2 model (encoder.pth + depth.pth) as a depth run."""

from __future__ import annotations

import argparse

HELP = "import a Monodepth2 model folder (encoder.pth, depth.pth) as a depth run for predict, eval-depth, train-night"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--folder", required=True, metavar="DIR",
                        help="the model folder, e.g. models/mono_640x192 as Monodepth2's download unpacks it")
    parser.add_argument("--out", required=True, metavar="RUN", help="the run folder to write")


def run(args: argparse.Namespace) -> None:
    from adfa.inference.monodepth2 import import_monodepth2

    run_dir = import_monodepth2(args.folder, args.out)
    config = run_dir.info()["config"]
    print(f"adfa import-monodepth2: ResNet-{config['encoder_layers']} at {config['height']}x{config['width']}, "
          f"{'stereo-trained (depth x 5.4, metres)' if config['use_stereo'] else 'mono-trained (depth without scale)'}"
          f" -> {run_dir.path}")
