"""The manifest of shipped weights: `write_manifest` records each file's sha256 beside what made it in
`<root>/manifest.json`; `verify_manifest` checks them, and `verify_weights` does so for each loader: a folder a
manifest lists loads only as shipped."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from adfa.core.errors import UserError
from adfa.core.fileio import TEMP_MARK, file_sha256, read_json, write_json
from adfa.core.locks import LOCK_NAME

MANIFEST = "manifest.json"


def _files(folder: Path) -> list[Path]:
    """The files of a weights folder that a manifest lists: all but its locks and a killed writer's temporaries."""
    return [p for p in sorted(folder.rglob("*")) if p.is_file() and p.name != LOCK_NAME and TEMP_MARK not in p.name]


def write_manifest(root: str | os.PathLike, folders: list[str], record: dict[str, Any]) -> Path:
    """`root/manifest.json`: the sha256 and size of every file in the weight folders (`_files`), plus `record`
    (the command, commit, town and metrics that made them)."""
    root = Path(root)
    files = {str(p.relative_to(root)): {"sha256": file_sha256(p), "bytes": p.stat().st_size}
             for name in folders for p in _files(root / name)}
    path = root / MANIFEST
    write_json(path, {**record, "files": files})
    return path


def read_manifest(path: Path) -> dict[str, Any]:
    """A manifest.json, checked to list files with their sha256."""
    manifest = read_json(path)
    files = manifest.get("files") if isinstance(manifest, dict) else None
    if not (isinstance(files, dict) and all(isinstance(e, dict) and isinstance(e.get("sha256"), str)
                                            for e in files.values())):
        raise UserError(f"{path}: not a weights manifest (a JSON object whose \"files\" map names to their sha256)")
    return manifest


def verify_manifest(root: str | os.PathLike, folders: list[str] | None = None) -> dict[str, Any]:
    """The manifest of `root`, after checking that every file it lists in `folders` (default: all it lists)
    exists with its recorded sha256, and that those folders hold no other file (`_files`)."""
    root = Path(root)
    manifest = read_manifest(root / MANIFEST)
    listed = manifest["files"]
    folders = sorted({name.split("/")[0] for name in listed}) if folders is None else folders
    for name, entry in listed.items():
        path = root / name
        if name.split("/")[0] not in folders:
            continue
        if not path.is_file():
            raise UserError(f"{path}: listed in {root / MANIFEST} but missing")
        if file_sha256(path) != entry["sha256"]:
            raise UserError(f"{path}: sha256 differs from {root / MANIFEST} (damaged or replaced)")
    for folder in folders:
        extra = [p for p in _files(root / folder) if str(p.relative_to(root)) not in listed]
        if extra:
            raise UserError(f"{extra[0]}: not listed in {root / MANIFEST} (added after the weights were shipped)")
    return manifest


def covering_manifest(folder: str | os.PathLike) -> tuple[Path, str] | None:
    """(the manifest.json beside the weights folder `folder` that lists its files, the folder's name in it), or
    None where no manifest lists it."""
    folder = Path(folder).resolve()
    path = folder.parent / MANIFEST
    if not path.is_file():
        return None
    if not any(name.split("/")[0] == folder.name for name in read_manifest(path)["files"]):
        return None
    return path, folder.name


def verify_weights(folder: str | os.PathLike) -> None:
    """Every loader's check of a weights folder (`adfa.inference.predictor.load_predictor`): where a manifest
    lists it (`covering_manifest`), each of its files must have the recorded sha256, and it may hold no other
    (one hash of each file per load); a UserError names the first file that differs."""
    covering = covering_manifest(folder)
    if covering is None:
        return
    path, name = covering
    try:
        verify_manifest(path.parent, [name])
    except UserError as err:
        raise UserError(f"{err}; shipped weights load only as shipped: restore them, or load a copy in a "
                        "folder no manifest lists") from None
