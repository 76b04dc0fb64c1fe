import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.errors import InvalidInputError
from uavhitch.network.projection import UtmProjection, parse_crs, utm_for


def haversine(lon1, lat1, lon2, lat2):
    r = 6371008.8
    p1, p2 = math.radians(lat1), math.radians(lat2)
    h = (
        math.sin((p2 - p1) / 2) ** 2
        + math.cos(p1) * math.cos(p2) * math.sin(math.radians(lon2 - lon1) / 2) ** 2
    )
    return 2 * r * math.asin(math.sqrt(h))


def test_central_meridian_and_false_origin():
    proj = UtmProjection(zone=19, south=True)
    x, y = proj.forward([-69.0, -69.0], [0.0, -30.0])
    assert x[0] == pytest.approx(500000.0, abs=1e-6)
    assert y[0] == pytest.approx(10000000.0, abs=1e-6)
    # on the central meridian, northing = k0 * meridian arc; the arc to 30 S is 3,320,113.4 m
    assert 10000000.0 - y[1] == pytest.approx(0.9996 * 3320113.398, abs=0.5)


def test_zone_from_points_and_epsg():
    proj = utm_for([-71.35, -71.15], [-30.05, -29.85])
    assert (proj.zone, proj.south, proj.epsg) == (19, True, "EPSG:32719")
    assert utm_for([2.29], [48.86]).epsg == "EPSG:32631"
    with pytest.raises(InvalidInputError):
        utm_for([], [])
    with pytest.raises(InvalidInputError, match="zone"):
        UtmProjection(zone=0, south=False)


@settings(max_examples=60, deadline=None)
@given(
    lon=st.floats(-72.5, -65.5),  # the zone and half a degree beyond
    lat=st.floats(-60.0, 60.0),
)
def test_inverse_round_trip(lon, lat):
    proj = UtmProjection(zone=19, south=lat < 0)
    x, y = proj.forward([lon], [lat])
    back_lon, back_lat = proj.inverse(x, y)
    assert back_lon[0] == pytest.approx(lon, abs=1e-7)
    assert back_lat[0] == pytest.approx(lat, abs=1e-7)


def test_local_distances_match_great_circle_times_scale():
    proj = UtmProjection(zone=19, south=True)
    rng = np.random.default_rng(1)
    lon = -71.25 + rng.uniform(-0.1, 0.1, 50)
    lat = -29.95 + rng.uniform(-0.1, 0.1, 50)
    x, y = proj.forward(lon, lat)
    for i in range(49):
        planar = math.hypot(x[i + 1] - x[i], y[i + 1] - y[i])
        sphere = haversine(lon[i], lat[i], lon[i + 1], lat[i + 1])
        # UTM scale 0.9996..1.0004 about 225 km off the meridian; sphere vs ellipsoid <0.5 %
        assert planar / sphere == pytest.approx(1.0, rel=5e-3)


@pytest.mark.parametrize(
    ("crs", "zone", "south"),
    [
        ("EPSG:32719", 19, True),
        ("epsg:32631", 31, False),
        ("+proj=utm +zone=19 +south +ellps=WGS84 +datum=WGS84 +units=m +no_defs", 19, True),
    ],
)
def test_parse_crs(crs, zone, south):
    proj = parse_crs(crs)
    assert proj is not None
    assert (proj.zone, proj.south) == (zone, south)


@pytest.mark.parametrize("crs", ["EPSG:4326", None, 32719, "EPSG:3857"])
def test_parse_crs_unknown(crs):
    assert parse_crs(crs) is None
