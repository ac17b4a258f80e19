"""Split files: one image timestamp (unix microseconds) per line, the format of the RNW and ADFA lists."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from adfa.core.errors import UserError
from adfa.core.fileio import read_text, write_text
from adfa.data.integers import int64_problem, is_digits


def read_split(path: str | Path) -> np.ndarray:
    """The timestamps (int64) of a split file; blank lines are ignored, anything else that is not a single
    non-negative integer, or a repeated timestamp, is an error naming the line."""
    path = Path(path)
    text = read_text(path, "split file not found")
    stamps: list[int] = []
    seen: dict[int, int] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        token = line.strip()
        if not token:
            continue
        if not is_digits(token):
            raise UserError(f"{path}: line {number}: expected one timestamp in microseconds, got {token!r}")
        stamp = int(token)
        problem = int64_problem(stamp, "timestamp")
        if problem:
            raise UserError(f"{path}: line {number}: {problem}")
        if stamp in seen:
            raise UserError(f"{path}: line {number}: timestamp {stamp} repeats line {seen[stamp]}")
        seen[stamp] = number
        stamps.append(stamp)
    if not stamps:
        raise UserError(f"{path}: split file holds no timestamps")
    return np.array(stamps, dtype=np.int64)


def write_split(path: str | Path, stamps) -> None:
    """Write timestamps one per line, atomically."""
    write_text(path, "".join(f"{int(s)}\n" for s in stamps))
