"""Per-step CPU and wall time of one training step, for old-against-new comparisons across checkouts.

    PYTHONPATH=<checkout> python -m benchmarks.step_times {known,posenet,night,cyclegan} [--threads 1] [--steps 10]
        [--width 16] [--batch 1]

The step is built as `bench_train` (`_ours` on `_batch(8, 64, 128)`) and `bench_adversarial`
(`_night_step(64, 128, 8)`) build it, and CycleGAN's as its trainer does at 64x128 with generator and
discriminator widths `--width` (ngf = ndf) and `--batch` images a side (the reference study chose its width by
this step's time: docs/benchmarks.md), after `keep_freed_memory()` where the checkout has it (as its trainers
call it); one warm-up, then `--steps` timed steps. Run the two checkouts in turns and compare the medians.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import torch


def _cyclegan_step(width: int, batch: int, size: tuple[int, int] = (64, 128)):
    from baselines.depth.cyclegan import CycleGAN, CycleGANConfig, CycleGANStep

    config = CycleGANConfig(ngf=width, ndf=width, n_blocks=6)
    step = CycleGANStep(CycleGAN(config), config)
    step.train_mode()
    day, night = torch.rand(batch, 3, *size), torch.rand(batch, 3, *size)
    return lambda: step(day, night)


def _step(name: str, width: int, batch: int):
    if name == "cyclegan":
        return _cyclegan_step(width, batch)
    if name == "night":
        from benchmarks.bench_adversarial import _night_step

        return _night_step(64, 128, 8)
    from adfa.train_day.config import TrainDayConfig
    from benchmarks.bench_train import _batch, _ours

    step, batch = _ours(TrainDayConfig(poses="vo" if name == "known" else "posenet"))[1], _batch(8, 64, 128)
    return lambda: step(batch)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.step_times")
    parser.add_argument("step", choices=("known", "posenet", "night", "cyclegan"))
    parser.add_argument("--width", type=int, default=16, help="cyclegan: ngf = ndf")
    parser.add_argument("--batch", type=int, default=1, help="cyclegan: images a side")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--steps", type=int, default=10)
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    try:
        from adfa.training.memory import keep_freed_memory
    except ImportError:  # a checkout from before issue 25
        pass
    else:
        keep_freed_memory()
    step = _step(args.step, args.width, args.batch)
    step()
    cpu, wall = [], []
    for _ in range(args.steps):
        start, start_cpu = time.perf_counter(), time.process_time()
        step()
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    print(f"{args.step}: cpu min {min(cpu):.3f} median {statistics.median(cpu):.3f} s/step, "
          f"wall min {min(wall):.3f} median {statistics.median(wall):.3f} s/step")


if __name__ == "__main__":
    main(sys.argv[1:])
