import networkx as nx
import numpy as np
import pytest

from uavhitch.errors import InvalidInputError
from uavhitch.network import build_multimodal_network
from uavhitch.network.multimodal import road_csr
from uavhitch.network.projection import parse_crs
from uavhitch.network.routes import Route, road_routes


def test_route_validation():
    Route("r0", (0, 1), np.array([0.0, 5.0]), "road")
    cases = [
        ((0,), [0.0], "at least 2 stops"),
        ((0, 1, 0), [0.0, 1.0, 2.0], "repeat a stop"),
        ((0, 1), [1.0, 2.0], r"times\[0\] must be 0"),
        ((0, 1, 2), [0.0, 2.0, 2.0], "strictly increasing"),
        ((0, 1), [0.0, 1.0, 2.0], "shape"),
        ((-1, 1), [0.0, 1.0], ">= 0"),
    ]
    for stops, times, message in cases:
        with pytest.raises(InvalidInputError, match=message):
            Route("bad", stops, np.array(times), "road")
    with pytest.raises(InvalidInputError, match="kind"):
        Route("bad", (0, 1), np.array([0.0, 1.0]), "tram")


def test_route_is_immutable_and_compares_by_value():
    route = Route("r0", (2, 0, 1), [0.0, 3.0, 7.5], "road")
    assert route.times.dtype == np.float64
    with pytest.raises(ValueError):
        route.times[0] = 1.0
    assert route == Route("r0", (2, 0, 1), np.array([0.0, 3.0, 7.5]), "road")
    assert route != Route("r0", (2, 0, 1), np.array([0.0, 3.0, 7.0]), "road")


def test_ride_edges_semantics():
    """Board at stop a, alight at any later stop b: W_a + times[b] - times[a]."""
    route = Route("r0", (2, 0, 1), np.array([0.0, 30.0, 100.0]), "road")
    wait = np.array([5.0, 7.0, 11.0])
    assert route.ride_edges(wait) == [
        (2, 0, 11.0 + 30.0),
        (2, 1, 11.0 + 100.0),
        (0, 1, 5.0 + 70.0),
    ]


def line_graph(n=10, step=100.0):
    graph = nx.MultiDiGraph()
    for i in range(n):
        graph.add_node(i, x=i * step, y=0.0)
    for i in range(n - 1):
        for u, v in ((i, i + 1), (i + 1, i)):
            graph.add_edge(u, v, length=step, travel_time=step / 10.0, highway="primary")
    return graph


def test_routes_on_a_line_stop_at_every_interchange_in_order():
    graph = line_graph()
    csr, nodes = road_csr(graph)
    xy = np.array([(graph.nodes[n]["x"], 0.0) for n in nodes])
    interchanges = np.array([0, 3, 6, 9])
    routes = road_routes(csr, xy, interchanges, 30, seed=5, min_waypoints=2, max_waypoints=4)
    assert [r.id for r in routes] == [f"r{i}" for i in range(30)]
    for route in routes:
        positions = interchanges[list(route.stops)]
        steps = np.diff(positions)
        # along the line every interchange in between is a stop: steps of exactly +-3 nodes
        assert np.all(np.abs(steps) == 3)
        assert np.all(np.sign(steps) == np.sign(steps[0]))  # one heading
        assert np.allclose(route.times, np.abs(positions - positions[0]) * 10.0)


def test_snap_distance_serves_nearby_interchanges():
    graph = line_graph(5)
    graph.add_node(99, x=200.0, y=30.0)  # a side node 30 m from node 2
    graph.add_edge(2, 99, length=30.0, travel_time=3.0)
    graph.add_edge(99, 2, length=30.0, travel_time=3.0)
    csr, nodes = road_csr(graph)
    xy = np.array([(graph.nodes[n]["x"], graph.nodes[n]["y"]) for n in nodes])
    index = {n: i for i, n in enumerate(nodes)}
    interchanges = np.array([index[0], index[4], index[99]])
    options = dict(seed=1, min_waypoints=2, max_waypoints=2, neighbours=2)
    exact = road_routes(csr, xy, interchanges, 30, **options)
    snapped = road_routes(csr, xy, interchanges, 30, **options, snap_m=40.0)
    assert any(r.stops in ((0, 1), (1, 0)) for r in exact)  # 0 -> 4 along the line, side not served
    along = [r for r in snapped if {0, 1} <= set(r.stops)]
    assert along
    for route in along:
        assert route.stops[1] == 2  # served at node 2, 30 m away, in the middle
        assert route.times[1] == pytest.approx(20.0)


def test_road_route_arguments():
    graph = line_graph(4)
    csr, _ = road_csr(graph)
    xy = np.array([(100.0 * i, 0.0) for i in range(4)])
    with pytest.raises(InvalidInputError):
        road_routes(csr, xy, np.array([0]), 3)
    with pytest.raises(InvalidInputError):
        road_routes(csr, xy, np.array([0, 3]), 3, min_waypoints=1)
    assert road_routes(csr, xy, np.array([0, 3]), 0) == ()


def test_generated_routes_follow_road_shortest_paths(default_network):
    net = default_network
    road = [r for r in net.routes if r.kind == "road"]
    assert len(road) == 60
    assert np.mean([len(r.stops) for r in road]) >= 3
    nodes = net.interchange_nodes
    interchange_set = set(nodes)
    for route in road:
        assert route.times[0] == 0.0
        assert np.all(np.diff(route.times) > 0)
        pairs = zip(route.stops, route.stops[1:], route.times, route.times[1:], strict=False)
        for a, b, ta, tb in pairs:
            # consecutive stops are joined by a shortest road path: times = road time
            expected = net.road_times([nodes[a]], [nodes[b]])[0, 0]
            assert tb - ta == pytest.approx(expected, rel=1e-9, abs=1e-6)
            path, _ = net.road_path(nodes[a], nodes[b])
            between = [n for n in path[1:-1] if n in interchange_set]
            # any interchange passed on the way is a stop of the route (visited earlier)
            assert all(nodes.index(n) in route.stops[: route.stops.index(a)] for n in between)


def test_bus_routes_on_the_road_graph(default_network, coquimbo):
    net = default_network
    bus = {r.id: r for r in net.routes if r.kind == "bus"}
    assert sorted(bus) == ["bus-1-0", "bus-1-1"]
    projection = parse_crs(net.road.graph["crs"])
    all_nodes = list(net.node_order)
    all_xy = net.node_xy(all_nodes)
    for pattern in coquimbo.bus_patterns:
        route = bus[pattern.id]
        assert len(route.stops) >= 20
        x, y = projection.forward(pattern.lon, pattern.lat)
        # brute force nearest road node of every GTFS stop
        nearest = [
            all_nodes[int(np.argmin(np.hypot(all_xy[:, 0] - px, all_xy[:, 1] - py)))]
            for px, py in zip(x, y, strict=False)
        ]
        distinct = list(dict.fromkeys(nearest))
        assert [net.interchange_nodes[s] for s in route.stops] == distinct
        hops = [
            net.road_times([net.interchange_nodes[a]], [net.interchange_nodes[b]])[0, 0]
            for a, b in zip(route.stops, route.stops[1:], strict=False)
        ]
        assert np.allclose(np.diff(route.times), hops)


def test_bus_times_from_schedule(coquimbo):
    net = build_multimodal_network(coquimbo, n_interchanges=10, n_routes=0, bus_times="gtfs")
    road = build_multimodal_network(coquimbo, n_interchanges=10, n_routes=0, bus_times="road")
    index = {n: k for k, n in enumerate(net.interchange_nodes)}
    for pattern in coquimbo.bus_patterns:
        (route,) = [r for r in net.routes if r.id == pattern.id]
        (by_road,) = [r for r in road.routes if r.id == pattern.id]
        assert route.stops == by_road.stops
        # first GTFS stop of each route stop, then its scheduled time after the first
        x, y = parse_crs(net.road.graph["crs"]).forward(pattern.lon, pattern.lat)
        all_nodes = list(net.node_order)
        all_xy = net.node_xy(all_nodes)
        nearest = [
            index[all_nodes[int(np.argmin(np.hypot(all_xy[:, 0] - a, all_xy[:, 1] - b)))]]
            for a, b in zip(x, y, strict=False)
        ]
        first = [nearest.index(s) for s in route.stops]
        scheduled = np.diff(np.array(pattern.scheduled_s)[first])
        hops = np.where(scheduled > 0, scheduled, np.diff(by_road.times))
        assert np.allclose(np.diff(route.times), hops)
        assert np.any(scheduled > 0)


def test_routes_deterministic_per_seed(coquimbo):
    a = build_multimodal_network(coquimbo, n_interchanges=30, n_routes=20, seed=7)
    b = build_multimodal_network(coquimbo, n_interchanges=30, n_routes=20, seed=7)
    c = build_multimodal_network(coquimbo, n_interchanges=30, n_routes=20, seed=8)
    assert a.interchange_nodes == b.interchange_nodes
    assert a.routes == b.routes
    assert np.array_equal(a.wait, b.wait)
    assert a.interchange_nodes != c.interchange_nodes
    assert a.routes != c.routes
