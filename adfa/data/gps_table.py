"""A plain image folder with a GPS table: `image,latitude,longitude` (+ `timestamp`), one row per image.

`image` names a file of the folder; latitude and longitude are WGS84 degrees; `timestamp`, where given, is an
integer (microseconds, as RobotCar's) that orders the frames and names them in every output; without it the
frames keep the table's order and are numbered by row from 0. Positions are UTM in the zone of the first
image, so that distances between any two of them are planar.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import numpy as np

from adfa.core.errors import UserError
from adfa.data.csv_table import open_csv
from adfa.data.image_files import list_images
from adfa.data.integers import int64_problem, is_digits
from adfa.geometry.utm import latlon_to_utm, utm_zone

REQUIRED = ("image", "latitude", "longitude")
OPTIONAL = ("timestamp",)


@dataclasses.dataclass(frozen=True)
class GeoImages:
    """N images of a folder with their GPS positions, in frame order."""

    folder: Path
    table: Path
    paths: list[Path]
    timestamps: np.ndarray  # int64: the table's, else the row numbers
    latitude: np.ndarray
    longitude: np.ndarray
    has_timestamps: bool

    def __len__(self) -> int:
        return len(self.paths)

    @property
    def zone(self) -> tuple[int, str]:
        """The UTM zone (number, band letter) of the first image: every position is projected into it."""
        return utm_zone(float(self.latitude[0]), float(self.longitude[0]))

    def positions(self) -> np.ndarray:
        """(N, 2) UTM northing, easting in metres."""
        number, band = self.zone
        northing, easting = latlon_to_utm(self.latitude, self.longitude, number, northern=band >= "N")
        return np.stack([northing, easting], axis=1)


def _number(value: str, name: str, where: str, low: float, high: float) -> float:
    try:
        number = float(value)
    except ValueError:
        raise UserError(f"{where}: {name} is not a number: {value!r}") from None
    if not (math.isfinite(number) and low <= number <= high):
        raise UserError(f"{where}: {name} {value} lies outside the WGS84 range {low:g} to {high:g} degrees")
    return number


def read_gps_table(images_dir: str | Path, table_path: str | Path) -> GeoImages:
    """The images of `images_dir` with the positions of `table_path`; every image needs exactly one row and every
    row an image, else a UserError naming the file, the line and the problem."""
    folder, table_path = Path(images_dir), Path(table_path)
    with open_csv(table_path, "GPS table not found") as handle:
        reader = csv.DictReader(handle)
        header = [h.strip() for h in reader.fieldnames or []]
        missing = [c for c in REQUIRED if c not in header]
        if missing:
            raise UserError(f"{table_path}: line 1: no {', '.join(missing)} column (expected columns "
                            f"{','.join(REQUIRED)} and optionally {','.join(OPTIONAL)}; got {','.join(header)!r})")
        reader.fieldnames = header
        rows = [(number, row) for number, row in enumerate(reader, start=2)
                if any(isinstance(v, str) and v.strip() for v in row.values())]
    if not rows:
        raise UserError(f"{table_path}: no data rows")
    has_timestamps = "timestamp" in header
    seen: dict[str, int] = {}
    names, lat, lon, stamps = [], [], [], []
    for number, row in rows:
        where = f"{table_path}: line {number}"
        name = (row["image"] or "").strip()
        if name in seen:
            raise UserError(f"{where}: image {name!r} is listed again (first on line {seen[name]})")
        seen[name] = number
        if not (folder / name).is_file():
            raise UserError(f"{where}: image {name!r} not found in {folder}")
        names.append(name)
        lat.append(_number(row["latitude"] or "", "latitude", where, -90.0, 90.0))
        lon.append(_number(row["longitude"] or "", "longitude", where, -180.0, 180.0))
        if has_timestamps:
            value = (row["timestamp"] or "").strip()
            if not is_digits(value):
                raise UserError(f"{where}: timestamp is not a non-negative integer: {value!r}")
            problem = int64_problem(int(value), "timestamp")
            if problem:
                raise UserError(f"{where}: {problem}")
            stamps.append(int(value))
    unlisted = [p.name for p in list_images(folder) if p.name not in seen]
    if unlisted:
        raise UserError(f"{table_path}: {len(unlisted)} image(s) of {folder} have no row, first {unlisted[0]!r}")
    if not -80.0 <= lat[0] <= 84.0:
        raise UserError(f"{table_path}: line {rows[0][0]}: latitude {lat[0]} lies outside UTM's 80 S to 84 N")
    timestamps = np.array(stamps if has_timestamps else range(len(names)), dtype=np.int64)
    order = np.argsort(timestamps, kind="stable")
    repeated = timestamps[order][1:][np.diff(timestamps[order]) == 0]
    if len(repeated):
        raise UserError(f"{table_path}: timestamp {repeated[0]} is given to more than one image")
    return GeoImages(folder, table_path, [folder / names[i] for i in order], timestamps[order],
                     np.array(lat)[order], np.array(lon)[order], has_timestamps)
