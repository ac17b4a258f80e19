"""`adfa adabn`: Table 1's "Monodepth2 (Day) + AdaBN", the adaptation that costs nothing.

AdaBN (Li, Wang, Shi, Liu and Hou, "Revisiting Batch Normalization For Practical Domain Adaptation", ICLR
workshop 2017): a network's BatchNorm statistics are those of its training domain; re-estimated on target-domain
images, with every weight kept, they normalise the target's features as the source's were. Here F_d's BatchNorm
layers get their running mean and variance reset and momentum None (PyTorch's cumulative average over the
batches), then the night images go through F_d in train mode without gradients; the convolutions, BatchNorm's
affine weight and bias, G_d and the pose networks stay the day run's, bit for bit.

The result is a day-depth run folder (written atomically, beside its target, then renamed into place): the day
run's run.json with an `adabn` record (day model, its checkpoint, traverse, frames, batch size, code version)
and one checkpoint of the day run's step holding its networks in their stored precision. Every reader of a day
model (`load_predictor`, `adfa eval-depth --model`, `adfa compare --adabn`) loads it unchanged.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from adfa.core.errors import UserError
from adfa.core.fileio import atomic_folder, load_checkpoint, read_json, save_checkpoint, write_json
from adfa.core.locks import locked, out_entries
from adfa.core.paths import expand, portable_record
from adfa.core.run_kinds import DAY_DEPTH
from adfa.core.runs import RunDir, code_version

ADABN = "adabn"  # run.json's record of the re-estimation: its presence marks an AdaBN run


def reestimate_batchnorm(encoder: nn.Module, batches: Iterable[torch.Tensor]) -> int:
    """Replace the running mean and variance of every BatchNorm2d of `encoder` by their cumulative average over
    `batches` ((B, 3, H, W) in [0, 1]), forwarded in train mode without gradients; the parameters are untouched,
    and the layers' momentum and the encoder's mode are restored. Returns the number of batches."""
    norms = [m for m in encoder.modules() if isinstance(m, nn.BatchNorm2d)]
    momenta, mode = [m.momentum for m in norms], encoder.training
    for m in norms:
        m.reset_running_stats()
        m.momentum = None
    encoder.train()
    count = 0
    try:
        with torch.no_grad():
            for batch in batches:
                encoder(batch)
                count += 1
    finally:
        for m, momentum in zip(norms, momenta, strict=True):
            m.momentum = momentum
        encoder.train(mode)
    return count


def _batches(predictor: Any, traverse: Any, indices: np.ndarray, batch_size: int) -> Iterator[torch.Tensor]:
    """The frames `indices` of `traverse` as the predictor's model sees them (its crop, size and resize filter),
    in batches on its device, with a progress bar."""
    from tqdm import tqdm

    from adfa.inference.predict import images_to_batch, input_crop, input_resize

    size, crop, resize = tuple(predictor.input_size), input_crop(predictor), input_resize(predictor)
    with tqdm(total=len(indices), desc="adabn", unit="frame") as bar:
        for start in range(0, len(indices), batch_size):
            chunk = indices[start:start + batch_size]
            images = [traverse.load_image(int(i), size=size, crop=crop, resize=resize) for i in chunk]
            yield images_to_batch(images).to(predictor.device)
            bar.update(len(chunk))


def _check_replaceable(out: Path, overwrite: bool) -> None:
    """`out` is new or empty, or (with `overwrite`) an AdaBN run: nothing else is ever replaced."""
    entries = out_entries(out)
    if not entries:
        return
    record = read_json(out / "run.json") if (out / "run.json").is_file() else None
    if not (isinstance(record, dict) and ADABN in record):
        raise UserError(f"--out {out}: not empty and not an AdaBN run (holds {entries[0]}); choose another --out")
    if not overwrite:
        raise UserError(f"--out {out}: already holds an AdaBN run (of {expand(record[ADABN]['day_model'], out)}); pass "
                        "--overwrite to replace it")


def adapt_batchnorm(day_model: str | Path, traverse: Any, out: str | Path, *, frames: int | None = None,
                    batch_size: int = 8, device: str = "cpu", overwrite: bool = False,
                    wait: bool = False) -> dict[str, Any]:
    """Write into `out` the day-depth run `day_model` with F_d's BatchNorm statistics re-estimated on `traverse`
    (an `adfa.data.Traverse`: its `frames` frames spread evenly, all by default); returns the `adabn` record."""
    from adfa.data.frame_sampling import spread_indices
    from adfa.inference.predictor import load_predictor
    from adfa.inference.weights import NETWORKS, check_apart

    day, out = RunDir(day_model), Path(out)
    info = day.require_kind("--day-model", {DAY_DEPTH: "adfa train-day"})
    check_apart(day.path, out, "--day-model")
    checkpoint = day.require_checkpoint()
    state, meta = load_checkpoint(checkpoint, DAY_DEPTH)
    indices = spread_indices(len(traverse), frames) if frames else np.arange(len(traverse))
    if not len(indices):
        raise UserError(f"{traverse.path}: no frames to re-estimate the BatchNorm statistics on")
    with locked(out, folder=False, wait=wait):
        _check_replaceable(out, overwrite)
        predictor = load_predictor(day.path, device)
        reestimate_batchnorm(predictor.encoder, _batches(predictor, traverse, indices, batch_size))
        stored = state["day_encoder"]
        networks = {n: state[n] for n in NETWORKS[DAY_DEPTH] if n in state}
        networks["day_encoder"] = {k: v.detach().cpu().to(stored[k].dtype)
                                   for k, v in predictor.encoder.state_dict().items()}
        record = portable_record({"day_model": str(day.path.absolute()), "checkpoint": checkpoint.name,
                                  "traverse": str(Path(traverse.path).absolute()), "frames": len(indices),
                                  "batch_size": batch_size, "code_version": code_version()}, out)
        with atomic_folder(out) as staging:
            staged = RunDir(staging)
            write_json(staged.info_path, {**info, ADABN: record})
            save_checkpoint(staged.checkpoint_path(int(meta["step"])), DAY_DEPTH, networks,
                            {k: v for k, v in meta.items() if k in ("step", "config", "total_steps")})
            load_predictor(staging)  # the folder loads as a day model before it takes `out`'s place
    return record
