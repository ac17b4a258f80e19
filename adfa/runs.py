"""Run folders: the resolved config, code version and seed, a JSONL log and atomic checkpoints.

Layout of a run folder:
    run.json            {"kind", "config", "profile", "seed", "code_version", "created"}
    log.jsonl           one JSON object per logged step (appended, flushed)
    checkpoints/step-<n>.pt   written atomically; the newest one is what `--resume` continues from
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
from adfa.cli_tools import UserError
from adfa.fileio import read_json, write_json
from adfa.locks import acquire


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

    def create(self, kind: str, config: dict[str, Any], profile: str, seed: int, resume: bool) -> None:
        """Start a run, or with `resume` check that the folder holds the same kind and config. The folder is
        locked until the process ends (`adfa.locks`: one writer per run); a run.json whose run never logged
        a step nor wrote a checkpoint (it failed to start) is replaced."""
        acquire(self.path)
        if self.info_path.exists() and not self.started():
            print(f"{self.path}: replacing the run.json of a run that never started")
            self.info_path.unlink()
        if self.info_path.exists():
            info = self.info()
            if not resume:
                raise UserError(f"{self.path}: already holds a run; pass --resume to continue it or choose "
                                "another --out")
            if info["kind"] != kind:
                raise UserError(f"{self.path}: holds a {info['kind']!r} run, not {kind!r}")
            if info["config"] != config:
                changed = sorted(k for k in set(info["config"]) | set(config)
                                 if info["config"].get(k) != config.get(k))
                raise UserError(f"{self.path}: --resume with another config (changed: {', '.join(changed)})")
            return
        write_json(self.info_path, {"kind": kind, "config": config, "profile": profile, "seed": seed,
                                    "code_version": code_version(),
                                    "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")})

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
        """run.json's content, checked to hold the run's kind and config."""
        if not self.info_path.exists():
            raise UserError(f"{self.path}: not a run folder (no run.json)")
        info = read_json(self.info_path)
        if not (isinstance(info, dict) and isinstance(info.get("kind"), str) and isinstance(info.get("config"), dict)):
            raise UserError(f"{self.info_path}: not a run record (a JSON object with the run's \"kind\" and "
                            "\"config\")")
        return info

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

    def day_model(self) -> Path:
        """The day-depth run a night-encoder or CycleGAN run was trained from (`config.day_model`); a relative
        path is relative to this folder (as in shipped weights, `weights/reference/adfa` -> `../md2-day`)."""
        day = self.info()["config"].get("day_model")
        if not day:
            raise UserError(f"{self.info_path}: names no day model (config.day_model)")
        return Path(day) if Path(day).is_absolute() else self.path / day

    def checkpoint_path(self, step: int) -> Path:
        return self.checkpoint_dir / f"step-{step:08d}.pt"

    def latest_checkpoint(self) -> Path | None:
        found = sorted(self.checkpoint_dir.glob("step-*.pt"))
        return found[-1] if found else None
