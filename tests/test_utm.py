"""WGS84 <-> UTM against published reference points, and the zone of a position."""

import numpy as np
import pytest

from adfa.geometry.utm import latlon_to_utm, utm_to_latlon, utm_zone

# GeographicLib's GeoConvert documentation: `echo 33.3 44.4 | GeoConvert -u` -> 38n 444140.54 3684706.36 (cm).
GEOCONVERT = ((33.3, 44.4), (38, "S", 444140.54, 3684706.36))
# The utm package's known values (Turbo87/utm test suite), published to the metre.
KNOWN = [
    ((50.77535, 6.08389), (32, "U", 294409, 5628898)),     # Aachen
    ((40.71435, -74.00597), (18, "T", 583960, 4507523)),   # New York
    ((-41.28646, 174.77624), (60, "G", 313784, 5427057)),  # Wellington
    ((-33.92487, 18.42406), (34, "H", 261878, 6243186)),   # Cape Town
    ((-32.89018, -68.84405), (19, "H", 514586, 6360877)),  # Mendoza
    ((64.83778, -147.71639), (6, "W", 466013, 7190568)),   # Fairbanks
    ((56.79680, -5.00601), (30, "V", 377486, 6296562)),    # Ben Nevis
]


@pytest.mark.parametrize(("latlon", "utm", "tolerance"), [(*GEOCONVERT, 0.005)] + [(*k, 0.5) for k in KNOWN])
def test_published_reference_points(latlon, utm, tolerance):
    (lat, lon), (zone, band, east, north) = latlon, utm
    assert utm_zone(lat, lon) == (zone, band)
    northern = band >= "N"
    n, e = latlon_to_utm(lat, lon, zone, northern)
    assert abs(e - east) <= tolerance and abs(n - north) <= tolerance
    back = utm_to_latlon(n, e, zone, northern)
    np.testing.assert_allclose(back, (lat, lon), atol=1e-8)


def test_zone_exceptions_and_range():
    assert utm_zone(60.0, 5.0) == (32, "V")     # south-west Norway
    assert utm_zone(78.0, 15.0) == (33, "X")    # Svalbard
    assert utm_zone(51.75, -1.26) == (30, "U")  # Oxford, the RobotCar traverses
    assert utm_zone(0.0, 180.0) == (1, "N")
    with pytest.raises(ValueError, match="outside UTM"):
        utm_zone(85.0, 0.0)


@pytest.mark.parametrize("text", ["3", "30", "0U", "61U", "30I", "30O", "30Z", "U30", "30UU", "", "x"])
def test_zone_labels_are_parsed_strictly(text):
    from adfa.core.errors import UserError
    from adfa.geometry.utm import parse_zone

    with pytest.raises(UserError, match=r"ins\.csv: UTM zone .* not a zone number 1-60 followed by a latitude band"):
        parse_zone(text, "ins.csv")


def test_zone_labels_and_conversion_between_zones():
    from adfa.geometry.utm import convert_zone, parse_zone, zone_label

    assert parse_zone(" 30u", "f") == (30, "U") and zone_label("060C", "f") == "60C"
    lat, lon = np.array([48.0, 48.001]), np.array([5.9999, 6.0001])   # either side of the 31/32 boundary
    in31 = np.stack(latlon_to_utm(lat, lon, 31), axis=1)
    in32 = np.stack(latlon_to_utm(lat, lon, 32), axis=1)
    np.testing.assert_allclose(convert_zone(in32, "32U", "31U"), in31, atol=1e-3)
    south = np.stack(latlon_to_utm(-0.001, 3.0, 31, northern=False), axis=0)[None]
    np.testing.assert_allclose(convert_zone(south, "31M", "31N"), [[-110.6, 500000.0]], atol=0.1)
