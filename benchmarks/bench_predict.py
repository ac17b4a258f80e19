"""`adfa predict` throughput: frames/s of the depth path at 64x128, 128x256 and 192x640, against the peak.

Each size is a day model (ResNet18 F_d + G_d, random init) trained at that size, so images go in unresized:
`adfa.inference.predict.predict_batch` on batches of uint8 frames (to tensor, `DepthPredictor.predict_depth` under
no_grad, depth to numpy), as `adfa predict` runs it; image decoding and writing the PNGs are not timed. The
`-cl` rows run the same networks channels-last (not what `adfa predict` does; measured to decide whether it
would pay on this host).

    python -m benchmarks.bench_predict [--batches 5] [--batch-size 8] [--threads 2]

Batches are timed in turns (every size and variant, then again). FLOPs (convolutions) are counted by torch's
FlopCounterMode; the share of peak is against the fp32 matrix-product peak measured in the same run.
"""

from __future__ import annotations

import argparse
import datetime
import os
import statistics
import sys
import time

import numpy as np
import torch

from adfa.core.host import cpu_name
from adfa.inference.depth_predictor import DepthPredictor
from adfa.inference.predict import predict_batch
from adfa.nets.day_depth import DayDepthModel
from adfa.train_day.config import TrainDayConfig
from benchmarks.peak import describe, peaks, share_text

SIZES = ((64, 128), (128, 256), (192, 640))


def _predictor(h: int, w: int, channels_last: bool) -> DepthPredictor:
    config = TrainDayConfig(height=h, width=w, poses="vo")
    model = DayDepthModel(config.architecture)
    if channels_last:
        model = model.to(memory_format=torch.channels_last)
    return DepthPredictor(model.day_encoder, model.depth_decoder, (h, w), config.disparity)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_predict")
    parser.add_argument("--batches", type=int, default=5, help="timed batches per row (after one warm-up)")
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args([] if argv is None else argv)
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    rows, frames, gflop = {}, {}, {}
    for h, w in SIZES:
        frames[h, w] = list(rng.integers(0, 256, (args.batch_size, h, w, 3), dtype=np.uint8))
        for cl in (False, True):
            name = f"{h}x{w}" + ("-cl" if cl else "")
            predictor = _predictor(h, w, cl)
            rows[name] = (predictor, (h, w))
            predict_batch(predictor, frames[h, w])  # warm-up
    from torch.utils.flop_counter import FlopCounterMode

    for name, (predictor, size) in rows.items():
        with FlopCounterMode(display=False) as counter:
            predict_batch(predictor, frames[size])
        gflop[name] = counter.get_total_flops() / 1e9 / args.batch_size
    wall: dict[str, list[float]] = {name: [] for name in rows}
    load_before = os.getloadavg()[0]
    for i in range(args.batches):
        for name in rows if i % 2 == 0 else list(rows)[::-1]:
            predictor, size = rows[name]
            start = time.perf_counter()
            predict_batch(predictor, frames[size])
            wall[name].append(time.perf_counter() - start)
    load_after = os.getloadavg()[0]
    peak = peaks()

    cmd = "python -m benchmarks.bench_predict " + " ".join(argv or [])
    print("## `adfa predict` throughput (ResNet18 F_d + G_d, fp32)\n")
    print(f"`{cmd.strip()}` on {datetime.date.today()}, {cpu_name()}, {os.cpu_count()} cores, {args.threads} threads, "
          f"torch {torch.__version__}; batches of {args.batch_size}, {args.batches} timed per row after one warm-up, "
          f"in turns; load average {load_before:.1f} -> {load_after:.1f}; {describe(peak)}.\n")
    print("| size | layout | GFLOP/frame | fastest s/batch | median s/batch | frames/s (median) | GFLOP/s (median) | "
          "share of fp32 peak |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for name in rows:
        median = statistics.median(wall[name])
        rate = args.batch_size / median
        layout = "channels-last" if name.endswith("-cl") else "NCHW (adfa predict)"
        print(f"| {name.removesuffix('-cl')} | {layout} | {gflop[name]:.2f} | {min(wall[name]):.3f} | {median:.3f} | "
              f"{rate:.1f} | {gflop[name] * rate:.1f} | {share_text(gflop[name] * rate, peak['fp32'])} |")
    print()


if __name__ == "__main__":
    main(sys.argv[1:])
