"""The checked-in example scenario, and a user's own city from a GraphML file."""

from __future__ import annotations

import json
from pathlib import Path

import networkx as nx
import pytest

from uavhitch.cli import main
from uavhitch.network.cities import load_city
from uavhitch.scenario import load_scenario
from uavhitch.verify import verify_plan

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_example_scenario_loads_with_snapped_addresses() -> None:
    scenario = load_scenario(EXAMPLES / "coquimbo.toml")
    assert scenario.n_depots == 3
    assert scenario.n_packages == 20
    assert scenario.n_uavs == 6
    assert scenario.uav.flight_budget == 600.0
    assert scenario.seed == 7


def test_example_scenario_plans_valid(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "plan.json"
    code = main(
        ["plan", "--scenario", str(EXAMPLES / "coquimbo.toml"), "--out", str(out), "--json"]
    )
    summary = json.loads(capsys.readouterr().out)
    assert code == 0
    assert summary["delivered"] + summary["failed"] == 20
    assert summary["delivered"] >= 15
    assert verify_plan(out) == []


def test_own_city_from_graphml(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # a user's OSMnx-style graph saved as GraphML: here the bundled main roads
    road = load_city("coquimbo").road
    graph = nx.MultiDiGraph(road)
    for _, data in graph.nodes(data=True):  # GraphML holds only scalar attributes
        for key in [k for k, v in data.items() if isinstance(v, (list, dict, tuple))]:
            del data[key]
    for _, _, data in graph.edges(data=True):
        for key in [k for k, v in data.items() if isinstance(v, (list, dict, tuple))]:
            del data[key]
    path = tmp_path / "city.graphml"
    nx.write_graphml(graph, path)
    out = tmp_path / "plan.json"
    args = ["plan", "--graphml", str(path), "--packages", "12", "--uavs", "3", "--depots", "2"]
    code = main([*args, "--interchanges", "20", "--routes", "10", "--out", str(out), "--json"])
    summary = json.loads(capsys.readouterr().out)
    assert code == 0
    assert summary["city"] == "city"
    assert summary["delivered"] + summary["failed"] == 12
    assert summary["delivered"] > 0
    assert verify_plan(out) == []


def test_own_city_example_rides_the_feeds_buses(tmp_path: Path) -> None:
    from uavhitch.plan import read_plan
    from uavhitch.solver import solve

    scenario = load_scenario(EXAMPLES / "own_city.toml")
    assert scenario.network.transit is not None
    assert scenario.network.transit.gtfs is not None
    assert scenario.network.transit.gtfs.service_date == "2015-12-29"
    plan = solve(scenario).plan
    assert verify_plan(plan) == []
    rides = [
        leg.route for u in plan.uavs for s in u.subtasks for leg in s.legs if leg.kind == "ride"
    ]
    assert any(plan.routes[r].departures is not None for r in rides)
    out = tmp_path / "plan.json"
    out.write_text(plan.to_json())
    assert read_plan(out).routes.keys() == plan.routes.keys()


def test_example_day_plans_online_with_its_release_times(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario = load_scenario(EXAMPLES / "coquimbo_day.toml")
    day = load_scenario(EXAMPLES / "coquimbo.toml")
    assert scenario.package_nodes == day.package_nodes  # the same addresses
    assert scenario.package_release is not None
    assert scenario.package_release[:3].tolist() == [0.0, 0.0, 180.0]  # 08:00, 08:00, 08:03
    assert scenario.package_release[-1] == 8 * 3600 + 20 * 60  # 16:20
    out = tmp_path / "day.json"
    args = ["plan", "--scenario", str(EXAMPLES / "coquimbo_day.toml"), "--online"]
    assert main([*args, "--horizon", "8h", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["releases"] == "scenario"
    assert summary["online"]["released_after_horizon"] == 1
    plan = json.loads(out.read_text())
    assert verify_plan(plan) == []
    reasons = {f["package"]: f["reason"] for f in plan["failed"]}
    assert reasons["g19"].startswith("released after the horizon")
    # every delivery is later than its release by at least the fastest passage time
    on, off = summary["online"], summary["offline"]
    bound = on["lower_bound_mean_release_to_delivery_s"]
    assert min(on["mean_release_to_delivery_s"], off["mean_release_to_delivery_s"]) >= bound - 1e-6
    served = {s["package"]: s["start"] for u in plan["uavs"] for s in u["subtasks"]}
    release = {nid: n["release"] for nid, n in plan["nodes"].items() if n["kind"] == "package"}
    assert all(start >= release[g] for g, start in served.items() if g in release)
