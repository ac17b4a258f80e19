"""`<sensor>.timestamps` files: one line "<unix_us> <chunk>" per frame, strictly increasing, both int64 >= 0."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from adfa.core.errors import UserError
from adfa.core.fileio import read_text, write_text
from adfa.data.bad_input import Problems
from adfa.data.integers import int64_problem


def read_timestamps(path: Path, problems: Problems) -> tuple[np.ndarray, np.ndarray]:
    """(timestamps int64, chunks int64) of a timestamps file; bad lines go to `problems`."""
    text = read_text(path, "timestamps file not found")
    stamps: list[int] = []
    chunks: list[int] = []
    for number, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        try:
            stamp = int(fields[0])
            chunk = int(fields[1]) if len(fields) > 1 else 0
        except ValueError:
            problems.report(-1, f"{path}: line {number}: expected '<timestamp_us> <chunk>', got {line.strip()!r}")
            continue
        problem = int64_problem(stamp, "timestamp") or int64_problem(chunk, "chunk")
        if problem:
            problems.report(-1, f"{path}: line {number}: {problem}")
            continue
        if len(fields) > 2:
            problems.report(stamp, f"{path}: line {number}: expected '<timestamp_us> <chunk>', got {line.strip()!r}")
            continue
        if stamps and stamp <= stamps[-1]:
            kind = "duplicated" if stamp == stamps[-1] else "unsorted"
            problems.report(stamp, f"{path}: line {number}: {kind} timestamp {stamp} (previous {stamps[-1]})")
            continue
        stamps.append(stamp)
        chunks.append(chunk)
    if not stamps:
        raise UserError(f"{path}: no timestamps")
    return np.array(stamps, dtype=np.int64), np.array(chunks, dtype=np.int64)


def write_timestamps(path: Path, stamps, chunks) -> None:
    """Write a timestamps file atomically."""
    write_text(path, "".join(f"{int(s)} {int(c)}\n" for s, c in zip(stamps, chunks, strict=True)))
