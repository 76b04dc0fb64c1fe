import dataclasses
import itertools

import networkx as nx
import numpy as np
import pytest
from network_helpers import grid_graph

from uavhitch.errors import InvalidGraphError, InvalidInputError
from uavhitch.network import build_multimodal_network
from uavhitch.network.interchanges import FLOW_VEH_PER_HOUR
from uavhitch.network.multimodal import road_csr
from uavhitch.pricing import PricingParams, alpha_from_flow, waiting_time_seconds


def test_road_times_match_networkx(default_network):
    net = default_network
    rng = np.random.default_rng(0)
    nodes = list(net.node_order)
    sources = [nodes[i] for i in rng.choice(len(nodes), 5, replace=False)]
    sources.append(sources[0])  # a repeated source
    targets = [nodes[i] for i in rng.choice(len(nodes), 7, replace=False)]
    times = net.road_times(sources, targets)
    assert times.shape == (6, 7)
    assert np.array_equal(times[0], times[-1])
    for i, s in enumerate(sources[:5]):
        lengths = nx.single_source_dijkstra_path_length(net.road, s, weight="travel_time")
        for j, t in enumerate(targets):
            assert times[i, j] == pytest.approx(lengths[t], rel=1e-12)
    assert net.road_times([], targets).shape == (0, 7)
    with pytest.raises(InvalidInputError, match="not road nodes"):
        net.road_times(["nowhere"], targets)


def test_road_path_time_is_the_sum_of_its_edges(default_network):
    net = default_network
    a, b = net.interchange_nodes[0], net.interchange_nodes[1]
    path, time = net.road_path(a, b)
    assert path[0] == a and path[-1] == b
    along = sum(
        min(d["travel_time"] for d in net.road[u][v].values()) for u, v in itertools.pairwise(path)
    )
    assert time == pytest.approx(along)
    assert time == pytest.approx(net.road_times([a], [b])[0, 0])


def test_csr_takes_least_parallel_edge():
    graph = grid_graph(2)
    graph.add_edge(0, 1, length=100.0, travel_time=1.0)
    graph.add_edge(0, 1, length=100.0, travel_time=50.0)
    for _, _, d in graph.edges(data=True):
        if "travel_time" not in d:
            d["travel_time"] = d["length"] / (d["speed_kph"] / 3.6)
    csr, nodes = road_csr(graph)
    assert nodes == (0, 1, 2, 3)
    assert csr[0, 1] == 1.0
    assert csr.nnz == 8


def test_waits_come_from_pricing(default_network, coquimbo):
    net = default_network
    assert np.array_equal(net.wait, waiting_time_seconds(net.alpha, net.pricing))
    flows = np.array([FLOW_VEH_PER_HOUR[c] for c in net.interchange_class])
    expected = alpha_from_flow(flows, share=0.05, slot_seconds=net.pricing.slot_seconds)
    assert np.array_equal(net.alpha, expected)
    assert np.all((net.alpha > 0) & (net.alpha <= 1))
    # busier roads: more vehicles, shorter waits
    order = np.argsort(net.alpha)
    assert np.all(np.diff(net.wait[order]) <= 1e-9)
    steady = build_multimodal_network(
        coquimbo, n_interchanges=20, n_routes=5, pricing=PricingParams(wait_model="paper_steady")
    )
    assert np.array_equal(steady.wait, waiting_time_seconds(steady.alpha, steady.pricing))
    assert not np.array_equal(steady.wait, waiting_time_seconds(steady.alpha, PricingParams()))


def test_user_interchanges_and_alpha(coquimbo):
    nodes = sorted(coquimbo.road.nodes)[:5]
    net = build_multimodal_network(
        coquimbo, interchange_nodes=nodes, alpha=[0.1, 0.2, 0.3, 0.4, 1.0], n_routes=4, bus=False
    )
    assert net.interchange_nodes == tuple(nodes)
    assert net.alpha.tolist() == [0.1, 0.2, 0.3, 0.4, 1.0]
    assert net.interchange_class == ("given",) * 5
    assert np.array_equal(net.wait, waiting_time_seconds(net.alpha, PricingParams()))
    assert np.array_equal(net.interchange_xy, net.node_xy(nodes))
    for kwargs, message in [
        (dict(interchange_nodes=["nowhere"]), "not road nodes"),
        (dict(interchange_nodes=[nodes[0], nodes[0]]), "twice"),
        (dict(interchange_nodes=nodes, alpha=[0.5]), "alpha"),
        (dict(interchange_nodes=nodes, alpha=[0.5, 0.5, 0.5, 0.5, 0.0]), "alpha"),
        (dict(alpha=[0.5]), "together with interchange_nodes"),
        (dict(vehicle_share=0.0), "vehicle_share"),
    ]:
        with pytest.raises(InvalidInputError, match=message):
            build_multimodal_network(coquimbo, n_routes=2, bus=False, **kwargs)


def test_bus_interchanges_come_on_top(coquimbo, default_network):
    no_bus = build_multimodal_network(coquimbo, n_interchanges=60, n_routes=60, seed=0, bus=False)
    assert no_bus.n_interchanges == 60
    assert all(r.kind == "road" for r in no_bus.routes)
    assert default_network.interchange_nodes[:60] == no_bus.interchange_nodes
    assert default_network.n_interchanges > 60


def test_from_a_plain_graph(tmp_path):
    graph = grid_graph(5)
    graph.add_node(99, x=9999.0, y=0.0)  # isolated: dropped with the weak parts
    graph.add_edge(0, 99, length=10.0, speed_kph=30.0)
    net = build_multimodal_network(graph, n_interchanges=6, n_routes=5, seed=2)
    assert net.road.number_of_nodes() == 25
    assert net.city == "grid"
    assert len(net.routes) == 5
    assert net.bbox_lonlat() is None
    summary = net.to_dict()
    assert summary["nodes"] == 25 and summary["bbox_lonlat"] is None
    assert net.road_report is not None and net.road_report.nodes_dropped == 1
    assert summary["nodes_dropped"] == 1
    bad = grid_graph(2)
    bad.nodes[0]["x"] = float("nan")
    with pytest.raises(InvalidGraphError, match="NaN"):
        build_multimodal_network(bad)


def test_network_validation(default_network):
    net = default_network
    with pytest.raises(InvalidInputError, match="alpha"):
        dataclasses.replace(net, alpha=np.zeros(net.n_interchanges))
    with pytest.raises(InvalidInputError, match="wait"):
        dataclasses.replace(net, wait=-np.ones(net.n_interchanges))
    with pytest.raises(InvalidInputError, match="interchange_xy"):
        dataclasses.replace(net, interchange_xy=np.zeros((2, 2)))
    with pytest.raises(InvalidInputError, match="repeated route id"):
        dataclasses.replace(net, routes=net.routes + net.routes[:1])
    with pytest.raises(ValueError):
        net.wait[0] = 1.0


def test_summary(default_network):
    summary = default_network.to_dict()
    assert summary["city"] == "coquimbo"
    assert summary["interchanges"] == default_network.n_interchanges
    assert summary["routes"] == 62 and summary["bus_routes"] == 2
    lon0, lat0, lon1, lat1 = summary["bbox_lonlat"]
    assert -71.36 < lon0 < lon1 < -71.15 and -30.09 < lat0 < lat1 < -29.82
    assert summary["mean_wait_s"] == pytest.approx(float(np.mean(default_network.wait)))
    assert summary["ride_edges"] == len(default_network.ride_edges())


def test_road_matrix_built_once_and_rebuilt_for_another_road(monkeypatch):
    """build_multimodal_network and dataclasses.replace reuse the road's CSR matrix;
    a copy with another road object gets that road's matrix."""
    import uavhitch.network.multimodal as mm

    calls = []
    real = mm.road_csr

    def counting(graph):
        calls.append(graph)
        return real(graph)

    monkeypatch.setattr(mm, "road_csr", counting)
    g = grid_graph(4, 4)
    net = build_multimodal_network(g, n_interchanges=4, n_routes=3, seed=0)
    assert len(calls) == 1
    same = dataclasses.replace(net, wait=net.wait * 2)
    assert len(calls) == 1 and same.csr is net.csr
    slower = net.road.copy()
    for _, _, data in slower.edges(data=True):
        data["travel_time"] *= 3.0
    other = dataclasses.replace(net, road=slower)
    assert len(calls) == 2
    np.testing.assert_allclose(other.csr.toarray(), 3.0 * net.csr.toarray())
    np.testing.assert_array_equal(other.csr.toarray(), real(slower)[0].toarray())
