"""Training cost of the adversarial stages against the day training, in one run: an `adfa train-night` step
(F_d forward, F_n forward/backward, the D_i of cnv-3..5), a CycleGAN step (both generators and both 70x70
PatchGANs; the demo's narrow networks and the paper's ngf 64 / 9 blocks) and the peer, an `adfa train-day`
step (depth + pose ResNet18s, frames 0, -1, 1, 4 scales), all at 64x128 on random images.

The paper (its commented-out Table) puts CycleGAN + DepthNet at 60 h of training against ADFA's 8 h. The
demo budgets of train-night and train-cyclegan (a few minutes each) follow from these step times.

    python -m benchmarks.bench_adversarial [--steps 3] [--threads 2]

Steps are timed in turns so that load from other processes hits every variant alike.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time

import torch

from adfa.core.host import cpu_name
from adfa.core.threads import torch_threads
from adfa.training.memory import keep_freed_memory


def _night_step(h, w, batch):
    from adfa.nets.resnet import ResNetEncoder
    from adfa.train_night.config import PROFILES
    from adfa.train_night.networks import build_night_networks
    from adfa.train_night.step import AdversarialStep

    config = dataclasses.replace(PROFILES["demo"], batch_size=batch)
    update = AdversarialStep(build_night_networks(ResNetEncoder(18), config.adapt_stages, config.disc_max_width),
                             config)
    update.train_mode()
    day, night = torch.rand(batch, 3, h, w), torch.rand(batch, 3, h, w) * 0.2
    return lambda: update(day, night)


def _cyclegan_step(h, w, profile):
    from baselines.depth.cyclegan import PROFILES, CycleGAN, CycleGANStep

    config = PROFILES[profile]
    update = CycleGANStep(CycleGAN(config), config)
    day, night = torch.rand(config.batch_size, 3, h, w), torch.rand(config.batch_size, 3, h, w) * 0.2
    return lambda: update(night, day)


def _day_step(h, w, batch):
    from adfa.nets.day_depth import DayDepthModel
    from adfa.train_day.config import TrainDayConfig
    from adfa.train_day.step import day_loss

    config = TrainDayConfig(height=h, width=w, batch_size=batch)
    model = DayDepthModel(config.architecture)
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-4)
    k = torch.tensor([[0.58 * w, 0, 0.5 * w, 0], [0, 1.92 * h, 0.5 * h, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    k = k.expand(batch, 4, 4).contiguous()
    color = torch.rand(batch, 3, 3, h, w)
    sample = {"color": color, "color_aug": color, "K": k, "inv_K": torch.linalg.inv(k)}

    def step():
        disps, poses = model(sample["color_aug"])
        loss, _ = day_loss(disps, poses, sample, config)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    return step


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_adversarial")
    parser.add_argument("--steps", type=int, default=3, help="timed steps per variant (after one warm-up)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--batch-size", type=int, default=8, help="of train-night and the peer")
    args = parser.parse_args([] if argv is None else argv)
    with torch_threads(args.threads):   # restored after: main() also runs in-process (tests, the runner)
        _report(args, argv)


def _report(args, argv: list[str] | None) -> None:
    torch.manual_seed(0)
    keep_freed_memory()  # as the trainers do (adfa.training.memory)
    h, w, b = 64, 128, args.batch_size
    variants = {  # name -> (samples per step, step)
        f"train-night (cnv-3..5, batch {b})": (b, _night_step(h, w, b)),
        "cyclegan demo (ngf 16, 6 blocks, batch 1)": (1, _cyclegan_step(h, w, "demo")),
        "cyclegan paper nets (ngf 64, 9 blocks, batch 1)": (1, _cyclegan_step(h, w, "paper")),
        f"peer: train-day (batch {b})": (b, _day_step(h, w, b)),
    }
    for _, step in variants.values():
        step()  # warm-up
    wall: dict[str, list[float]] = {name: [] for name in variants}
    load_before = os.getloadavg()[0]
    for _ in range(args.steps):
        for name, (_, step) in variants.items():
            t0 = time.perf_counter()
            step()
            wall[name].append(time.perf_counter() - t0)
    load_after = os.getloadavg()[0]

    peer = next(n for n in variants if n.startswith("peer"))
    peer_rate = variants[peer][0] / min(wall[peer])
    cmd = "python -m benchmarks.bench_adversarial " + " ".join(argv or [])
    print(f"## Adversarial training cost ({h}x{w}) against the day training\n")
    print(f"`{cmd.strip()}` on {cpu_name()}, {os.cpu_count()} cores, "
          f"{args.threads} threads, torch {torch.__version__}; load average {load_before:.1f} -> {load_after:.1f} "
          "(other processes share the cores when it is above ~0).\n")
    print("| variant | fastest s/step | median s/step | images/s (fastest) | vs peer images/s |")
    print("|---|---|---|---|---|")
    for name, (samples, _) in variants.items():
        best, median = min(wall[name]), statistics.median(wall[name])
        print(f"| {name} | {best:.3f} | {median:.3f} | {samples / best:.2f} | {samples / best / peer_rate:.2f}x |")
    print()


if __name__ == "__main__":
    main(sys.argv[1:])
