"""Integer fields of data files and names (timestamps, chunk numbers): ASCII decimal digits within int64's
range, which is where every reader stores them (numpy int64 arrays)."""

from __future__ import annotations

import re

INT64_MAX = 2**63 - 1
_DIGITS = re.compile(r"[0-9]+")


def is_digits(token: str) -> bool:
    """Whether `token` is ASCII decimal digits only ("12"; not "-1", "1.5", "١٢" or "²", which str.isdigit takes)."""
    return _DIGITS.fullmatch(token) is not None


def int64_problem(number: int, name: str, low: int = 0) -> str | None:
    """What is wrong with `number` as the field `name` (it must lie in `low`..int64's maximum), or None."""
    if low <= number <= INT64_MAX:
        return None
    return f"{name} {number} lies outside {low} to {INT64_MAX} (a 64-bit integer)"
