"""Atomic file writes and safe checkpoints.

Every file is written to a temporary name in the same folder and renamed into place, so a killed
process never leaves a half-written file under the real name; the next writer sweeps such temporaries
(`sweep_temporaries`, under the output's lock). Checkpoints are plain state_dicts
plus JSON metadata and load with `torch.load(weights_only=True)`.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import pickle
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from adfa.core.errors import UserError, os_error_text

TEMP_MARK = ".tmp-"   # atomic_path's temporaries: .<name>.tmp-<random><suffix>
_UMASK = os.umask(0)
os.umask(_UMASK)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside `path`; on success it is renamed to `path`, on error removed.

    `suffix` defaults to the target's own suffix, so writers that infer a format from it still work.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}{TEMP_MARK}",
                                   suffix=path.suffix if suffix is None else suffix, dir=path.parent)
    except OSError as err:
        raise UserError(f"{path}: cannot be written ({os_error_text(err)})") from None
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the file the permissions open() would
        os.replace(tmp, path)
    except OSError as err:
        raise write_failed(path, err) from None
    finally:
        tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_folder(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a new empty folder beside `path`; on success it takes the place of `path` (nothing, or a folder,
    which is removed), on error it is removed: `path` is never half old and half new. One writer at a time:
    hold `path`'s lock (`adfa.core.locks`, `folder=False`, which sweeps the staging folders of a killed writer)."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{path.name}{TEMP_MARK}", dir=path.parent))
    except OSError as err:
        raise UserError(f"{path}: cannot be written ({os_error_text(err)})") from None
    try:
        yield staging
        os.chmod(staging, 0o777 & ~_UMASK)  # mkdtemp makes 0700; give the folder the permissions mkdir would
        if path.is_dir() and not path.is_symlink():
            old = Path(tempfile.mkdtemp(prefix=f".{path.name}{TEMP_MARK}old-", dir=path.parent))
            os.replace(path, old)  # onto the empty folder `old`
            os.replace(staging, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(staging, path)
    except OSError as err:
        raise write_failed(path, err) from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def save_figure(fig, path: str | os.PathLike, dpi: int = 100) -> Path:
    """Write a matplotlib figure as a PNG atomically, close it and return the path."""
    import matplotlib.pyplot as plt

    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)
    return path


def write_failed(path: str | os.PathLike, err: Exception) -> UserError:
    """The UserError of a write of `path` that failed with `err` (an OSError, or the RuntimeError of a library
    that writes by itself): a full disk, a file over the size limit."""
    if isinstance(err, OSError) and err.strerror:
        reason = err.strerror
    else:  # the library's own words, e.g. numpy's "2400 requested and 1218 written"
        reason = f"{(str(err).strip() or type(err).__name__).splitlines()[0]}; is the disk full?"
    return UserError(f"{path}: could not be written ({reason})")


def sweep_temporaries(folder: str | os.PathLike, name: str = "*") -> list[Path]:
    """Remove the temporaries `atomic_path` and `atomic_folder` left under `folder` (of outputs called `name`) when
    their process was killed; only safe while holding the output's lock (`adfa.core.locks`). Returns what it removed."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    pattern = f".{name}{TEMP_MARK}*"
    found = sorted(folder.rglob(pattern) if name == "*" else folder.glob(pattern))
    for path in found:  # files, and the folders `atomic_folder` stages (a folder before what it holds)
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    return found


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | os.PathLike, text: str) -> None:
    write_bytes(path, text.encode())


def write_json(path: str | os.PathLike, obj: Any) -> None:
    write_text(path, json.dumps(obj, indent=2, sort_keys=True) + "\n")


def read_text(path: str | os.PathLike, missing: str = "file not found") -> str:
    """The UTF-8 text of `path`; a UserError naming the file (and line) when it is missing, binary or not UTF-8."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise UserError(f"{path}: {missing}") from None
    except IsADirectoryError:
        raise UserError(f"{path}: a folder, expected a file") from None
    if b"\0" in data:
        line = data.count(b"\n", 0, data.index(b"\0")) + 1
        raise UserError(f"{path}: line {line}: binary content (a NUL byte), expected text")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        raise UserError(f"{path}: line {line}: not UTF-8 text (byte 0x{data[err.start]:02x})") from None


def read_json(path: str | os.PathLike) -> Any:
    path = Path(path)
    try:
        return json.loads(read_text(path))
    except json.JSONDecodeError as err:
        raise UserError(f"{path}: not valid JSON ({err})") from None


def file_sha256(path: str | os.PathLike, chunk: int = 1 << 22) -> str:
    """sha256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def state_digest(state: Any) -> str:
    """sha256 of a state (nested dicts, lists, tensors and plain values): every tensor's dtype, shape and bytes."""
    digest = hashlib.sha256()
    _feed(digest, state)
    return digest.hexdigest()


def _feed(digest, obj: Any) -> None:
    import torch

    if isinstance(obj, torch.Tensor):
        tensor = obj.detach().cpu().contiguous().reshape(-1)
        digest.update(f"tensor {tensor.dtype} {tuple(obj.shape)}:".encode())
        digest.update(tensor.view(torch.uint8).numpy().tobytes())
    elif isinstance(obj, dict):
        digest.update(b"{")
        for key in sorted(obj, key=repr):
            digest.update(f"{key!r}:".encode())
            _feed(digest, obj[key])
        digest.update(b"}")
    elif isinstance(obj, list | tuple):
        digest.update(b"[")
        for item in obj:
            _feed(digest, item)
        digest.update(b"]")
    else:
        digest.update(f"{obj!r};".encode())


def save_checkpoint(path: str | os.PathLike, kind: str, state: dict[str, Any], meta: dict[str, Any]) -> None:
    """Save `state` (name -> state_dict or tensor) with `meta` (JSON-able) under a model `kind` tag and the
    sha256 of both (`state_digest`), which `load_checkpoint` verifies."""
    import torch

    meta_json = json.dumps(meta, sort_keys=True)
    payload = {"kind": kind, "meta_json": meta_json, "state": state, "sha256": state_digest([kind, meta_json, state])}
    try:
        with atomic_path(path) as tmp:
            torch.save(payload, tmp)
    except RuntimeError as err:  # torch's writer failed: a full disk
        raise write_failed(path, err) from None


def read_torch_file(path: Path, missing: str, what: str = "checkpoint", map_location: str = "cpu") -> Any:
    """`torch.load(path, weights_only=True)`, with a UserError `"<path>: <missing>"` when there is no such file
    and `"<path>: not a readable <what>"` when torch cannot read it (weights are never downloaded)."""
    import torch

    if not path.is_file():
        raise UserError(f"{path}: {missing}")
    try:
        return torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError:  # torch's message advises weights_only=False, which would run the file's code
        raise UserError(f"{path}: not a readable {what} (not a file of tensors that loads without running code: "
                        "damaged, of another format, or holding other objects)") from None
    except Exception as err:  # torch raises several types for corrupt or foreign files
        reason = (str(err).strip() or "unreadable").splitlines()[0]
        raise UserError(f"{path}: not a readable {what} ({type(err).__name__}: {reason})") from None


def load_checkpoint(path: str | os.PathLike, kind: str, map_location: str = "cpu") -> tuple[dict, dict]:
    """Load a checkpoint written by `save_checkpoint`; refuse files of another `kind` and damaged ones (whose
    contents disagree with their recorded digest; files of versions that recorded none are trusted) by name."""
    path = Path(path)
    payload = read_torch_file(path, "checkpoint not found", map_location=map_location)
    if not isinstance(payload, dict) or "kind" not in payload:
        raise UserError(f"{path}: not a vpr-night checkpoint (no 'kind' tag)")
    if payload["kind"] != kind:
        raise UserError(f"{path}: checkpoint holds a {payload['kind']!r} model, expected {kind!r}")
    recorded = payload.get("sha256")
    if recorded is not None and state_digest([payload["kind"], payload["meta_json"], payload["state"]]) != recorded:
        raise UserError(f"{path}: damaged checkpoint (its contents disagree with the sha256 recorded when it was "
                        "saved); restore it or resume from an earlier one")
    return payload["state"], json.loads(payload["meta_json"])
