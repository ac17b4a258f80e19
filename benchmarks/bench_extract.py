"""Descriptor extraction throughput of the place-recognition methods, against the machine's peak and a peer.

Each method runs through its registry extractor (`vpr_night.methods` -> `vpr_night.extractors`): the real
`features()` and `BaseExtractor.__call__` (inference mode, flatten, L2 normalisation), on random images in
[0, 1] with random weights; nothing is downloaded. obj-c5 and sem-c5 are built by their own constructors
(random init without a weights file); ours-c5, md2-c5 (ResNet18 from adfa.nets) and nv, nv-c5 (VGG16 +
NetVLAD 64 + WPCA 4096 from baselines.vpr.netvlad) would load trained run folders or weight files, so their
networks are built here at random init and given to the extractors' constructors. Image decoding and resizing
(`Frames.batches`) are not timed.

The toolkit's path runs twice, in fp32 and in bf16 (autocast of the networks where the CPU has native bf16;
adfa.core.precision), each against the measured matrix-product peak of its precision. Peer: the same networks run
the plain way, as hloc and Patch-NetVLAD extract (eval mode, NCHW fp32 eager under `torch.no_grad()`,
flatten, L2); the toolkit's fp32 path differs from it only in `torch.inference_mode()` and NetVLAD's WPCA as
a matrix product (its bf16 path also feeds channels-last images).

    python -m benchmarks.bench_extract [--size 256 512] [--batch-size 8] [--batches 10] [--methods nv,obj-c5]
    python -m benchmarks.bench_extract --quick      # smoke run: 2 batches, ours-c5 and nv

Batches are timed in turns (every method, each variant, then again) so that load from other processes
hits all alike. FLOPs (convolutions and matrix products) are counted by torch's FlopCounterMode. While
another multi-threaded process runs, 2 threads can be tens of times slower than 1 (OpenMP threads waiting
for a descheduled peer): check the load average in the output.
"""

from __future__ import annotations

import argparse
import copy
import datetime
import os
import statistics
import sys
import time
from functools import partial

import torch
import torch.nn.functional as F

from adfa.core.cli import add_size_flag
from adfa.core.host import cpu_name
from adfa.core.threads import torch_threads
from benchmarks.peak import describe, gflop_of, peaks, share_text
from vpr_night.extractors import BaseExtractor, Context, get_extractor
from vpr_night.methods import DEFAULT_METHODS, method_conf

VARIANTS = ("fp32", "bf16", "peer")
DOMAIN = "night"    # query images: F_n for ours-c5; every method costs the same for either domain
NETWORKS = {"encoder_c5": "ResNet18 layer4", "netvlad": "VGG16 conv5_3", "resnet_c5": "ResNet{depth} layer4"}


def _extractor(method: str, size: tuple[int, int]) -> BaseExtractor:
    """The registry's extractor of `method` with random weights."""
    conf, ctx = method_conf(method), Context(size=size)
    cls = get_extractor(conf["extractor"])
    if conf["extractor"] == "encoder_c5":
        from adfa.nets.resnet import ResNetEncoder

        return cls(conf, ctx, encoders={which: ResNetEncoder(18).eval() for which in {conf["day"], conf["night"]}})
    if conf["extractor"] == "netvlad":
        from baselines.vpr.netvlad import NUM_PCS, NetVLADModel

        return cls(conf, ctx, model=NetVLADModel(num_pcs=NUM_PCS if conf["output"] == "wpca" else None).eval())
    return cls(conf, ctx)


def _network(conf: dict) -> str:
    name = NETWORKS[conf["extractor"]].format(**conf)
    return name + " + NetVLAD 64 + WPCA" if conf.get("output") == "wpca" else name


def _variants(extractor: BaseExtractor) -> dict:
    """{"fp32": the toolkit's path in fp32, "bf16": the same under bf16 autocast, "peer": the plain way}."""
    def precision(name):
        twin = copy.copy(extractor)
        twin.conf = {**extractor.conf, "precision": name}
        return lambda images: twin(images, DOMAIN)

    def peer(images):
        with torch.no_grad():
            return F.normalize(extractor.features(images, DOMAIN).flatten(1), dim=1)

    return {"fp32": precision("fp32"), "bf16": precision("bf16"), "peer": peer}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_extract", description=__doc__.splitlines()[0])
    add_size_flag(parser, "image size", default=(64, 128))
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--batches", type=int, help="timed batches per method and variant (default 10, --quick 2)")
    parser.add_argument("--methods", help=f"comma-separated (default {','.join(DEFAULT_METHODS)}; --quick ours-c5,nv)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--quick", action="store_true", help="smoke run: fewer batches and methods")
    args = parser.parse_args([] if argv is None else argv)  # the benchmarks runner calls main() with defaults
    with torch_threads(args.threads):   # restored after: main() also runs in-process (tests, the runner)
        _report(args, argv)


def _report(args, argv: list[str] | None) -> None:
    batches = args.batches or (2 if args.quick else 10)
    methods = (args.methods or ("ours-c5,nv" if args.quick else ",".join(DEFAULT_METHODS))).split(",")
    torch.manual_seed(0)
    size = tuple(args.size)
    images = torch.rand(args.batch_size, 3, *size, generator=torch.Generator().manual_seed(0))

    runs, gflop, dims = {}, {}, {}
    for method in methods:
        runs[method] = _variants(_extractor(method, size))
        dims[method] = runs[method]["fp32"](images).shape[1]  # warm-up
        for variant in VARIANTS[1:]:
            runs[method][variant](images)
        gflop[method] = gflop_of(partial(runs[method]["fp32"], images)) / len(images)
    wall = {(m, v): [] for m in methods for v in VARIANTS}
    load_before = os.getloadavg()[0]
    for i in range(batches):
        for method in methods:
            for variant in VARIANTS if i % 2 == 0 else VARIANTS[::-1]:
                start = time.perf_counter()
                runs[method][variant](images)
                wall[method, variant].append(time.perf_counter() - start)
    load_after = os.getloadavg()[0]
    peak = peaks()

    h, w, b = *size, args.batch_size
    cmd = "python -m benchmarks.bench_extract " + " ".join(argv or [])
    print(f"## Descriptor extraction throughput, fp32 and bf16 ({h}x{w}, batch {b}, random weights)\n")
    print(f"`{cmd.strip()}` on {datetime.date.today()}, {cpu_name()}, "
          f"{os.cpu_count()} cores, {args.threads} threads, torch {torch.__version__}; {batches} timed batches "
          f"per method and variant after one warm-up, in turns; load average {load_before:.1f} -> {load_after:.1f} "
          f"(other processes share the cores when it is above ~0). {describe(peak)}. Each share of peak is "
          "against its own precision's peak; peer: the same network, NCHW fp32 eager under no_grad.\n")
    print("| method | network | descriptor dim | GFLOP/img | fp32 img/s median | fp32 share of peak | "
          "bf16 img/s median | bf16 img/s fastest | bf16 share of peak | bf16 vs fp32 (median) | "
          "peer img/s median | fp32 vs peer (median) |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for method in methods:
        median = {v: statistics.median(wall[method, v]) for v in VARIANTS}
        g = gflop[method]
        share = {v: share_text(b / median[v] * g, peak[v]) for v in ("fp32", "bf16")}
        print(f"| {method} | {_network(method_conf(method))} | {dims[method]:,} | {g:.2f} | "
              f"{b / median['fp32']:.1f} | {share['fp32']} | {b / median['bf16']:.1f} | "
              f"{b / min(wall[method, 'bf16']):.1f} | {share['bf16']} | {median['fp32'] / median['bf16']:.2f}x | "
              f"{b / median['peer']:.1f} | {median['peer'] / median['fp32']:.2f}x |")
    print()


if __name__ == "__main__":
    main(sys.argv[1:])
