"""Run folders: the one protocol of every trainer (train-day, train-night, train-cyclegan, NetVLAD and the
supervised baselines), which the training loop (adfa.training.loop) alone writes, and what every reader of a
run relies on.

Layout of a run folder:
    run.json            {"kind", "inputs", "config", "preprocessing", "seed", "profile", "code_version", "created"};
                        the paths of "inputs" relative to the folder or under $VPR_NIGHT_DATA (adfa.core.paths)
    log.jsonl           one JSON object per logged step, each with its "step" (appended, flushed)
    checkpoints/step-<n>.pt   written atomically; the newest `keep` are kept

The loop calls, in this order:
    run.start(kind, inputs, config, seed, resume, preprocessing=..., profile=...)
    seed_everything(seed)                  # then builds its networks
    state, step = run.resume()             # the newest checkpoint, or (None, 0); log.jsonl cut back to `step`
    ... run.log({"step": k, ...}) ... run.save(k, state, keep)
Without `resume` a folder that holds a run is refused; with it the run continues from its newest checkpoint
(or from the start when it has none), and a finished run is left as it is. Records logged after the checkpoint
belong to steps that run again, so `resume` removes them: the log holds each step once. Readers take
`info()` (run.json in this schema, whatever version wrote it: `upgrade_info`) and `require_checkpoint()` (the
checkpoint that validation selected, where the run's log names one: `selected_step`; else the newest).
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import time
from pathlib import Path
from typing import Any

from adfa import __version__
from adfa.core.config import config_to_dict
from adfa.core.errors import UserError
from adfa.core.fileio import load_checkpoint, read_json, save_checkpoint, write_json, write_text
from adfa.core.locks import acquire
from adfa.core.paths import expand, portable_record
from adfa.core.run_kinds import MONODEPTH2


def code_version() -> str:
    """The package version plus the git commit (and '-dirty') where the code is a git checkout."""
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=here, capture_output=True,
                                text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        commit = ""
    return f"{__version__}+{commit}" if commit else __version__


def seed_everything(seed: int) -> None:
    import numpy as np
    import torch

    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


# The parts of run.json that define a run: a resumed run must match them.
DEFINING = ("inputs", "config", "preprocessing", "seed")
# Keys of an earlier version's run.json "config" that name what the run read (now under "inputs").
_LEGACY_INPUTS = ("day_model", "day", "night", "frames", "validation", "vgg_weights", "source", "traverses",
                  "val_traverse")


def upgrade_info(info: dict[str, Any]) -> dict[str, Any]:
    """run.json in this version's schema. Earlier versions kept everything in "config": a day-depth or
    monodepth2 run its settings, a night-encoder, CycleGAN or supervised run its inputs and `input_size` beside
    the settings under "train", NetVLAD its inputs and `size` beside the settings; the seed sat in the settings
    too, and no crop was recorded (none was applied after training)."""
    if "inputs" in info:
        return info
    old = dict(info["config"])
    inputs = {k: old.pop(k) for k in _LEGACY_INPUTS if k in old}
    size = old.pop("input_size", None) or old.pop("size", None)
    described = old.pop("preprocessing", {})  # monodepth2: test_simple.py's steps, in words
    config = {**old.pop("train", {}), **old}
    config.pop("seed", None)
    if size is None and "height" in config:
        size = [config["height"], config["width"]]
    preprocessing = {"crop": None, "size": size, "resize": described.get("resize", "area"),
                     "normalisation": "monodepth2"}
    return {**info, "inputs": inputs, "config": config, "preprocessing": preprocessing}


def _as_json(value: Any) -> Any:
    """`value` as run.json reads it back (dataclasses as dicts: `config_to_dict`; tuples as lists), so a resumed
    run compares equal."""
    return json.loads(json.dumps(value, default=config_to_dict))


def _portable_config(config: Any, base: Path) -> Any:
    """A run's settings with their absolute paths (train-day's --pretrained file) in `portable` form, as
    run.json records them; a config that is not a dict as it is."""
    return portable_record(config, base) if isinstance(config, dict) else config


def _changed(part: str, old: Any, new: Any) -> list[str]:
    """What differs between two values of one of the DEFINING parts: their keys, or the part itself."""
    if isinstance(old, dict) and isinstance(new, dict):
        return sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
    return [] if old == new else [part]


class RunDir:
    """A run folder of one `kind` ("day-depth", "night-encoder", "cyclegan", ...)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    @property
    def info_path(self) -> Path:
        return self.path / "run.json"

    @property
    def log_path(self) -> Path:
        return self.path / "log.jsonl"

    @property
    def checkpoint_dir(self) -> Path:
        return self.path / "checkpoints"

    def start(self, kind: str, inputs: dict[str, Any], config: Any, seed: int, resume: bool | None, *,
              preprocessing: dict[str, Any] | None, profile: str) -> None:
        """Start a run, or with `resume` check that the folder holds the same kind, inputs, config (a dataclass
        or a dict), preprocessing and seed (`resume` None: the command has no --resume; a run is never continued).
        The folder is locked until the process ends (`adfa.core.locks`: one writer per run); a run.json whose run
        never logged a step nor wrote a checkpoint (it failed to start) is replaced."""
        acquire(self.path)
        record = _as_json({"kind": kind, "inputs": portable_record(_as_json(inputs), self.path),
                           "config": _portable_config(_as_json(config), self.path),
                           "preprocessing": preprocessing, "seed": seed})
        if self.info_path.exists() and not self.started():
            print(f"{self.path}: replacing the run.json of a run that never started")
            self.info_path.unlink()
        if not self.info_path.exists():
            write_json(self.info_path, {**record, "profile": profile, "code_version": code_version(),
                                        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
            return
        info = self.info()
        info = {**info, "inputs": portable_record(info["inputs"], self.path),  # earlier versions: absolute
                "config": _portable_config(info.get("config"), self.path)}
        if resume is None:
            raise UserError(f"{self.path}: already holds a run; choose another --out")
        if not resume:
            raise UserError(f"{self.path}: already holds a run; pass --resume to continue it or choose another --out")
        if "inputs" not in read_json(self.info_path):
            raise UserError(f"{self.info_path}: written by an earlier version (no \"inputs\"); the run loads for "
                            "prediction and evaluation but cannot be resumed: train into another --out")
        if info["kind"] != kind:
            raise UserError(f"{self.path}: holds a {info['kind']!r} run, not {kind!r}")
        for part in DEFINING:
            changed = _changed(part, info[part], record[part])
            if changed:
                raise UserError(f"{self.path}: --resume with another {part} (changed: {', '.join(changed)})")

    def resume(self, map_location: str | Any = "cpu") -> tuple[dict[str, Any] | None, int]:
        """(state, step) of the newest checkpoint, or (None, 0) without one; log.jsonl keeps only the records up
        to that step (the steps after it run again)."""
        latest = self.latest_checkpoint()
        state, step = (None, 0) if latest is None else self.load(latest, map_location)
        if self.log_path.exists():
            kept = [r for r in self.read_log() if latest is not None and r.get("step", 0) <= step]
            write_text(self.log_path, "".join(f"{json.dumps(r)}\n" for r in kept))
        return state, step

    def save(self, step: int, state: dict[str, Any], keep: int, meta: dict[str, Any] | None = None) -> Path:
        """Write checkpoints/step-N.pt atomically (state: names -> state_dicts, tensors, numbers), then remove all
        but the newest `keep` and the selected step's (`selected_step`; a kill in between keeps more)."""
        path = self.checkpoint_path(step)
        save_checkpoint(path, self.info()["kind"], state, {"step": step, **(meta or {})})
        selected = self.selected_step()
        spared = None if selected is None else self.checkpoint_path(selected)
        for old in sorted(self.checkpoint_dir.glob("step-*.pt"))[:-keep]:
            if old != spared:
                old.unlink()
        return path

    def load(self, path: Path, map_location: str | Any = "cpu") -> tuple[dict[str, Any], int]:
        """(state, step) of one of the run's checkpoints."""
        state, meta = load_checkpoint(path, self.info()["kind"], map_location=str(map_location))
        return state, int(meta["step"])

    def require_checkpoint(self) -> Path:
        """The checkpoint readers load: the selected one where the run selected one by validation
        (`selected_step`), else the newest; a UserError when the run has none yet."""
        selected = self.selected_step()
        if selected is not None and self.checkpoint_path(selected).exists():
            return self.checkpoint_path(selected)
        latest = self.latest_checkpoint()
        if latest is None:
            kind = self.info()["kind"]
            how = ("import it again" if kind == MONODEPTH2 else
                   "train it, or continue it with its training command's --resume")
            raise UserError(f"{self.path}: the {kind} run has no checkpoint yet ({how})")
        return latest

    def require_kind(self, flag: str, kinds: dict[str, str]) -> dict[str, Any]:
        """run.json's content when the run is of one of `kinds` (kind -> the command that makes such runs),
        else a UserError saying what `flag` got and what it needs."""
        info = self.info()
        if info.get("kind") not in kinds:
            needs = " or ".join(f"a {kind!r} run ({command})" for kind, command in kinds.items())
            raise UserError(f"{flag} {self.path}: holds a {info.get('kind')!r} run; {needs} is needed")
        return info

    def started(self) -> bool:
        """Whether the run logged a step or wrote a checkpoint."""
        return bool(self.read_log()) or self.latest_checkpoint() is not None

    def info(self) -> dict[str, Any]:
        """run.json's content in this version's schema (`upgrade_info`), checked to hold the run's kind and
        config."""
        if not self.info_path.exists():
            raise UserError(f"{self.path}: not a run folder (no run.json)")
        info = read_json(self.info_path)
        if not (isinstance(info, dict) and isinstance(info.get("kind"), str) and isinstance(info.get("config"), dict)):
            raise UserError(f"{self.info_path}: not a run record (a JSON object with the run's \"kind\" and "
                            "\"config\")")
        return upgrade_info(info)

    def log(self, record: dict[str, Any]) -> None:
        """Append `record` as one line, on a line of its own after a line that was cut short."""
        with open(self.log_path, "a+b") as f:
            start = b""
            if f.tell():  # opened at the end
                f.seek(-1, os.SEEK_END)
                start = b"" if f.read(1) == b"\n" else b"\n"
            f.write(start + json.dumps(record).encode() + b"\n")
            f.flush()

    def read_log(self) -> list[dict[str, Any]]:
        """Logged records; a line cut short (by a full disk or a crash; a resumed run logs on after it) is
        skipped."""
        if not self.log_path.exists():
            return []
        records = []
        for line in self.log_path.read_text().splitlines():
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                continue
        return records

    def records(self, key: str) -> list[dict[str, Any]]:
        """The logged records holding `key`, in the order logged."""
        return [r for r in self.read_log() if key in r]

    def selected_step(self) -> int | None:
        """The step that validation selected (the newest record's `selected_step`), or None: no selection."""
        chosen = self.records("selected_step")
        return int(chosen[-1]["selected_step"]) if chosen else None

    def crop(self) -> str | None:
        """The crop preset the run's model sees (run.json's `preprocessing.crop`); None: whole frames."""
        return (self.info()["preprocessing"] or {}).get("crop")

    def day_model(self) -> Path:
        """The day-depth run a night-encoder or CycleGAN run was trained from (`inputs.day_model`); a relative
        path is relative to this folder (as in shipped weights, `weights/reference/adfa` -> `../md2-day`; read by
        `adfa.core.paths.expand`)."""
        day = self.info()["inputs"].get("day_model")
        if not day:
            raise UserError(f"{self.info_path}: names no day model (inputs.day_model)")
        return expand(day, self.path)

    def samples_seen(self) -> int | None:
        """The training samples behind the weights readers load: the most any log record counts (`samples`), else
        that checkpoint's step times the config's batch_size (exported weights keep no log); None where neither
        says."""
        counts = [int(r["samples"]) for r in self.records("samples")]
        if counts:
            return max(counts)
        batch = self.info()["config"].get("batch_size")
        if batch is None or self.latest_checkpoint() is None:
            return None
        return int(self.require_checkpoint().stem.removeprefix("step-")) * int(batch)

    def provenance(self) -> str:
        """What the run's weights are, for tables and legends: "trained here on <traverses> for N samples" (the
        traverses by name), or for an imported Monodepth2 run "Monodepth2 file <name>"."""
        info = self.info()
        inputs = info["inputs"]
        if info["kind"] == MONODEPTH2:
            return f"Monodepth2 file {Path(str(inputs.get('source', 'unknown'))).name}"
        names = [Path(str(v)).name for key in ("traverses", "frames", "day", "night")
                 for v in (inputs.get(key) if isinstance(inputs.get(key), list) else [inputs.get(key)]) if v]
        samples = self.samples_seen()
        return (f"trained here on {' + '.join(dict.fromkeys(names)) or 'unrecorded traverses'}"
                + ("" if samples is None else f" for {samples:,} samples"))

    def checkpoint_path(self, step: int) -> Path:
        return self.checkpoint_dir / f"step-{step:08d}.pt"

    def latest_checkpoint(self) -> Path | None:
        found = sorted(self.checkpoint_dir.glob("step-*.pt"))
        return found[-1] if found else None


def weights_source(path: str | Path, published: str | None = None) -> str:
    """What a weights file or run folder holds: its run's `provenance()` where it is a run folder of this toolkit's
    trainers or a file in one (beside run.json or in its checkpoints/), else `published` (default "file NAME")."""
    path = Path(path)
    folder = path if path.is_dir() else path.parent.parent if path.parent.name == "checkpoints" else path.parent
    if (folder / "run.json").is_file():
        return RunDir(folder).provenance()
    return published or f"file {path.name}"
