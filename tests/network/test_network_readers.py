import math
import textwrap

import networkx as nx
import pytest
from network_helpers import grid_graph

from uavhitch.errors import InvalidGraphError, InvalidInputError
from uavhitch.network import (
    build_multimodal_network,
    prepare_road_graph,
    read_graphml,
    read_osm_xml,
)


def write_text_graphml(graph, path):
    """Write with every attribute as text, the way many tools store GraphML."""
    copy = nx.MultiDiGraph()
    copy.graph.update({k: str(v) for k, v in graph.graph.items()})
    for n, d in graph.nodes(data=True):
        copy.add_node(n, **{k: str(v) for k, v in d.items()})
    for u, v, d in graph.edges(data=True):
        copy.add_edge(u, v, **{k: str(v) for k, v in d.items()})
    nx.write_graphml(copy, path)


def test_graphml_round_trip_of_the_city(coquimbo, tmp_path):
    path = tmp_path / "coquimbo.graphml"
    write_text_graphml(coquimbo.road, path)
    graph = read_graphml(path)
    assert set(graph.nodes) == set(coquimbo.road.nodes)  # int ids back
    node = next(iter(coquimbo.road.nodes))
    assert graph.nodes[node]["x"] == pytest.approx(coquimbo.road.nodes[node]["x"])
    assert graph.graph["crs"] == "EPSG:32719"
    net = build_multimodal_network(graph, n_interchanges=10, n_routes=5)
    assert net.road.number_of_nodes() == coquimbo.road.number_of_nodes()
    assert net.city == "coquimbo"


def test_broken_graphml_files(tmp_path):
    not_xml = tmp_path / "a.graphml"
    not_xml.write_text("this is not xml")
    with pytest.raises(InvalidGraphError, match="not a readable GraphML"):
        read_graphml(not_xml)
    with pytest.raises(InvalidInputError, match="no such file"):
        read_graphml(tmp_path / "missing.graphml")
    graph = grid_graph(3)
    del graph.edges[0, 1, 0]["length"]
    graph.nodes[4]["y"] = float("nan")
    path = tmp_path / "b.graphml"
    write_text_graphml(graph, path)
    with pytest.raises(InvalidGraphError) as info:
        prepare_road_graph(read_graphml(path))
    assert len(info.value.problems) == 2
    # an undirected street graph (osmnx.convert.to_undirected) is driven both ways
    undirected = tmp_path / "c.graphml"
    one_way = nx.Graph(grid_graph(2))
    nx.write_graphml(one_way, undirected)
    prepared, _ = prepare_road_graph(read_graphml(undirected))
    assert prepared.is_directed()
    assert prepared.number_of_edges() == 2 * one_way.number_of_edges()


OSM = textwrap.dedent(
    """\
    <?xml version="1.0" encoding="UTF-8"?>
    <osm version="0.6">
      <node id="1" lat="-29.9500" lon="-71.2500"/>
      <node id="2" lat="-29.9500" lon="-71.2490"/>
      <node id="3" lat="-29.9500" lon="-71.2480"/>
      <node id="4" lat="-29.9490" lon="-71.2480"/>
      <node id="5" lat="-29.9490" lon="-71.2500"/>
      <node id="6" lat="-29.9480" lon="-71.2500"/>
      <way id="10">
        <nd ref="1"/><nd ref="2"/><nd ref="3"/>
        <tag k="highway" v="primary"/>
      </way>
      <way id="11">
        <nd ref="3"/><nd ref="4"/>
        <tag k="highway" v="secondary_link"/><tag k="oneway" v="yes"/><tag k="maxspeed" v="20 mph"/>
      </way>
      <way id="12">
        <nd ref="5"/><nd ref="4"/>
        <tag k="highway" v="tertiary"/><tag k="oneway" v="-1"/>
      </way>
      <way id="13">
        <nd ref="5"/><nd ref="1"/>
        <tag k="highway" v="residential"/><tag k="maxspeed" v="50"/>
      </way>
      <way id="14">
        <nd ref="5"/><nd ref="6"/>
        <tag k="highway" v="footway"/>
      </way>
    </osm>
    """
)


def test_osm_xml(tmp_path):
    path = tmp_path / "tiny.osm"
    path.write_text(OSM)
    graph = read_osm_xml(path, simplify=False)
    assert graph.graph["crs"] == "EPSG:32719"
    assert 6 not in graph  # footway only
    assert sorted((u, v) for u, v in graph.edges()) == [
        (1, 2),
        (1, 5),
        (2, 1),
        (2, 3),
        (3, 2),
        (3, 4),
        (4, 5),
        (5, 1),
    ]
    edge = graph.edges[3, 4, 0]
    assert edge["highway"] == "secondary"
    assert edge["speed_kph"] == pytest.approx(20 * 1.609344)
    assert graph.edges[5, 1, 0]["speed_kph"] == 50.0
    assert graph.edges[1, 2, 0]["speed_kph"] == 50.0  # primary default
    # 0.001 degree of longitude at 29.95 S is about 96.4 m
    assert graph.edges[1, 2, 0]["length"] == pytest.approx(
        6371008.8 * math.radians(0.001) * math.cos(math.radians(29.95)), rel=1e-6
    )
    a, b = graph.nodes[1], graph.nodes[2]
    assert math.hypot(a["x"] - b["x"], a["y"] - b["y"]) == pytest.approx(96.4, abs=0.5)
    _prepared, report = prepare_road_graph(graph)
    assert report.nodes_dropped == 0
    simple = read_osm_xml(path)
    assert 2 not in simple  # interstitial node of way 10 removed
    assert simple.edges[1, 3, 0]["length"] == pytest.approx(
        graph.edges[1, 2, 0]["length"] + graph.edges[2, 3, 0]["length"]
    )


def test_broken_osm_files(tmp_path):
    bad = tmp_path / "bad.osm"
    bad.write_text(
        "<osm><way id='1'><nd ref='7'/><nd ref='8'/><tag k='highway' v='primary'/></way></osm>"
    )
    with pytest.raises(InvalidGraphError, match="way node"):
        read_osm_xml(bad)
    empty = tmp_path / "empty.osm"
    empty.write_text("<osm><node id='1' lat='0' lon='0'/></osm>")
    with pytest.raises(InvalidGraphError, match="no drivable highway"):
        read_osm_xml(empty)
    other = tmp_path / "other.osm"
    other.write_text("<html/>")
    with pytest.raises(InvalidGraphError, match="not <osm>"):
        read_osm_xml(other)
    broken = tmp_path / "broken.osm"
    broken.write_text("<osm><node")
    with pytest.raises(InvalidGraphError, match="not an OSM XML"):
        read_osm_xml(broken)
