"""``uavhitch plan`` and ``network`` on a user's own roads and GTFS feed (real files)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from uavhitch.cli import main
from uavhitch.plan import read_plan
from uavhitch.scenario import build_network, load_scenario, make_scenario, save_scenario
from uavhitch.solver import solve
from uavhitch.verify import verify_plan

DATA = Path(__file__).resolve().parent / "data"
GRAPH = DATA / "graphml" / "coquimbo_lonlat.graphml"
FEED = DATA / "gtfs" / "coquimbo.zip"


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "plan.json"
    args = ["plan", "--graphml", str(GRAPH), "--gtfs", str(FEED), "--out", str(out)]
    args += ["--packages", "30", "--uavs", "4", "--json"]
    return args, out


def test_plan_on_unprojected_graphml_rides_the_feeds_routes(planned, capsys):
    args, out = planned
    assert main(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["violations"] == []
    plan = read_plan(out)
    assert verify_plan(plan) == []
    scheduled = {rid for rid, r in plan.routes.items() if r.departures is not None}
    assert scheduled == {"bus-1-0", "bus-1-1"}
    rides = [leg for u in plan.uavs for s in u.subtasks for leg in s.legs if leg.kind == "ride"]
    bus = [leg for leg in rides if leg.route in scheduled]
    assert bus, "the plan rides the feed's buses"
    for leg in bus:  # the timetable's wait (buses every 5 minutes: 150 s), not Stage I's
        route = plan.routes[leg.route]
        k = route.stops.index(leg.from_)
        assert leg.depart - leg.board == pytest.approx(route.wait[k])
        assert route.wait[k] == pytest.approx(150.0, abs=30.0)


def test_verifier_rechecks_timetable_waits(planned, tmp_path):
    _, out = planned
    data = json.loads(out.read_text())
    data["routes"]["bus-1-0"]["departures"] = data["routes"]["bus-1-0"]["departures"][::4]
    broken = tmp_path / "broken.json"
    broken.write_text(json.dumps(data))
    code = main(["verify", str(broken)])
    assert code == 1


def test_same_graph_in_feet_plans_the_same_flights(tmp_path, capsys):
    pyproj = pytest.importorskip("pyproj")
    import networkx as nx

    graph = nx.read_graphml(GRAPH)
    transformer = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:2263", always_xy=True)
    # EPSG:2263 is New York's state plane (US feet): far from Chile, but still a valid
    # conformal projection to convert from; uavhitch must get back the same metres
    for _, data in graph.nodes(data=True):
        x, y = transformer.transform(float(data["x"]), float(data["y"]))
        data["x"], data["y"] = str(x), str(y)
    graph.graph["crs"] = "EPSG:2263"
    feet = tmp_path / "feet.graphml"
    nx.write_graphml(graph, feet)
    results = []
    for path in (GRAPH, feet):
        out = tmp_path / f"{path.stem}.json"
        args = ["plan", "--graphml", str(path), "--out", str(out), "--packages", "20"]
        assert main([*args, "--uavs", "3", "--json"]) == 0
        results.append(json.loads(capsys.readouterr().out))
    a, b = results
    assert b["flight_time_s"] == pytest.approx(a["flight_time_s"], rel=0.01)
    assert b["makespan_s"] == pytest.approx(a["makespan_s"], rel=0.01)


def test_plan_from_osm_bz2_and_wrong_flag(tmp_path, capsys):
    osm = DATA / "osm" / "West-Oakland.osm.bz2"
    out = tmp_path / "plan.json"
    args = ["plan", "--osm", str(osm), "--out", str(out), "--interchanges", "4"]
    assert main([*args, "--routes", "3", "--packages", "5", "--uavs", "2", "--depots", "1"]) == 0
    assert "verified    valid" in capsys.readouterr().out
    assert main(["plan", "--graphml", str(DATA / "osm" / "munich_small.osm")]) == 2
    assert "--osm" in capsys.readouterr().err


def test_network_reports_sampled_and_transit_interchanges(capsys):
    args = ["network", "--graphml", str(GRAPH), "--gtfs", str(FEED), "--json"]
    assert main(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["interchanges_sampled"] == 60
    assert summary["interchanges_from_stops"] == summary["interchanges"] - 60 > 0
    assert summary["transit"]["gtfs"]["window"] == "07:00-10:00"
    assert summary["scheduled_routes"] == 2
    assert main(["network", "--graphml", str(GRAPH), "--gtfs", str(FEED)]) == 0
    text = capsys.readouterr().out
    assert "60 sampled or given" in text and "waits: timetable" in text
    assert main(["network", "--gtfs-date", "2024-01-01"]) == 2
    assert "needs --gtfs" in capsys.readouterr().err


def test_scenario_with_a_feed_saves_and_loads_back_to_the_same_plan(tmp_path):
    network = build_network(
        graphml=GRAPH, gtfs=FEED, n_interchanges=20, n_routes=10, use_cache=False
    )
    scenario = make_scenario(network, n_depots=2, n_packages=12, n_uavs=3, seed=4)
    path = tmp_path / "sub" / "mine.toml"
    path.parent.mkdir()
    save_scenario(scenario, path)
    text = path.read_text()
    assert "gtfs_date" in text and "../" in text  # defaults resolved, paths relative
    again = load_scenario(path, use_cache=False)
    first = solve(scenario).plan.to_json()
    assert solve(again).plan.to_json() == first


def test_stops_far_from_roads_are_skipped_counted_and_named(capsys):
    network = build_network(
        graphml=GRAPH, gtfs=FEED, max_bus_snap_m=15.0, n_interchanges=10, n_routes=5
    )
    transit = network.transit
    assert transit is not None
    assert transit.stops_far + transit.stops_snapped == 78  # every stop of the feed
    assert transit.stops_far > 0 and transit.patterns_kept == 2
    bus = [r for r in network.routes if r.kind == "bus"]
    assert all(len(r.stops) >= 2 and r.scheduled for r in bus)
    args = ["network", "--graphml", str(GRAPH), "--gtfs", str(FEED), "--max-bus-snap-m", "15"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert f"{transit.stops_far} far from every road skipped (> 15 m" in out
    assert transit.far_examples[0] in out


def test_network_on_an_in_memory_graph_saves_its_roads_and_loads_back(tmp_path):
    from uavhitch.network import build_multimodal_network, read_graphml
    from uavhitch.scenario import scenario_to_dict

    graph = read_graphml(DATA / "graphml" / "seoul_gwanak.graphml")  # lon/lat, in memory
    network = build_multimodal_network(graph, n_interchanges=12, n_routes=6, seed=3)
    scenario = make_scenario(network, n_depots=2, n_packages=8, n_uavs=2, seed=1)
    path = tmp_path / "seoul.toml"
    save_scenario(scenario, path)
    assert (tmp_path / "seoul-roads.graphml").is_file()
    again = load_scenario(path, use_cache=False)
    assert solve(again).plan.to_json() == solve(scenario).plan.to_json()
    odd = build_multimodal_network(graph, n_interchanges=12, n_routes=6, snap_m=50.0)
    with pytest.raises(Exception, match="snap_m"):
        scenario_to_dict(make_scenario(odd, n_depots=1, n_packages=3, n_uavs=1))


def test_feed_options_with_a_scenario_file_are_refused(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    scenario.write_text("seed = 0\n")
    assert main(["plan", "--scenario", str(scenario), "--gtfs", str(FEED)]) == 2
    err = capsys.readouterr().err
    assert "cannot be combined with --scenario" in err and "[network]" in err
    assert main(["plan", "--scenario", str(scenario), "--bus-wait", "stage1"]) == 2
    assert "--bus-wait cannot be combined" in capsys.readouterr().err
    assert main(["network", "--gtfs", str(FEED), "--gtfs-date", "1999-01-01"]) == 2
    assert "the calendar covers 20" in capsys.readouterr().err
