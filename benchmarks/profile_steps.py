"""Where a training step's time goes: torch.profiler's top operators (CPU) for the step of every trainer, each
with the reference profile's batch and networks at 64x128 (`--batch-size` overrides the batch): train-day with
known poses and with the pose network, train-night (F_n against the PatchGANs), CycleGAN (width 16, batch 1),
NetVLAD (one update of conv5 + NetVLAD on cached conv4 maps: `--batch-size` mined tuples of a query, its positive
and the negatives), Obj-C5 (ResNet50 on object crops) and Sem-C5 (ResNet101 + decoder on whole frames).

    python -m benchmarks.profile_steps [--steps 3] [--threads 2] [--top 15] [--batch-size B]
        [--steps-of known,posenet,night,cyclegan,netvlad,obj-c5,sem-c5]

Each step is warmed up once, then `--steps` steps are profiled; the tables give self CPU time per operator
summed over those steps (`torch.profiler.profile(activities=[CPU])`, `key_averages()` sorted by self CPU
time). Not part of `make bench` (its name does not start with `bench_`).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch.profiler import ProfilerActivity, profile

from adfa.core.host import SIDE, cpu_name, peak_gflops
from adfa.core.threads import torch_threads
from adfa.train_day.config import TrainDayConfig
from adfa.training.memory import keep_freed_memory
from benchmarks.bench_adversarial import _night_step
from benchmarks.bench_train import _batch, _ours
from benchmarks.peak import gflop_of, share_text
from vpr_night.studies.profiles import profile as study_profile

REFERENCE = study_profile("reference")


def _day(poses: str, h: int, w: int, b: int):
    config = TrainDayConfig(height=h, width=w, batch_size=b, poses=poses)
    step, batch = _ours(config)[1], _batch(b, h, w)
    return lambda: step(batch)


def _cyclegan(h: int, w: int, b: int):
    from benchmarks.step_times import _cyclegan_step

    return _cyclegan_step(REFERENCE.cyclegan.ngf, b, (h, w))


def _netvlad(h: int, w: int, b: int):
    from baselines.vpr.netvlad import NetVLADModel
    from baselines.vpr.netvlad_train import Conv5NetVLAD
    from baselines.vpr.triplets import triplet_update
    from baselines.vpr.vgg import FIRST_CONV5

    cfg = REFERENCE.netvlad
    model = NetVLADModel(cfg.num_clusters, num_pcs=None)
    with torch.inference_mode():   # the cache holds conv4 maps in fp16, as the trainer's does
        maps = model.encoder[:FIRST_CONV5](torch.rand(b * (2 + cfg.n_neg), 3, h, w)).half()
    net = Conv5NetVLAD(model)
    optimiser = torch.optim.SGD(net.parameters(), lr=cfg.lr, momentum=cfg.momentum, weight_decay=cfg.weight_decay)
    rows = np.arange(len(maps)).reshape(b, -1)
    chunk = [(q, p, negs) for q, p, *negs in rows.tolist()]
    return lambda: triplet_update(net, optimiser, maps, chunk, cfg.margin, "cpu")


def _supervised(task, config):
    from baselines.vpr.supervised import SupervisedTrainer

    trainer = SupervisedTrainer(task, config, Path("unused"), "held-out", "cpu")
    trainer.build()
    trainer.begin(0, True)
    return lambda: trainer.step(0)


def _obj_c5(h: int, w: int, b: int):
    from baselines.vpr.obj_c5_train import OBJECT_CLASSES, Crops, object_task

    size, config = REFERENCE.obj_c5.data.crop_size, dataclasses.replace(REFERENCE.obj_c5.train, batch_size=b)
    rng = np.random.default_rng(0)
    crops = Crops(rng.integers(0, 256, (4 * b, size, size, 3), np.uint8), np.arange(4 * b) % len(OBJECT_CLASSES))
    return _supervised(object_task(crops, crops, config), config)


def _sem_c5(h: int, w: int, b: int):
    from baselines.vpr.sem_c5_train import NUM_CLASSES, LabelledFrames, segmentation_task

    seg, config = REFERENCE.sem_c5.data, dataclasses.replace(REFERENCE.sem_c5.train, batch_size=b)
    rng = np.random.default_rng(0)
    frames = LabelledFrames(rng.integers(0, 256, (2 * b, h, w, 3), np.uint8),
                            rng.integers(0, NUM_CLASSES, (2 * b, h, w), np.uint8))
    return _supervised(segmentation_task(frames, frames, seg, config), config)


# each step's builder (height, width, batch), its batch in the reference profile and what it sees
_CROP = REFERENCE.obj_c5.data.crop_size
STEPS = {"known": (lambda h, w, b: _day("vo", h, w, b), REFERENCE.day.batch_size, "64x128"),
         "posenet": (lambda h, w, b: _day("posenet", h, w, b), REFERENCE.day.batch_size, "64x128"),
         "night": (_night_step, REFERENCE.night.batch_size, "64x128"),
         "cyclegan": (_cyclegan, REFERENCE.cyclegan.batch_size, "64x128"),
         "netvlad": (_netvlad, REFERENCE.netvlad.batch_size, "conv4 maps of 64x128 frames"),
         "obj-c5": (_obj_c5, REFERENCE.obj_c5.train.batch_size, f"{_CROP}x{_CROP} crops"),
         "sem-c5": (_sem_c5, REFERENCE.sem_c5.train.batch_size, "64x128")}


def table(step, steps: int, top: int) -> tuple[str, float]:
    """The `top` operators by self CPU time over `steps` profiled calls of `step` (after one warm-up), and the
    wall seconds per call of those calls."""
    step()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        start = time.perf_counter()
        for _ in range(steps):
            step()
        seconds = (time.perf_counter() - start) / steps
    return prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=top, max_name_column_width=48), seconds


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.profile_steps")
    parser.add_argument("--steps", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--top", type=int, default=15)
    parser.add_argument("--batch-size", type=int, help="every step's batch (default: each one's reference batch)")
    parser.add_argument("--peak-side", type=int, default=SIDE, help="the peak's matrix side (default %(default)s)")
    parser.add_argument("--steps-of", default=",".join(STEPS), help=f"which steps ({', '.join(STEPS)})")
    args = parser.parse_args([] if argv is None else argv)
    unknown = sorted(set(args.steps_of.split(",")) - set(STEPS))
    if unknown:
        parser.error(f"--steps-of: no step {', '.join(unknown)} (the steps: {', '.join(STEPS)})")
    with torch_threads(args.threads):   # restored after: main() also runs in-process (tests)
        torch.manual_seed(0)
        keep_freed_memory()  # as the trainers do
        print(f"`python -m benchmarks.profile_steps {' '.join(argv or [])}`: {cpu_name()},"
              f" {os.cpu_count()} cores, {args.threads} threads, torch {torch.__version__}, load average "
              f"{os.getloadavg()[0]:.1f}\n")
        peak = peak_gflops(side=args.peak_side)
        print(f"fp32 peak {peak:.1f} GFLOP/s at {args.threads} threads ({args.peak_side}^2 matrix products, this "
              "run)\n")
        for name in args.steps_of.split(","):
            build, batch, inputs = STEPS[name]
            batch = args.batch_size or batch
            step = build(64, 128, batch)
            print(f"### {name} ({inputs}, batch {batch}, {args.steps} steps)\n")
            text, seconds = table(step, args.steps, args.top)
            work = gflop_of(step)
            print("```\n" + text + "```\n")
            print(f"{work:.1f} GFLOP per step (convolutions and matrix products), {seconds:.3f} s per step while "
                  f"profiled: {work / seconds:.1f} GFLOP/s, {share_text(work / seconds, peak)} of the peak\n")


if __name__ == "__main__":
    main(sys.argv[1:])
