"""Bad-input policy of the readers: raise a UserError naming file and line, or skip and record it."""

from __future__ import annotations

from adfa.cli_tools import UserError


class Problems:
    """Collects (timestamp, reason) pairs when `skip_bad`, else raises on the first one, suggesting
    --skip-bad only when `skip_bad` is False (None: the command has no such flag).

    A reason always names the file and, where there is one, the line; the timestamp is -1 when the line
    held none that could be read.
    """

    def __init__(self, skip_bad: bool | None):
        self.skip_bad = skip_bad
        self.items: list[tuple[int, str]] = []

    def report(self, timestamp: int, reason: str) -> None:
        if self.skip_bad is None:
            raise UserError(reason)
        if not self.skip_bad:
            raise UserError(f"{reason} (pass --skip-bad to skip such frames)")
        self.items.append((int(timestamp), reason))
