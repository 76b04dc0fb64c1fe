"""Exports loaded back and checked against the plan: endpoints, times, rides on the road."""

from __future__ import annotations

import csv
import datetime as dt
import itertools
import json
import math
import sys
from pathlib import Path

import pytest

from uavhitch.cli import main
from uavhitch.errors import DataUnavailableError, InvalidInputError
from uavhitch.export import export_plan, geojson, kepler_trips, leg_csv
from uavhitch.geometry import without_geometry
from uavhitch.plan import FlyLeg, HoldLeg, Plan, RideLeg, write_plan

SCHEMA = Path(__file__).resolve().parents[1] / "data" / "schemas" / "geojson-rfc7946.schema.json"
START = "2025-03-01T08:00:00-03:00"


@pytest.fixture(scope="module")
def scenario():
    import uavhitch.scenario as scen

    net = scen.build_network("coquimbo", n_interchanges=25, n_routes=12, seed=1)
    return scen.make_scenario(
        net,
        n_depots=2,
        n_packages=16,
        n_uavs=3,
        uav=scen.UavParams(speed=15.0, flight_budget=420.0),
        seed=4,
    )


@pytest.fixture(scope="module")
def plan(scenario) -> Plan:
    from uavhitch.solver import solve

    p = solve(scenario).plan
    kinds = {leg.kind for _, s in p.subtasks() for leg in s.legs}
    assert {"fly", "ride"} <= kinds, "the scenario should fly and ride"
    assert p.failed, "the scenario should fail a package (to check reasons)"
    return p


def _legs(plan: Plan) -> list:
    return [leg for u in plan.uavs for s in u.subtasks for leg in s.legs]


def _times(leg) -> tuple[float, float]:
    return (leg.start, leg.end) if isinstance(leg, HoldLeg) else (leg.depart, leg.arrive)


def _lonlat(plan: Plan, nid: str) -> list[float]:
    n = plan.nodes[nid]
    return [n.lon, n.lat]


def _road_lonlat(plan: Plan) -> dict[str, list[float]]:
    r = plan.road
    assert r is not None and r.lon is not None and r.lat is not None
    return {i: [lo, la] for i, lo, la in zip(r.ids, r.lon, r.lat, strict=True)}


def _check_leg_geometry(plan: Plan, leg, coords: list[list[float]], graph) -> None:
    if isinstance(leg, HoldLeg):
        assert coords == [_lonlat(plan, leg.at)]
        return
    assert coords[0] == _lonlat(plan, leg.from_)
    assert coords[-1] == _lonlat(plan, leg.to)
    if isinstance(leg, RideLeg):
        # on the road: every vertex is a road node, consecutive ones joined by a road
        road = _road_lonlat(plan)
        at = {tuple(v): k for k, v in road.items()}
        nodes = [at[tuple(c)] for c in coords]
        assert nodes == list(leg.path)
        by_str = {str(n): n for n in graph.nodes}
        for a, b in itertools.pairwise(nodes):
            assert graph.has_edge(by_str[a], by_str[b])
    else:
        assert len(coords) == 2


# ------------------------------------------------------------------- GeoJSON


def test_geojson_is_rfc7946_and_matches_the_plan(plan: Plan, scenario) -> None:
    jsonschema = pytest.importorskip("jsonschema")
    data = json.loads(json.dumps(geojson(plan, start=START)))
    jsonschema.validate(data, json.loads(SCHEMA.read_text()))
    legs = [f for f in data["features"] if f["properties"]["feature"] == "leg"]
    plan_legs = _legs(plan)
    assert len(legs) == len(plan_legs)
    start = dt.datetime.fromisoformat(START)
    for f, leg in zip(legs, plan_legs, strict=True):
        p = f["properties"]
        assert p["kind"] == leg.kind
        assert (p["depart"], p["arrive"]) == _times(leg)
        iso = dt.datetime.fromisoformat(p["depart_time"])
        assert abs((iso - start).total_seconds() - p["depart"]) < 1e-3
        coords = f["geometry"]["coordinates"]
        coords = [coords] if f["geometry"]["type"] == "Point" else coords
        _check_leg_geometry(plan, leg, coords, scenario.network.road)
        if isinstance(leg, RideLeg):
            assert p["route"] == leg.route and p["board"] == leg.board
    packages = {
        f["properties"]["id"]: f["properties"]
        for f in data["features"]
        if f["properties"]["feature"] == "package"
    }
    for failure in plan.failed:
        assert packages[failure.package]["status"] == "failed"
        assert packages[failure.package]["reason"] == failure.reason
    kinds = {f["properties"]["feature"] for f in data["features"]}
    assert kinds == {"leg", "depot", "package", "interchange", "route"}


def test_geojson_reads_back_with_gdal(plan: Plan, tmp_path: Path) -> None:
    gpd = pytest.importorskip("geopandas")
    out = export_plan(plan, "geojson", tmp_path / "plan.geojson", start=START)
    frame = gpd.read_file(out)
    assert frame.crs.to_epsg() == 4326
    legs = frame[frame["feature"] == "leg"]
    assert len(legs) == len(_legs(plan))
    assert legs["depart"].tolist() == [_times(leg)[0] for leg in _legs(plan)]


def test_an_old_plan_exports_with_its_crs_given(plan: Plan) -> None:
    bare = without_geometry(plan)
    with pytest.raises(InvalidInputError, match="--crs"):
        geojson(bare)
    data = geojson(bare, crs="EPSG:32719")
    first = data["features"][0]["geometry"]["coordinates"][0]
    leg = _legs(plan)[0]
    start = leg.at if isinstance(leg, HoldLeg) else leg.from_
    assert first == pytest.approx(_lonlat(plan, start), abs=1e-9)
    with pytest.raises(InvalidInputError, match="differs"):
        geojson(plan, crs="EPSG:32633")


# -------------------------------------------------------------------- kepler


def test_kepler_trips_follow_the_plan(plan: Plan) -> None:
    data = kepler_trips(plan, start=START)
    base = dt.datetime.fromisoformat(START).timestamp()
    assert [f["properties"]["uav"] for f in data["features"]] == [
        u.id for u in plan.uavs if u.subtasks
    ]
    road = {tuple(v) for v in _road_lonlat(plan).values()}
    nodes = {tuple(_lonlat(plan, k)) for k in plan.nodes}
    for f, u in zip(data["features"], [u for u in plan.uavs if u.subtasks], strict=True):
        coords = f["geometry"]["coordinates"]
        assert f["geometry"]["type"] == "LineString"
        assert all(len(c) == 4 and c[2] == 0 for c in coords)
        stamps = [c[3] for c in coords]
        assert stamps == sorted(stamps)
        # kepler.gl takes 10-digit unix seconds with at most 3 decimals as a time
        assert all(len(str(int(s))) == 10 and round(s, 3) == s for s in stamps)
        # every vertex is a plan node or a road node
        assert all(tuple(c[:2]) in nodes or tuple(c[:2]) in road for c in coords)
        vertex = {(c[0], c[1], c[3]) for c in coords}
        for s in u.subtasks:
            for leg in s.legs:
                if isinstance(leg, FlyLeg):
                    for nid, t in ((leg.from_, leg.depart), (leg.to, leg.arrive)):
                        lo, la = _lonlat(plan, nid)
                        assert (lo, la, round(base + t, 3)) in vertex


# ----------------------------------------------------------------------- CSV


def test_csv_has_one_row_per_leg_with_the_plan_times(plan: Plan) -> None:
    rows = list(csv.DictReader(leg_csv(plan, start=START).splitlines()))
    legs = _legs(plan)
    assert len(rows) == len(legs)
    for row, leg in zip(rows, legs, strict=True):
        assert row["kind"] == leg.kind
        assert (float(row["depart"]), float(row["arrive"])) == _times(leg)
        a = leg.at if isinstance(leg, HoldLeg) else leg.from_
        assert [float(row["from_lon"]), float(row["from_lat"])] == _lonlat(plan, a)
        assert row["wkt"].startswith("POINT" if isinstance(leg, HoldLeg) else "LINESTRING")


# ------------------------------------------------------------- GPKG, Parquet


def test_geopackage_reads_back_and_matches(plan: Plan, scenario, tmp_path: Path) -> None:
    gpd = pytest.importorskip("geopandas")
    pyogrio = pytest.importorskip("pyogrio")
    out = export_plan(plan, "gpkg", tmp_path / "plan.gpkg", start=START)
    layers = dict(pyogrio.list_layers(out).tolist())
    assert layers["legs"] == "LineString" and layers["depots"] == "Point"
    legs = gpd.read_file(out, layer="legs")
    assert legs.crs.to_epsg() == 4326
    moving = [leg for leg in _legs(plan) if not isinstance(leg, HoldLeg)]
    assert len(legs) == len(moving)
    for (_, row), leg in zip(legs.iterrows(), moving, strict=True):
        assert (row["depart"], row["arrive"]) == _times(leg)
        coords = [list(c) for c in row.geometry.coords]
        _check_leg_geometry(plan, leg, coords, scenario.network.road)
    packages = gpd.read_file(out, layer="packages")
    assert len(packages) == sum(n.kind == "package" for n in plan.nodes.values())


def test_geoparquet_reads_back_and_matches(plan: Plan, scenario, tmp_path: Path) -> None:
    gpd = pytest.importorskip("geopandas")
    pq = pytest.importorskip("pyarrow.parquet")
    out = export_plan(plan, "parquet", tmp_path / "plan.parquet", start=START)
    geo = json.loads(pq.read_schema(out).metadata[b"geo"])
    assert geo["version"] == "1.1.0" and geo["columns"]["geometry"]["encoding"] == "WKB"
    frame = gpd.read_parquet(out)
    assert frame.crs.equals("OGC:CRS84") or frame.crs.to_epsg() == 4326
    legs = frame[frame["feature"] == "leg"]
    assert len(legs) == len(_legs(plan))
    for (_, row), leg in zip(legs.iterrows(), _legs(plan), strict=True):
        assert (row["depart"], row["arrive"]) == _times(leg)
        coords = [list(c) for c in row.geometry.coords]
        _check_leg_geometry(plan, leg, coords, scenario.network.road)


def test_gis_formats_without_the_extra_say_what_to_install(
    plan: Plan, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "pyogrio", None)
    for fmt in ("gpkg", "parquet"):
        with pytest.raises(DataUnavailableError, match=r"uavhitch\[gis\]"):
            export_plan(plan, fmt, tmp_path / f"x.{fmt}")
        assert not (tmp_path / f"x.{fmt}").exists()


# ----------------------------------------------------------------------- CLI


def test_cli_export_writes_each_format(plan: Plan, tmp_path: Path, capsys) -> None:
    path = tmp_path / "plan.json"
    write_plan(plan, path)
    for fmt, suffix in (("geojson", ".geojson"), ("kepler", ".kepler.geojson"), ("csv", ".csv")):
        assert main(["export", str(path), "--format", fmt, "--start", START]) == 0
        out = tmp_path / f"plan{suffix}"
        assert out.is_file() and out.stat().st_size > 0
    assert "plan.geojson" in capsys.readouterr().out
    data = json.loads((tmp_path / "plan.geojson").read_text())
    assert data["properties"]["start"] == dt.datetime.fromisoformat(START).isoformat()


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--out", "SELF"], "is also an input"),
        (["--start", "yesterday"], "ISO 8601"),
        (["--crs", "EPSG:4326"], "not a WGS 84 UTM zone"),
    ],
)
def test_cli_export_bad_input_exits_2(
    plan: Plan, tmp_path: Path, capsys, extra: list[str], needle: str
) -> None:
    path = tmp_path / "plan.json"
    write_plan(plan, path)
    extra = [str(path) if e == "SELF" else e for e in extra]
    before = path.read_bytes()
    assert main(["export", str(path), "--format", "geojson", *extra]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert path.read_bytes() == before


def test_cli_export_of_a_missing_plan_exits_2(tmp_path: Path, capsys) -> None:
    assert main(["export", str(tmp_path / "none.json"), "--format", "csv"]) == 2
    assert "no such file" in capsys.readouterr().err


def test_iso_times_are_from_the_start(plan: Plan) -> None:
    data = geojson(plan, start="2025-06-01T00:00:00Z")
    leg = data["features"][0]["properties"]
    t = dt.datetime.fromisoformat(leg["arrive_time"])
    expected = dt.datetime(2025, 6, 1, tzinfo=dt.UTC) + dt.timedelta(seconds=leg["arrive"])
    assert abs((t - expected).total_seconds()) < 1e-3
    assert not math.isnan(leg["arrive"])


def test_a_leg_naming_an_unknown_node_is_a_clear_error(plan: Plan, tmp_path: Path, capsys) -> None:
    data = json.loads(plan.to_json())
    data["uavs"][0]["subtasks"][0]["legs"][0]["to"] = "nowhere"
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    for command in (["export", str(path), "--format", "geojson"], ["view", str(path)]):
        assert main(command) == 2
        err = capsys.readouterr().err
        assert "'nowhere'" in err and "Traceback" not in err
