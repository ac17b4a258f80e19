"""WGS84 <-> UTM by the Krueger series of the transverse Mercator projection, and the UTM zone of a position.

Third-order series (as in Karney 2011, eqs. 11-18 to n^3): sub-millimetre within a zone, ample for GPS.
Southern-hemisphere northings carry the false northing of 10,000 km (`northern=False`).
"""

from __future__ import annotations

import math

import numpy as np

_A_AXIS = 6378137.0
_F = 1 / 298.257223563
_N = _F / (2 - _F)
_A = _A_AXIS / (1 + _N) * (1 + _N**2 / 4 + _N**4 / 64)
_K0 = 0.9996
_E0 = 500000.0
_FALSE_NORTHING_SOUTH = 10_000_000.0
LATITUDE_BANDS = "CDEFGHJKLMNPQRSTUVWX"  # 8 degrees each from 80 S; X spans 72-84 N
_ALPHA = (_N / 2 - 2 * _N**2 / 3 + 5 * _N**3 / 16, 13 * _N**2 / 48 - 3 * _N**3 / 5, 61 * _N**3 / 240)
_BETA = (_N / 2 - 2 * _N**2 / 3 + 37 * _N**3 / 96, _N**2 / 48 + _N**3 / 15, 17 * _N**3 / 480)
_DELTA = (2 * _N - 2 * _N**2 / 3 - 2 * _N**3, 7 * _N**2 / 3 - 8 * _N**3 / 5, 56 * _N**3 / 15)


def central_meridian(zone: int) -> float:
    return math.radians(6 * zone - 183)


def latlon_to_utm(lat_deg, lon_deg, zone: int, northern: bool = True):
    """Degrees -> (northing, easting) metres in the given zone."""
    phi = np.radians(np.asarray(lat_deg, np.float64))
    lam = np.radians(np.asarray(lon_deg, np.float64)) - central_meridian(zone)
    c = 2 * math.sqrt(_N) / (1 + _N)
    t = np.sinh(np.arctanh(np.sin(phi)) - c * np.arctanh(c * np.sin(phi)))
    xi_p = np.arctan2(t, np.cos(lam))
    eta_p = np.arctanh(np.sin(lam) / np.sqrt(1 + t**2))
    xi, eta = xi_p.copy(), eta_p.copy()
    for j, a in enumerate(_ALPHA, start=1):
        xi = xi + a * np.sin(2 * j * xi_p) * np.cosh(2 * j * eta_p)
        eta = eta + a * np.cos(2 * j * xi_p) * np.sinh(2 * j * eta_p)
    return _K0 * _A * xi + (0.0 if northern else _FALSE_NORTHING_SOUTH), _E0 + _K0 * _A * eta


def utm_to_latlon(northing, easting, zone: int, northern: bool = True):
    """(northing, easting) metres in the zone -> (latitude, longitude) degrees."""
    xi = (np.asarray(northing, np.float64) - (0.0 if northern else _FALSE_NORTHING_SOUTH)) / (_K0 * _A)
    eta = (np.asarray(easting, np.float64) - _E0) / (_K0 * _A)
    xi_p, eta_p = xi.copy(), eta.copy()
    for j, b in enumerate(_BETA, start=1):
        xi_p = xi_p - b * np.sin(2 * j * xi) * np.cosh(2 * j * eta)
        eta_p = eta_p - b * np.cos(2 * j * xi) * np.sinh(2 * j * eta)
    chi = np.arcsin(np.sin(xi_p) / np.cosh(eta_p))
    phi = chi.copy()
    for j, d in enumerate(_DELTA, start=1):
        phi = phi + d * np.sin(2 * j * chi)
    lam = central_meridian(zone) + np.arctan2(np.sinh(eta_p), np.cos(xi_p))
    return np.degrees(phi), np.degrees(lam)


def utm_zone(lat_deg: float, lon_deg: float) -> tuple[int, str]:
    """(zone number 1-60, latitude band letter) of a position, with the Norway and Svalbard exceptions."""
    if not -80.0 <= lat_deg <= 84.0:
        raise ValueError(f"latitude {lat_deg} lies outside UTM's 80 S to 84 N")
    lon = (lon_deg + 180.0) % 360.0 - 180.0
    zone = int((lon + 180.0) // 6.0) + 1
    if 56.0 <= lat_deg < 64.0 and 3.0 <= lon < 12.0:
        zone = 32
    elif lat_deg >= 72.0 and 0.0 <= lon < 42.0:
        zone = 31 + 2 * int((lon + 3.0) // 12.0)  # 31, 33, 35, 37 over 0-9, 9-21, 21-33, 33-42 E
    band = LATITUDE_BANDS[min(int((lat_deg + 80.0) // 8.0), len(LATITUDE_BANDS) - 1)]
    return zone, band


def parse_zone(text: object, where: str) -> tuple[int, str]:
    """A UTM zone as written in a file ("30U", either case) -> (30, "U"): a zone number 1-60 and a latitude band
    letter C-X other than I and O; anything else is a UserError naming `where` (the file, image or flag)."""
    from adfa.core.errors import UserError

    label = str(text).strip().upper()
    number, band = label[:-1], label[-1:]
    if not (number.isdigit() and 1 <= int(number) <= 60 and band and band in LATITUDE_BANDS):
        raise UserError(f"{where}: UTM zone {str(text)!r} is not a zone number 1-60 followed by a latitude band "
                        "letter C-X other than I and O (e.g. 30U)")
    return int(number), band


def zone_label(text: object, where: str) -> str:
    """The canonical label ("30U") of a UTM zone, checked by `parse_zone`."""
    number, band = parse_zone(text, where)
    return f"{number}{band}"


def convert_zone(positions, source: str, target: str) -> np.ndarray:
    """(N, 2) northing, easting in UTM zone `source` ("31U") -> the same places in zone `target`, through WGS84
    (the hemisphere follows each zone's band letter)."""
    (n_from, b_from), (n_to, b_to) = parse_zone(source, "zone"), parse_zone(target, "zone")
    positions = np.asarray(positions, np.float64)
    lat, lon = utm_to_latlon(positions[:, 0], positions[:, 1], n_from, northern=b_from >= "N")
    northing, easting = latlon_to_utm(lat, lon, n_to, northern=b_to >= "N")
    return np.stack([northing, easting], axis=1)
