import json

import networkx as nx
import pytest

from uavhitch.cli import main


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("UAVHITCH_CACHE", str(tmp_path_factory.getbasetemp() / "uavhitch-cache"))


def test_json_summary(capsys):
    assert main(["network", "--json", "--interchanges", "20", "--routes", "10", "--seed", "3"]) == 0
    out = capsys.readouterr().out
    summary = json.loads(out)  # exactly one JSON object
    assert summary["city"] == "coquimbo"
    assert summary["nodes"] == 1226
    assert summary["edges"] > 2000
    assert summary["interchanges"] >= 20
    assert summary["routes"] == 12  # 10 road + 2 bus
    lon0, lat0, lon1, lat1 = summary["bbox_lonlat"]
    assert -71.36 < lon0 < lon1 < -71.15 and -30.09 < lat0 < lat1 < -29.82
    assert summary["mean_wait_s"] > 0


def test_text_summary_and_plot(capsys, tmp_path):
    png = tmp_path / "net.png"
    assert main(["network", "--routes", "5", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "1226 nodes" in out and "interchanges" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 20_000


def test_graphml_input(capsys, tmp_path):
    graph = nx.MultiDiGraph(name="square")
    for i, (x, y) in enumerate([(0, 0), (100, 0), (100, 100), (0, 100)]):
        graph.add_node(i, x=float(x), y=float(y))
    for i in range(4):
        for u, v in ((i, (i + 1) % 4), ((i + 1) % 4, i)):
            graph.add_edge(u, v, length=100.0, speed_kph=36.0)
    path = tmp_path / "square.graphml"
    nx.write_graphml(graph, path)
    assert (
        main(["network", "--graphml", str(path), "--interchanges", "3", "--routes", "2", "--json"])
        == 0
    )
    summary = json.loads(capsys.readouterr().out)
    assert (summary["city"], summary["nodes"], summary["edges"]) == ("square", 4, 8)
    assert summary["bbox_lonlat"] is None


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("not xml at all", "not a readable GraphML"),
        (None, "lack attribute 'length'"),
        ("badcrs", "EPSG:999999"),  # named whether pyproj is installed or not
    ],
)
def test_broken_graphml_exits_cleanly(capsys, tmp_path, content, message):
    path = tmp_path / "broken.graphml"
    if content is None or content == "badcrs":
        graph = nx.MultiDiGraph(crs="EPSG:999999") if content == "badcrs" else nx.MultiDiGraph()
        graph.add_node(0, x=-71.25, y=-29.95)
        graph.add_node(1, x=-71.24, y=-29.95)
        if content is None:
            graph.add_edge(0, 1, travel_time=10.0)
        else:
            graph.add_edge(0, 1, length=965.0, travel_time=60.0)
        nx.write_graphml(graph, path)
    else:
        path.write_text(content)
    assert main(["network", "--graphml", str(path)]) == 2
    captured = capsys.readouterr()
    assert message in captured.err
    assert "Traceback" not in captured.err
    assert captured.err.startswith("uavhitch network: error:")


def test_missing_file_and_bad_counts(capsys, tmp_path):
    assert main(["network", "--graphml", str(tmp_path / "nope.graphml")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["network", "--interchanges", "0"]) == 2
    assert "--interchanges" in capsys.readouterr().err


def test_osm_input(capsys, tmp_path):
    path = tmp_path / "tiny.osm"
    path.write_text(
        "<osm>"
        "<node id='1' lat='-29.95' lon='-71.25'/><node id='2' lat='-29.95' lon='-71.249'/>"
        "<node id='3' lat='-29.95' lon='-71.248'/><node id='4' lat='-29.949' lon='-71.249'/>"
        "<way id='9'><nd ref='1'/><nd ref='2'/><nd ref='3'/><tag k='highway' v='primary'/></way>"
        "<way id='8'><nd ref='2'/><nd ref='4'/><tag k='highway' v='residential'/></way></osm>"
    )
    assert (
        main(["network", "--osm", str(path), "--interchanges", "2", "--routes", "1", "--json"]) == 0
    )
    summary = json.loads(capsys.readouterr().out)
    assert (summary["nodes"], summary["edges"]) == (4, 6)
    assert summary["bbox_lonlat"] == pytest.approx([-71.25, -29.95, -71.248, -29.949])


def test_dropped_nodes_are_reported(capsys, tmp_path):
    graph = nx.MultiDiGraph(name="spur")
    for i, (x, y) in enumerate([(0, 0), (100, 0), (100, 100), (0, 100), (300, 0)]):
        graph.add_node(i, x=float(x), y=float(y))
    for i in range(4):
        for u, v in ((i, (i + 1) % 4), ((i + 1) % 4, i)):
            graph.add_edge(u, v, length=100.0, speed_kph=36.0)
    graph.add_edge(1, 4, length=200.0, speed_kph=36.0)  # one way out: not strongly connected
    path = tmp_path / "spur.graphml"
    nx.write_graphml(graph, path)
    assert main(["network", "--graphml", str(path), "--interchanges", "2", "--routes", "1"]) == 0
    assert "1 nodes outside the largest strong part dropped" in capsys.readouterr().out
