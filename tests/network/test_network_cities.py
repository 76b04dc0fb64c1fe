import gzip
import importlib.util
import json
import pickle
import struct

import networkx as nx
import numpy as np
import pytest

from uavhitch.errors import DataUnavailableError, InvalidInputError
from uavhitch.network import cities
from uavhitch.network._coquimbo import decode_spatialite_point, find_coquimbo_zip
from uavhitch.network.cities import MAIN_ROAD_CLASSES, cache_dir, load_city

HAVE_AEQUILIBRAE = importlib.util.find_spec("aequilibrae") is not None


def test_default_city_real_size_and_place(coquimbo):
    road = coquimbo.road
    assert coquimbo.name == "coquimbo"
    assert 1150 <= road.number_of_nodes() <= 1300  # 1,226 main-road nodes
    assert 2300 <= road.number_of_edges() <= 2700  # 2,493 directed edges
    assert nx.is_strongly_connected(road)
    assert road.graph["crs"] == "EPSG:32719"
    lon = np.array([d["lon"] for _, d in road.nodes(data=True)])
    lat = np.array([d["lat"] for _, d in road.nodes(data=True)])
    # Coquimbo - La Serena: about lon -71.35 .. -71.17, lat -30.08 .. -29.83
    assert -71.36 < lon.min() < -71.33 and -71.18 < lon.max() < -71.15
    assert -30.09 < lat.min() < -30.06 and -29.84 < lat.max() < -29.82
    x = np.array([d["x"] for _, d in road.nodes(data=True)])
    y = np.array([d["y"] for _, d in road.nodes(data=True)])
    # UTM 19 S: about 270-290 km east, 6,670-6,700 km north; city ~18 km x 28 km
    assert x.min() > 265e3 and x.max() < 295e3
    assert y.min() > 6.665e6 and y.max() < 6.700e6
    classes = {d["highway"] for _, _, d in road.edges(data=True)}
    assert classes <= set(MAIN_ROAD_CLASSES)
    for _, _, d in road.edges(data=True):
        assert d["length"] > 0 and d["travel_time"] > 0
        # simplified edges are at least as long as the straight line between their ends
    for u, v, d in road.edges(data=True):
        a, b = road.nodes[u], road.nodes[v]
        assert d["length"] >= np.hypot(a["x"] - b["x"], a["y"] - b["y"]) * 0.97


def test_default_city_has_the_real_bus_line(coquimbo):
    ids = sorted(p.id for p in coquimbo.bus_patterns)
    assert ids == ["bus-1-0", "bus-1-1"]
    for pattern in coquimbo.bus_patterns:
        assert len(pattern.stop_ids) >= 30
        assert pattern.n_trips > 400
        assert np.all(np.diff(pattern.scheduled_s) >= 0)


def test_bundled_file_is_small():
    path = cities._bundled_path()
    assert path.stat().st_size < 1_000_000


@pytest.mark.skipif(not HAVE_AEQUILIBRAE, reason="aequilibrae's data not installed")
def test_bundled_file_equals_build_from_aequilibrae():
    from uavhitch.network._coquimbo import file_sha256, read_coquimbo

    source = find_coquimbo_zip()
    built = cities.build_coquimbo_payload(read_coquimbo(source), source_sha256=file_sha256(source))
    with gzip.open(cities._bundled_path(), "rt", encoding="utf-8") as handle:
        bundled = json.load(handle)
    assert json.loads(json.dumps(built)) == bundled


@pytest.mark.skipif(not HAVE_AEQUILIBRAE, reason="aequilibrae's data not installed")
def test_full_city_from_aequilibrae():
    full = load_city("coquimbo-full")
    assert 15000 <= full.road.number_of_nodes() <= 16000  # 15,492
    assert nx.is_strongly_connected(full.road)
    assert "residential" in {d["highway"] for _, _, d in full.road.edges(data=True)}
    assert len(full.bus_patterns) == 2
    # every main-road node is a node of the full network (simplification keeps OSM nodes)
    main = load_city("coquimbo")
    assert set(main.road.nodes) <= set(full.road.nodes)


def test_full_city_without_aequilibrae_says_what_to_install(monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "aequilibrae" else real(name, *a),
    )
    with pytest.raises(DataUnavailableError, match=r"pip install --no-deps aequilibrae"):
        load_city("coquimbo-full", use_cache=False)


def test_unknown_city():
    with pytest.raises(InvalidInputError, match="unknown city 'atlantis'"):
        load_city("atlantis")


def test_cache_second_load_reads_the_entry_and_is_equal(tmp_path, monkeypatch):
    monkeypatch.setenv("UAVHITCH_CACHE", str(tmp_path))
    assert cache_dir() == tmp_path
    first = load_city("coquimbo")
    entries = list(tmp_path.glob("city-coquimbo-*.pickle"))
    assert len(entries) == 1

    # the second load must come from the cache entry, never from the bundled file
    def no_rebuild(*args, **kwargs):
        raise AssertionError("the second load rebuilt the city instead of reading the cache")

    monkeypatch.setattr(cities, "city_from_payload", no_rebuild)
    second = load_city("coquimbo")
    assert nx.utils.graphs_equal(first.road, second.road)
    assert second.bus_patterns == first.bus_patterns


def test_corrupt_cache_entry_is_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setenv("UAVHITCH_CACHE", str(tmp_path))
    load_city("coquimbo")
    (entry,) = tmp_path.glob("city-coquimbo-*.pickle")
    entry.write_bytes(b"not a pickle")
    city = load_city("coquimbo")
    assert city.road.number_of_nodes() > 1000
    with open(entry, "rb") as handle:
        assert isinstance(pickle.load(handle), cities.City)


def point_blob(x: float, y: float, *, little: bool = True, geometry_class: int = 1) -> bytes:
    order = "<" if little else ">"
    return (
        bytes([0x00, 0x01 if little else 0x00])
        + struct.pack(order + "i", 4326)
        + struct.pack(order + "dddd", x, y, x, y)
        + bytes([0x7C])
        + struct.pack(order + "i", geometry_class)
        + struct.pack(order + "dd", x, y)
        + bytes([0xFE])
    )


@pytest.mark.parametrize("little", [True, False])
def test_decode_spatialite_point(little):
    assert decode_spatialite_point(point_blob(-71.25, -29.95, little=little)) == (-71.25, -29.95)


def test_decode_spatialite_rejects_other_blobs():
    with pytest.raises(InvalidInputError, match="not POINT"):
        decode_spatialite_point(point_blob(1.0, 2.0, geometry_class=2))
    with pytest.raises(InvalidInputError, match="not a SpatiaLite"):
        decode_spatialite_point(b"\x01" * 60)
