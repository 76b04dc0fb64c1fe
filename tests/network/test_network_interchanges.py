import numpy as np
import pytest
from network_helpers import grid_graph
from scipy.spatial.distance import cdist, pdist

from uavhitch.errors import InvalidInputError
from uavhitch.network.interchanges import (
    node_road_class,
    node_road_classes,
    node_xy,
    select_interchanges,
)


def covering_radius(graph, chosen):
    nodes = sorted(graph.nodes)
    return float(cdist(node_xy(graph, nodes), node_xy(graph, list(chosen))).min(axis=1).max())


@pytest.mark.parametrize("method", ["farthest", "kmeans++"])
def test_deterministic_per_seed_and_seeds_differ(coquimbo, method):
    a = select_interchanges(coquimbo.road, 60, seed=3, method=method)
    b = select_interchanges(coquimbo.road, 60, seed=3, method=method)
    c = select_interchanges(coquimbo.road, 60, seed=4, method=method)
    assert a == b
    assert a != c
    assert len(set(a)) == 60
    assert set(a) <= set(coquimbo.road.nodes)


def test_farthest_point_sampling_spreads(coquimbo):
    """Gonzalez's property: covering radius <= least distance between chosen points."""
    chosen = select_interchanges(coquimbo.road, 60, seed=0)
    radius = covering_radius(coquimbo.road, chosen)
    assert radius <= pdist(node_xy(coquimbo.road, list(chosen))).min() + 1e-9
    # and it covers the city better than random node sets of the same size
    rng = np.random.default_rng(0)
    nodes = sorted(coquimbo.road.nodes)
    for _ in range(5):
        random_set = [nodes[i] for i in rng.choice(len(nodes), 60, replace=False)]
        assert radius < covering_radius(coquimbo.road, random_set)


def test_grid_corner_picks():
    graph = grid_graph(5)
    chosen = select_interchanges(graph, 4, seed=0)
    # after any first node, farthest-point sampling reaches opposite corners
    assert {0, 4, 20, 24} & set(chosen[1:])


def test_bad_counts_and_method():
    graph = grid_graph(3)
    for n in (0, 10):
        with pytest.raises(InvalidInputError, match="n_interchanges"):
            select_interchanges(graph, n)
    with pytest.raises(InvalidInputError, match="method"):
        select_interchanges(graph, 2, method="random")  # type: ignore[arg-type]


def test_node_road_class_is_most_major():
    graph = grid_graph(2)
    graph.edges[0, 1, 0]["highway"] = "motorway"
    graph.edges[2, 0, 0]["highway"] = "residential"
    assert node_road_class(graph, 0) == "motorway"
    assert node_road_class(graph, 3) == "primary"


def test_node_road_classes_equal_node_road_class_per_node(coquimbo):
    graph = grid_graph(3)
    graph.add_node(99, x=0.0, y=0.0)  # no edge: "road"
    graph.edges[0, 1, 0]["highway"] = ["residential", "trunk_link"]  # OSMnx list
    graph.edges[1, 2, 0]["highway"] = "['tertiary', 'secondary']"  # GraphML text
    graph.edges[3, 4, 0]["highway"] = "cycleway"  # unknown class
    graph.edges[4, 5, 0]["highway"] = None
    for g in (graph, coquimbo.road):
        bulk = node_road_classes(g)
        assert list(bulk) == list(g.nodes)
        assert bulk == {n: node_road_class(g, n) for n in g.nodes}
    assert node_road_classes(graph)[0] == "trunk"
    assert node_road_classes(graph)[99] == "road"


def test_candidates_restricted_to_road_classes():
    graph = grid_graph(4)
    for u, v, k in list(graph.edges(keys=True)):
        if u >= 4 and v >= 4:  # all but the first row become residential
            graph.edges[u, v, k]["highway"] = "residential"
    chosen = select_interchanges(graph, 4, seed=1, classes=("primary",))
    assert all(node_road_class(graph, n) == "primary" for n in chosen)
    assert set(chosen) <= {0, 1, 2, 3, 4, 5, 6, 7}  # first row and the nodes linked to it
    # no node of the class: every node is a candidate
    assert len(select_interchanges(graph, 16, seed=1, classes=("motorway",))) == 16
