"""The field's VPR-dataset folders (Pitts30k, Tokyo 24/7, SVOX, Nordland, SF-XL), read and written.

A dataset folder holds `database/` (references) and `queries/`, each with JPEG images anywhere below it,
named `@UTM_east@UTM_north@UTM_zone_number@UTM_zone_letter@latitude@longitude@pano_id@tile_num@heading@pitch@
roll@height@timestamp@note@.jpg` (fields may be empty; the two UTM coordinates may not), or anything under
`--no-labels` (no positions: retrieval without recall). The frames are in the order of VPR-methods-evaluation's
image list, so that descriptor rows match that tool's: `<role>_images_paths.txt` beside the folder where there is
one (one path a line, relative to `<role>/`, as that tool's `read_images_paths` joins them), else the sorted
paths of a recursive glob for `*.jpg`. Timestamps come from the `timestamp` field where every image has a
distinct integer one (as `export-vpr-folder` writes), else they are the row numbers.
"""

from __future__ import annotations

import glob
import math
from pathlib import Path

import numpy as np

from adfa.core.errors import UserError
from adfa.data.integers import int64_problem, is_digits
from adfa.geometry.utm import zone_label
from vpr_night.frames import Frames, files_digest

FIELDS = ("utm_east", "utm_north", "utm_zone_number", "utm_zone_letter", "latitude", "longitude", "pano_id",
          "tile_num", "heading", "pitch", "roll", "height", "timestamp", "note")
ROLES = ("database", "queries")
LIST_SUFFIX = "_images_paths.txt"   # VPR-methods-evaluation's `<folder>_images_paths.txt`


def format_name(fields: dict[str, object]) -> str:
    """The file name of an image with these `FIELDS` (the others left empty)."""
    unknown = set(fields) - set(FIELDS)
    if unknown:
        raise ValueError(f"unknown VPR name fields {sorted(unknown)}")
    values = [str(fields.get(name, "")) for name in FIELDS]
    if any("@" in v or "/" in v for v in values):
        raise ValueError(f"VPR name fields may not hold '@' or '/': {values}")
    return "@" + "@".join(values) + "@.jpg"


def parse_name(path: Path, where: str = "") -> dict[str, str]:
    """The named fields of an image's file name; a UserError names the file (after `where`, the list line that
    names it) when the UTM position is unreadable."""
    parts = path.name.split("@")
    fields = dict(zip(FIELDS, parts[1:], strict=False))
    try:
        east, north = float(fields["utm_east"]), float(fields["utm_north"])
    except (KeyError, ValueError):
        raise UserError(f"{where}{path}: not a VPR-dataset image name (expected @UTM_east@UTM_north@...@.jpg); "
                        "--no-labels reads folders without positions") from None
    if not (math.isfinite(east) and math.isfinite(north)):
        raise UserError(f"{where}{path}: UTM position {east}, {north} is not finite")
    stamp = fields.get("timestamp", "")
    problem = int64_problem(int(stamp), "timestamp") if is_digits(stamp) else None
    if problem:
        raise UserError(f"{where}{path}: {problem}")
    return fields


def image_list(folder: Path) -> tuple[list[Path], list[str]]:
    """(the images of `folder` in VPR-methods-evaluation's order, where each comes from: "" for a globbed one,
    "LIST: line N: " for one its image list names)."""
    if not folder.is_dir():
        raise UserError(f"{folder}: VPR-dataset folder not found")
    listing = folder.with_name(folder.name + LIST_SUFFIX)
    if listing.is_file():
        return listed_images(folder, listing)
    paths = [Path(p) for p in sorted(glob.glob(f"{folder}/**/*.jpg", recursive=True))]
    if not paths:
        raise UserError(f"{folder}: holds no .jpg images")
    return paths, [""] * len(paths)


def listed_images(folder: Path, listing: Path) -> tuple[list[Path], list[str]]:
    """The images `listing` names, one path a line relative to `folder`, in its order, each with the list line
    that names it; an empty list, an empty line or a path outside `folder` is refused naming the line."""
    from adfa.core.fileio import read_text

    paths, where = [], []
    for n, line in enumerate(read_text(listing).splitlines(), start=1):
        name = Path(line.strip())
        if not line.strip() or name.is_absolute() or ".." in name.parts:
            problem = "an empty line" if not line.strip() else f"{line.strip()!r} is not a path inside {folder}"
            raise UserError(f"{listing}: line {n}: {problem} (one image path a line, relative to {folder})")
        paths.append(folder / name)
        where.append(f"{listing}: line {n}: ")
    if not paths:
        raise UserError(f"{listing}: lists no images (delete it to read every .jpg below {folder})")
    return paths, where


def _timestamps(fields: list[dict[str, str]]) -> np.ndarray:
    stamps = [f.get("timestamp", "") for f in fields]
    if all(is_digits(s) for s in stamps) and len({int(s) for s in stamps}) == len(stamps):
        return np.array([int(s) for s in stamps], dtype=np.int64)
    return np.arange(len(stamps), dtype=np.int64)


def _zone(folder: Path, paths: list[Path], fields: list[dict[str, str]]) -> str | None:
    """The one UTM zone ("30U") the names give, strictly parsed (a number without a letter is refused), None
    where they give none."""
    first: dict[str, Path] = {}
    for path, f in zip(paths, fields, strict=True):
        zone = f.get("utm_zone_number", "").strip() + f.get("utm_zone_letter", "").strip()
        if zone:
            first.setdefault(zone_label(zone, str(path)), path)
    if len(first) > 1:
        examples = ", ".join(f"{zone}: {path.name}" for zone, path in first.items())
        raise UserError(f"{folder}: images in several UTM zones ({examples}); planar distances need one zone")
    return next(iter(first), None)


def vpr_folder_frames(root: str | Path, role: str, first_n: int | None = None, skip_bad: bool = False,
                      labels: bool = True) -> Frames:
    """Frames of `root/<role>` (role "database" or "queries"), every image (the first `first_n`) in the
    image-list order; a missing, truncated, corrupt or absurdly large image is an error naming it (and the list
    line naming it), or left out and recorded in `problems` when `skip_bad`. Without `labels` the names are not
    read: no positions, no zone, the row numbers as timestamps."""
    from adfa.data.bad_input import Problems
    from adfa.data.image_files import read_image, usable_images

    if role not in ROLES:
        raise ValueError(f"role must be one of {ROLES}, got {role!r}")
    folder = Path(root) / role
    paths, where = image_list(folder)
    fields = [parse_name(p, w) if labels else {} for p, w in zip(paths, where, strict=True)]
    problems = Problems(skip_bad)
    keep = usable_images(paths, problems, first_n, where)
    if not keep:
        raise UserError(f"{folder}: no usable images ({len(paths)} skipped)")
    paths, fields = [paths[i] for i in keep], [fields[i] for i in keep]
    positions = np.array([[float(f["utm_north"]), float(f["utm_east"])] for f in fields]) if labels else None

    def load(i: int, size: tuple[int, int] | None, crop: str | None = None) -> np.ndarray:
        return read_image(paths[i], size, crop=crop)[0]

    return Frames(f"{Path(root).name}-{role}", str(folder), _timestamps(fields), positions, load,
                  lambda: files_digest(paths), zone=_zone(folder, paths, fields) if labels else None,
                  images=[str(p.relative_to(folder)) for p in paths], problems=problems)


def export_vpr_folder(frames: Frames, root: str | Path, role: str, quality: int = 95) -> Path:
    """Write `frames` as `root/<role>/` of a VPR dataset (JPEG at the stored size, `quality` 1-100); returns
    the folder. A folder already holding other images is refused, so that no stale image is read back; the
    images are written into a hidden sibling first (`_write_images`), so a failed export leaves none."""
    from adfa.geometry.utm import parse_zone, utm_to_latlon

    if role not in ROLES:
        raise UserError(f"--as {role!r}: choose one of {', '.join(ROLES)}")
    if not frames.zone:
        raise UserError(f"{frames.source}: no UTM zone known for these positions")
    number, letter = parse_zone(frames.zone, frames.source)
    lat, lon = utm_to_latlon(frames.positions[:, 0], frames.positions[:, 1], number, northern=letter >= "N")
    names = [format_name({"utm_east": f"{e:.2f}", "utm_north": f"{n:.2f}", "utm_zone_number": number,
                          "utm_zone_letter": letter, "latitude": f"{la:.7f}", "longitude": f"{lo:.7f}",
                          "timestamp": int(t)})
             for (n, e), la, lo, t in zip(frames.positions, lat, lon, frames.timestamps, strict=True)]
    folder = Path(root) / role
    others = sorted({Path(p).name for p in glob.glob(f"{folder}/**/*.jpg", recursive=True)} - set(names))
    if others:
        raise UserError(f"{folder}: already holds {len(others)} other image(s), first {others[0]}; choose another "
                        "--out or empty it")
    _write_images(frames, folder, names, quality)
    return folder


def _write_images(frames: Frames, folder: Path, names: list[str], quality: int) -> None:
    """Encode frame i as JPEG `names[i]` into a new hidden sibling of `folder` (a killed export's one removed
    first), then move them into `folder` (the sibling renamed, where there is no `folder` yet). A failed write
    (a full disk: its message gives the OS's reason) removes the sibling and leaves `folder` as it was."""
    import os
    import shutil

    import cv2
    from tqdm import tqdm

    from adfa.core.fileio import TEMP_MARK, write_failed

    for stale in folder.parent.glob(f".{folder.name}{TEMP_MARK}*"):
        shutil.rmtree(stale, ignore_errors=True)
    staging, target = folder.with_name(f".{folder.name}{TEMP_MARK}{os.getpid()}"), folder
    try:
        staging.mkdir(parents=True)
        for i, name in enumerate(tqdm(names, desc=f"export {frames.name}", unit="img")):
            target = folder / name
            ok, jpeg = cv2.imencode(".jpg", frames.load(i, None)[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
            if not ok:
                raise UserError(f"{folder / name}: could not be encoded as JPEG")
            (staging / name).write_bytes(jpeg.tobytes())
        target = folder
        if folder.exists():
            for name in names:
                os.replace(staging / name, folder / name)
        else:
            os.rename(staging, folder)
    except OSError as err:
        raise write_failed(target, err) from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
