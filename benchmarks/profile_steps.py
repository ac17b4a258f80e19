"""Where a training step's time goes: torch.profiler's top operators (CPU) for the train-day step with known
poses, with the pose network, the train-night step (F_n against the PatchGANs) and CycleGAN's (width 16, its
batch is --batch-size: 1 as trained), at 64x128.

    python -m benchmarks.profile_steps [--steps 3] [--threads 2] [--top 15] [--steps-of known,posenet,night,cyclegan]

Each step is warmed up once, then `--steps` steps are profiled; the tables give self CPU time per operator
summed over those steps (`torch.profiler.profile(activities=[CPU])`, `key_averages()` sorted by self CPU
time). Not part of `make bench` (its name does not start with `bench_`).
"""

from __future__ import annotations

import argparse
import os
import sys

import torch
from torch.profiler import ProfilerActivity, profile

from adfa.core.host import cpu_name
from adfa.train_day.config import TrainDayConfig
from adfa.training.memory import keep_freed_memory
from benchmarks.bench_adversarial import _night_step
from benchmarks.bench_train import _batch, _ours


def _day(poses: str, h: int, w: int, b: int):
    config = TrainDayConfig(height=h, width=w, batch_size=b, poses=poses)
    step, batch = _ours(config)[1], _batch(b, h, w)
    return lambda: step(batch)


def _cyclegan(h: int, w: int, b: int):
    from benchmarks.step_times import _cyclegan_step

    return _cyclegan_step(16, b, (h, w))   # the demo and reference profiles' width


STEPS = {"known": lambda h, w, b: _day("vo", h, w, b), "posenet": lambda h, w, b: _day("posenet", h, w, b),
         "night": _night_step, "cyclegan": _cyclegan}


def table(step, steps: int, top: int) -> str:
    """The `top` operators by self CPU time over `steps` profiled calls of `step` (after one warm-up)."""
    step()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(steps):
            step()
    return prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=top, max_name_column_width=48)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.profile_steps")
    parser.add_argument("--steps", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--top", type=int, default=15)
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--steps-of", default=",".join(STEPS), help=f"which steps ({', '.join(STEPS)})")
    args = parser.parse_args([] if argv is None else argv)
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    keep_freed_memory()  # as the trainers do
    print(f"`python -m benchmarks.profile_steps {' '.join(argv or [])}`: {cpu_name()},"
          f" {os.cpu_count()} cores, {args.threads} threads, torch {torch.__version__}, load average "
          f"{os.getloadavg()[0]:.1f}\n")
    for name in args.steps_of.split(","):
        print(f"### {name} (64x128, batch {args.batch_size}, {args.steps} steps)\n")
        print("```\n" + table(STEPS[name](64, 128, args.batch_size), args.steps, args.top) + "```\n")


if __name__ == "__main__":
    main(sys.argv[1:])
