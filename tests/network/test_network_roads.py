import itertools
import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from network_helpers import grid_graph

from uavhitch.errors import InvalidGraphError
from uavhitch.network.roads import (
    DEFAULT_SPEED_KPH,
    highway_class,
    prepare_road_graph,
    simplify_graph,
    validate_road_graph,
)


def problems_of(graph) -> tuple[str, ...]:
    with pytest.raises(InvalidGraphError) as info:
        validate_road_graph(graph)
    return info.value.problems


def test_valid_grid_passes():
    validate_road_graph(grid_graph())


@pytest.mark.parametrize("bad", [None, 3, "graph", nx.Graph(), nx.MultiGraph()])
def test_not_a_directed_graph(bad):
    if isinstance(bad, nx.Graph):
        bad.add_edge(0, 1)
    (problem,) = problems_of(bad)
    assert "MultiDiGraph" in problem


def test_no_nodes_and_no_edges():
    assert problems_of(nx.MultiDiGraph()) == ("graph has no nodes",)
    graph = nx.MultiDiGraph()
    graph.add_node(0, x=0.0, y=0.0)
    assert problems_of(graph) == ("graph has no edges",)


def test_every_problem_reported_at_once():
    graph = grid_graph()
    del graph.nodes[0]["x"]
    graph.nodes[1]["y"] = float("nan")
    graph.nodes[2]["x"] = "east"
    edges = list(graph.edges(keys=True))
    graph.edges[edges[0]]["length"] = -5.0
    del graph.edges[edges[1]]["length"]
    graph.edges[edges[2]]["speed_kph"] = 0.0
    data = graph.edges[edges[3]]
    del data["speed_kph"]
    del data["highway"]
    graph.edges[edges[4]]["travel_time"] = float("inf")
    problems = problems_of(graph)
    text = "\n".join(problems)
    assert len(problems) == 8
    for phrase in (
        "lack attribute 'x'",
        "NaN or infinite x/y",
        "non-numeric x/y",
        "length that is not a positive finite number",
        "lack attribute 'length'",
        "speed_kph that is not a positive",
        "neither 'travel_time', 'speed_kph' nor a known 'highway'",
        "travel_time that is not a positive",
    ):
        assert phrase in text
    # the message of the exception lists them all too
    with pytest.raises(InvalidGraphError, match="8 problems"):
        validate_road_graph(graph)


def test_lonlat_left_unprojected():
    graph = nx.MultiDiGraph()
    graph.add_node(0, x=-71.25, y=-29.95)
    graph.add_node(1, x=-71.24, y=-29.95)
    graph.add_edge(0, 1, length=965.0, travel_time=60.0)
    graph.add_edge(1, 0, length=965.0, travel_time=60.0)
    (problem,) = problems_of(graph)
    assert "look like lon/lat degrees" in problem
    # a small metric graph of the same numbers is fine when lengths match distances
    metric = nx.MultiDiGraph(graph)
    for _, _, d in metric.edges(data=True):
        d["length"] = 0.01
    validate_road_graph(metric)


def test_declared_geographic_crs():
    graph = grid_graph()
    graph.graph["crs"] = "EPSG:4326"
    (problem,) = problems_of(graph)
    assert "lon/lat degrees" in problem


def test_highway_class():
    assert highway_class("primary_link") == "primary"
    assert highway_class(["residential", "secondary"]) == "secondary"
    assert highway_class("['tertiary', 'trunk_link']") == "trunk"
    assert highway_class("footway") is None
    assert highway_class(None) is None


def test_prepare_fills_travel_times_and_keeps_largest_strong_part():
    graph = grid_graph(3)
    # an island reachable one way only: not strongly connected to the grid
    graph.add_node("spur", x=500.0, y=0.0)
    graph.add_edge(2, "spur", length=300.0, highway="residential")
    graph.add_edge(0, 1, length=100.0, travel_time=4.0)  # parallel edge with its own time
    prepared, report = prepare_road_graph(graph)
    assert "spur" not in prepared
    assert report.nodes_in == 10
    assert report.nodes_kept == 9
    assert report.nodes_dropped == 1
    assert report.edges_dropped == 1
    assert nx.is_strongly_connected(prepared)
    for _u, _v, d in prepared.edges(data=True):
        if d.get("travel_time") == 4.0:
            continue
        assert d["travel_time"] == pytest.approx(d["length"] / (d["speed_kph"] / 3.6))
    # the input is left alone
    assert "travel_time" not in graph.edges[0, 1, 0]


def test_prepare_default_speed_from_class():
    graph = nx.MultiDiGraph()
    graph.add_node(0, x=0.0, y=0.0)
    graph.add_node(1, x=100.0, y=0.0)
    graph.add_edge(0, 1, length=100.0, highway="residential")
    graph.add_edge(1, 0, length=100.0, highway="motorway_link")
    prepared, _ = prepare_road_graph(graph)
    assert prepared.edges[0, 1, 0]["speed_kph"] == DEFAULT_SPEED_KPH["residential"]
    assert prepared.edges[1, 0, 0]["travel_time"] == pytest.approx(100.0 / (80.0 / 3.6))


def test_prepare_accepts_digraph():
    prepared, _ = prepare_road_graph(nx.DiGraph(grid_graph(2)))
    assert isinstance(prepared, nx.MultiDiGraph)
    assert prepared.number_of_edges() == 8


def chain(n: int, *, two_way: bool) -> nx.MultiDiGraph:
    graph = nx.MultiDiGraph()
    for i in range(n):
        graph.add_node(i, x=10.0 * i, y=0.0)
    for i in range(n - 1):
        graph.add_edge(i, i + 1, length=10.0, travel_time=1.0, highway="primary")
        if two_way:
            graph.add_edge(i + 1, i, length=10.0, travel_time=1.0, highway="primary")
    return graph


def test_simplify_two_way_chain():
    simple = simplify_graph(chain(6, two_way=True))
    assert sorted(simple.nodes) == [0, 5]
    assert sorted((u, v, d["length"], d["travel_time"]) for u, v, d in simple.edges(data=True)) == [
        (0, 5, 50.0, 5.0),
        (5, 0, 50.0, 5.0),
    ]


def test_simplify_keeps_class_changes():
    graph = chain(5, two_way=True)
    for u, v in ((2, 3), (3, 2), (3, 4), (4, 3)):
        graph.edges[u, v, 0]["highway"] = "secondary"
    simple = simplify_graph(graph)
    assert sorted(simple.nodes) == [0, 2, 4]


def test_simplify_interstitial_cycle_keeps_one_node():
    graph = nx.MultiDiGraph()
    for i in range(4):
        graph.add_node(i, x=math.cos(i), y=math.sin(i))
        graph.add_edge(i, (i + 1) % 4, length=1.0, travel_time=1.0, highway="primary")
    simple = simplify_graph(graph)
    assert simple.number_of_nodes() == 1
    assert [(u, v, d["travel_time"]) for u, v, d in simple.edges(data=True)] == [(0, 0, 4.0)]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), pieces=st.integers(1, 4))
def test_simplify_preserves_shortest_times_between_kept_nodes(seed, pieces):
    """Subdivide the edges of a random digraph, simplify, compare shortest times."""
    rng = np.random.default_rng(seed)
    base = nx.gnm_random_graph(12, 30, seed=seed, directed=True)
    graph = nx.MultiDiGraph()
    for n in base.nodes:
        graph.add_node(n, x=float(rng.uniform(0, 1000)), y=float(rng.uniform(0, 1000)))
    fresh = 1000
    for u, v in base.edges:
        chain_nodes = [u]
        for _ in range(pieces - 1):
            graph.add_node(fresh, x=0.0, y=0.0)
            chain_nodes.append(fresh)
            fresh += 1
        chain_nodes.append(v)
        for a, b in itertools.pairwise(chain_nodes):
            t = float(rng.uniform(1, 10))
            graph.add_edge(a, b, length=t * 10, travel_time=t, highway="primary")
    simple = simplify_graph(graph)
    assert set(simple.nodes) <= set(graph.nodes)
    before = dict(nx.all_pairs_dijkstra_path_length(graph, weight="travel_time"))
    after = dict(nx.all_pairs_dijkstra_path_length(simple, weight="travel_time"))
    for s in simple.nodes:
        for t in simple.nodes:
            if t in before[s]:
                assert after[s][t] == pytest.approx(before[s][t])
            else:
                assert t not in after[s]
    total = sum(d["length"] for _, _, d in graph.edges(data=True))
    assert sum(d["length"] for _, _, d in simple.edges(data=True)) == pytest.approx(total)
