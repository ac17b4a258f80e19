"""Bad-input policy of the readers: raise a UserError naming file and line, or skip and record it.

The commands that read traverses share three flags (`add_frame_flags`): --skip-bad, --resize-odd-frames
(frames of another size than the traverse's are an error otherwise) and --camera-models (default
`$VPR_NIGHT_CAMERA_MODELS`), and end with `skip_summary`.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections import Counter
from pathlib import Path
from typing import Any

from adfa.core.errors import UserError


class Problems:
    """Collects (timestamp, reason) pairs when `skip_bad`, else raises on the first one, suggesting
    --skip-bad only when `skip_bad` is False (None: the command has no such flag).

    A reason always names the file and, where there is one, the line; the timestamp is -1 when the line
    held none that could be read. `why` is the short kind of problem the summary counts.
    """

    def __init__(self, skip_bad: bool | None):
        self.skip_bad = skip_bad
        self.items: list[tuple[int, str]] = []
        self.counts: Counter[str] = Counter()

    def report(self, timestamp: int, reason: str, why: str = "unreadable line") -> None:
        if self.skip_bad is None:
            raise UserError(reason)
        if not self.skip_bad:
            raise UserError(f"{reason} (pass --skip-bad to skip such frames)")
        self.items.append((int(timestamp), reason))
        self.counts[why] += 1


def add_frame_flags(parser: argparse.ArgumentParser) -> None:
    """--skip-bad, --resize-odd-frames and --camera-models, for a command that reads traverses."""
    parser.add_argument("--skip-bad", action="store_true",
                        help="leave out bad frames (missing, truncated or undecodable images, frames of another "
                             "size, frames outside the GPS coverage, unreadable lines) and say which; undecodable "
                             "images are found by decoding every image on opening")
    parser.add_argument("--resize-odd-frames", action="store_true",
                        help="resize frames of another size than the traverse's to its size (an error otherwise)")
    parser.add_argument("--camera-models", type=Path, metavar="DIR",
                        help="RobotCar SDK camera models folder, to take intrinsics from and undistort with "
                             "(default: $VPR_NIGHT_CAMERA_MODELS; without either, images are used as stored)")


@dataclasses.dataclass(frozen=True)
class FrameOptions:
    """How a command reads its traverses (`add_frame_flags`' flags); `keywords()` are `Traverse`'s."""

    skip_bad: bool = False
    resize_odd_frames: bool = False
    camera_models: Path | None = None

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> FrameOptions:
        return cls(args.skip_bad, args.resize_odd_frames, args.camera_models)

    def keywords(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def frame_options(args: argparse.Namespace) -> dict[str, Any]:
    """The `Traverse` keywords of `add_frame_flags`' flags."""
    return FrameOptions.from_args(args).keywords()


def skip_summary(problems: list[Problems]) -> str:
    """One line: how many frames or lines were skipped, by kind (e.g. "skipped 3 frames: 2 undecodable PNG,
    1 of another size")."""
    counts = sum((p.counts for p in problems), Counter())
    if not counts:
        return "skipped no frames"
    total = sum(counts.values())
    return (f"skipped {total} frame{'s' * (total != 1)}: "
            + ", ".join(f"{n} {why}" for why, n in counts.most_common()))
