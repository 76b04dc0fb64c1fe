"""The plan's optional geometry: CRS, lon/lat, road ids, road network, ride paths."""

from __future__ import annotations

import copy
import itertools
import json
from importlib.resources import files

import networkx as nx
import numpy as np
import pytest

from uavhitch.errors import DataUnavailableError
from uavhitch.geometry import add_geometry, without_geometry
from uavhitch.network.projection import UtmProjection
from uavhitch.plan import Plan, RideLeg
from uavhitch.solver import solve
from uavhitch.verify import verify_plan


def _scenario(**network_options):
    import uavhitch.scenario as scen

    try:
        net = scen.build_network(
            "coquimbo", n_interchanges=25, n_routes=12, seed=1, **network_options
        )
    except DataUnavailableError as exc:  # pragma: no cover
        pytest.skip(f"bundled city unavailable: {exc}")
    return scen.make_scenario(
        net,
        n_depots=2,
        n_packages=14,
        n_uavs=3,
        uav=scen.UavParams(speed=15.0, flight_budget=500.0),
        seed=2,
    )


@pytest.fixture(scope="module")
def scenario():
    return _scenario()


@pytest.fixture(scope="module")
def plan(scenario) -> Plan:
    return solve(scenario, planner="cabps").plan


@pytest.fixture()
def data(plan: Plan) -> dict:
    return json.loads(plan.to_json())


def _rides(plan: Plan) -> list[RideLeg]:
    return [leg for _, s in plan.subtasks() for leg in s.legs if isinstance(leg, RideLeg)]


def test_plan_carries_crs_lonlat_and_road_ids(plan: Plan, scenario) -> None:
    assert plan.crs == "EPSG:32719"
    net = scenario.network
    proj = UtmProjection(zone=19, south=True)
    for nid, node in plan.nodes.items():
        assert node.lon is not None and node.lat is not None
        x, y = proj.forward([node.lon], [node.lat])
        assert abs(float(x[0]) - node.x) < 1e-3 and abs(float(y[0]) - node.y) < 1e-3
        k = int(nid[1:])
        expected = {
            "d": scenario.depot_nodes,
            "g": scenario.package_nodes,
            "i": net.interchange_nodes,
        }[nid[0]][k]
        assert node.road_node == str(expected)
        # Coquimbo is in the southern hemisphere, west of Greenwich
        assert -72 < node.lon < -70 and -31 < node.lat < -29
    assert plan.road is not None and plan.road.id_kind == "aequilibrae"
    assert len(plan.road.ids) == net.road.number_of_nodes()


def test_lonlat_agree_with_pyproj(plan: Plan) -> None:
    pyproj = pytest.importorskip("pyproj")
    to_utm = pyproj.Transformer.from_crs("EPSG:4326", plan.crs, always_xy=True)
    road = plan.road
    assert road is not None and road.lon is not None and road.lat is not None
    x, y = to_utm.transform(np.array(road.lon), np.array(road.lat))
    assert np.max(np.hypot(x - np.array(road.x), y - np.array(road.y))) < 1e-3


def test_ride_paths_are_road_paths_of_the_network(plan: Plan, scenario) -> None:
    graph = scenario.network.road
    by_str = {str(n): n for n in graph.nodes}
    rides = _rides(plan)
    assert rides, "the scenario should hitch at least one ride"
    for leg in rides:
        assert leg.path is not None and len(leg.path) >= 2
        assert leg.path[0] == plan.nodes[leg.from_].road_node
        assert leg.path[-1] == plan.nodes[leg.to].road_node
        nodes = [by_str[p] for p in leg.path]
        time = sum(
            min(d["travel_time"] for d in graph.get_edge_data(a, b).values())
            for a, b in itertools.pairwise(nodes)
        )
        assert time == pytest.approx(leg.arrive - leg.depart, rel=1e-9)
        # never faster than the shortest road path (networkx, independent of scipy)
        fastest = nx.shortest_path_length(graph, nodes[0], nodes[-1], weight="travel_time")
        assert time >= fastest * (1 - 1e-9)


def test_route_paths_pass_their_stops_in_order(plan: Plan) -> None:
    for rid, route in plan.routes.items():
        assert route.path is not None and route.path_stops is not None, rid
        assert route.timing == "road"
        for stop, pos in zip(route.stops, route.path_stops, strict=True):
            assert route.path[pos] == plan.nodes[stop].road_node


def test_geometry_plan_is_valid_deterministic_and_round_trips(plan: Plan, scenario) -> None:
    assert verify_plan(plan) == []
    text = plan.to_json()
    assert Plan.from_json(text) == plan
    assert Plan.from_json(text).to_json() == text
    again = solve(scenario, planner="cabps").plan
    assert again.to_json() == text


def test_geometry_plan_satisfies_the_schema(data: dict) -> None:
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(files("uavhitch").joinpath("data/plan.schema.json").read_text())
    jsonschema.validate(data, schema)


def test_long_geometry_arrays_stay_on_one_line(plan: Plan) -> None:
    text = plan.to_json()
    lines = text.splitlines()
    assert any(line.startswith('   "id": ["') for line in lines)
    ride_paths = [line for line in lines if line.lstrip().startswith('"path": [')]
    assert ride_paths and all(line.rstrip(",").endswith("]") for line in ride_paths)
    assert json.loads(text) == json.loads(json.dumps(plan.to_dict()))


def test_plan_without_geometry_keeps_the_version_1_bytes(plan: Plan, scenario) -> None:
    bare = without_geometry(plan)
    text = bare.to_json()
    assert text == json.dumps(bare.to_dict(), indent=1) + "\n"
    assert "lon" not in text and "road" not in json.loads(text)
    assert verify_plan(text) == []
    assert add_geometry(bare, scenario) == plan


def test_gtfs_timed_bus_routes_are_marked_given_and_still_valid() -> None:
    scenario = _scenario(bus_times="gtfs")
    plan = solve(scenario, planner="cabps").plan
    timings = {rid: r.timing for rid, r in plan.routes.items()}
    assert {timings[rid] for rid in timings if rid.startswith("bus")} == {"given"}
    assert {timings[rid] for rid in timings if rid.startswith("r")} == {"road"}
    assert verify_plan(plan) == []


@pytest.mark.parametrize("bus_times", ["road", "gtfs"])
def test_route_paths_equal_full_shortest_path_trees(bus_times: str) -> None:
    """The limited Dijkstra trees give the paths of full trees from every stop.

    ``add_geometry`` grows each stop's tree only as far as its longest hop (and in
    full where a timetable's hop is shorter than the road): the paths must be exactly
    those of one unlimited Dijkstra per stop, and each hop a shortest road path.
    """
    from scipy.sparse.csgraph import dijkstra

    from uavhitch.network.routes import path_from_predecessors

    scenario = _scenario(bus_times=bus_times)
    plan = solve(scenario, planner="cabps").plan
    network = scenario.network
    index = {n: i for i, n in enumerate(network.node_order)}
    ids = [str(n) for n in network.node_order]
    by_id = {r.id: r for r in network.routes}
    given = 0
    for rid, route in plan.routes.items():
        stops = [index[network.interchange_nodes[s]] for s in by_id[rid].stops]
        dist, pred = dijkstra(network.csr, directed=True, indices=stops, return_predecessors=True)
        expected = [ids[stops[0]]]
        for k, (a, b) in enumerate(itertools.pairwise(stops)):
            expected += [ids[i] for i in path_from_predecessors(pred[k], a, b)[1:]]
        assert list(route.path) == expected, rid
        hops = np.diff(by_id[rid].times)
        road = dist[np.arange(len(stops) - 1), stops[1:]]
        given += int(np.any(road > hops * (1 + 1e-9) + 1e-6))
    if bus_times == "gtfs":
        assert given > 0  # the full-tree fallback was exercised


# ---------------------------------------------------------------- tampering


def _first_ride(data: dict) -> dict:
    for u in data["uavs"]:
        for s in u["subtasks"]:
            for leg in s["legs"]:
                if leg["kind"] == "ride" and len(leg["path"]) >= 3:
                    return leg
    raise AssertionError("no ride with an interior road node")


def _one(violations: list[str], *needles: str) -> None:
    assert violations, "tampering was not detected"
    assert any(all(n in v for n in needles) for v in violations), violations


def test_moved_lonlat_is_caught(data: dict) -> None:
    data["nodes"]["d0"]["lon"] += 1e-4  # about 10 m
    _one(verify_plan(data), "nodes.d0", "projects to")


def test_lonlat_without_utm_crs_is_caught(data: dict) -> None:
    data["crs"] = "EPSG:3857"
    _one(verify_plan(data), "not a WGS 84 UTM zone")
    del data["crs"]
    _one(verify_plan(data), "no crs")


def test_road_lonlat_tampering_is_caught(data: dict) -> None:
    data["road"]["nodes"]["lat"][5] += 1e-3
    _one(verify_plan(data), "road.nodes", "index 5")


def test_ride_path_with_a_missing_node_is_caught(data: dict) -> None:
    leg = _first_ride(data)
    del leg["path"][1]
    _one(verify_plan(data), "ride", "no road edge")


def test_ride_path_not_ending_at_its_stop_is_caught(data: dict) -> None:
    leg = _first_ride(data)
    leg["path"] = leg["path"][:-1]
    _one(verify_plan(data), "path ends at")


def test_slower_road_is_caught_by_the_ride_time(data: dict) -> None:
    leg = _first_ride(data)
    road = data["road"]
    index = {n: k for k, n in enumerate(road["nodes"]["id"])}
    a, b = index[leg["path"][0]], index[leg["path"][1]]
    edges = road["edges"]
    j = next(j for j in range(len(edges["u"])) if (edges["u"][j], edges["v"][j]) == (a, b))
    edges["travel_time"][j] *= 1.5
    violations = verify_plan(data)
    _one(violations, "road time along the path")
    _one(violations, "routes.", "along the path")


def test_edge_shorter_than_its_chord_is_caught(data: dict) -> None:
    edges = data["road"]["edges"]
    edges["length"][0] = 0.001
    _one(verify_plan(data), "shorter than the straight line")


def test_bad_path_stops_and_unknown_road_node_are_caught(data: dict) -> None:
    rid = next(iter(data["routes"]))
    data["routes"][rid]["path_stops"][-1] -= 1
    data["nodes"]["g0"]["road_node"] = "no-such-node"
    violations = verify_plan(data)
    _one(violations, f"routes.{rid}", "path_stops")
    _one(violations, "nodes.g0", "not a node of road")


def test_ride_path_without_road_is_caught(data: dict) -> None:
    del data["road"]
    _one(verify_plan(data), "has a path but the plan has no")


def test_malformed_road_is_reported_not_raised(data: dict) -> None:
    broken = copy.deepcopy(data)
    broken["road"]["edges"]["u"][0] = "x"
    broken["road"]["nodes"]["x"] = "nope"
    assert verify_plan(broken)
    broken = copy.deepcopy(data)
    broken["road"] = [1, 2]
    _one(verify_plan(broken), "road must be an object")


def test_reader_rejects_half_given_lonlat(data: dict) -> None:
    from uavhitch.errors import InvalidInputError

    del data["nodes"]["d0"]["lat"]
    with pytest.raises(InvalidInputError, match="both lon and lat"):
        Plan.from_dict(data)


@pytest.mark.parametrize("policy", ["open_loop", "replan"])
def test_executed_runs_keep_the_geometry(plan: Plan, scenario, policy: str) -> None:
    from uavhitch.execute import StageIWaits, execute_plan
    from uavhitch.simulate import alpha_by_interchange

    waits = StageIWaits(alpha_by_interchange(scenario), scenario.pricing)
    run = execute_plan(plan, policy=policy, waits=waits, seed=3)
    assert run.crs == plan.crs and run.road == plan.road
    rides = _rides(run)
    assert rides and all(leg.path is not None for leg in rides)
    assert verify_plan(run) == []
