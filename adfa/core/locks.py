"""Ownership of outputs: one writer per output folder or file, through an exclusive `fcntl.flock`.

A folder's lock is `<folder>/.lock`, a file's `.<name>.lock` beside it; the lock file names the holder's pid
and command. The kernel drops the lock when its holder exits, however it exits, so a killed writer never
blocks the next one. Having taken the lock, a writer sweeps the atomic-write temporaries a killed predecessor
left (`adfa.core.fileio.sweep_temporaries`): no other process may be writing them. Locks are re-entrant within a
process and held until released or the process exits.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from adfa.core.errors import UserError, os_error_text
from adfa.core.fileio import sweep_temporaries

LOCK_NAME = ".lock"
WAIT_HELP = "wait for another process writing the same output to finish, instead of stopping"
_HELD: dict[Path, int] = {}


def out_entries(out: Path) -> list[str]:
    """The names in an output folder `out` other than its lock, sorted ([] when it does not exist yet); UserError
    when `out` is a file or a link, which no command writes into."""
    if not out.exists():
        return []
    if not out.is_dir() or out.is_symlink():
        raise UserError(f"--out {out}: exists and is not a folder")
    return sorted(p.name for p in out.iterdir() if p.name != LOCK_NAME)


def add_wait_flag(parser) -> None:
    parser.add_argument("--wait", action="store_true", help=WAIT_HELP)


def lock_path(output: str | os.PathLike, folder: bool = True) -> Path:
    """The absolute path of the lock file of `output`."""
    output = Path(output)
    path = output / LOCK_NAME if folder else output.with_name(f".{output.name}.lock")
    try:
        return path.resolve()
    except RuntimeError:  # pathlib's word for a symlink loop
        raise UserError(f"{output}: a symbolic link that leads back to itself (a loop)") from None


def acquire(output: str | os.PathLike, folder: bool = True, wait: bool | None = None) -> Path:
    """Take the lock of `output` (a folder, or with `folder=False` a file) and sweep its temporaries; a
    UserError names the output and the holder when another process has it (unless `wait`; it suggests --wait
    only when `wait` is False: None means the command has no such flag)."""
    path = lock_path(output, folder)
    if path in _HELD:
        return path
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as err:
        raise UserError(f"{output}: cannot be written as an output {'folder' if folder else 'file'} "
                        f"({os_error_text(err)})") from None
    try:
        _lock(fd, Path(output), wait)
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} ({' '.join(sys.argv) or 'python'})\n".encode(), 0)
    except BaseException:
        os.close(fd)
        raise
    _HELD[path] = fd
    sweep_temporaries(path.parent, "*" if folder else Path(output).name)
    return path


def _lock(fd: int, output: Path, wait: bool | None) -> None:
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return
    except BlockingIOError:
        holder = os.pread(fd, 4096, 0).decode(errors="replace").strip() or "pid unknown"
    if not wait:
        flag = "" if wait is None else " (or pass --wait)"
        raise UserError(f"{output}: in use by another process, {holder}; wait for it to finish{flag}, or choose "
                        "another output") from None
    print(f"{output}: waiting for {holder}", file=sys.stderr)
    started = time.monotonic()
    fcntl.flock(fd, fcntl.LOCK_EX)
    print(f"{output}: free after {time.monotonic() - started:.0f} s", file=sys.stderr)


def release(path: Path) -> None:
    fd = _HELD.pop(path, None)
    if fd is not None:
        os.close(fd)


@contextlib.contextmanager
def locked(output: str | os.PathLike, folder: bool = True, wait: bool | None = None) -> Iterator[None]:
    """`acquire` for the duration of a block (a lock this process already held stays held). A folder the lock
    created is removed again when the block fails and leaves it empty: a failed start leaves no trace."""
    path = lock_path(output, folder)
    held, created = path in _HELD, not path.parent.exists()
    acquire(output, folder, wait)
    try:
        yield
    except BaseException:
        if created and not held:
            release(path)
            path.unlink(missing_ok=True)
            with contextlib.suppress(OSError):
                path.parent.rmdir()
        raise
    finally:
        if not held:
            release(path)
