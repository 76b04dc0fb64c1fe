"""A bad scenario (file or value) reports every problem at once, each naming its field."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import tomli_w

from uavhitch.cli import main
from uavhitch.errors import InvalidScenarioError
from uavhitch.network import load_city
from uavhitch.scenario import Scenario, UavParams, build_network, load_scenario, make_scenario


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("UAVHITCH_CACHE", str(tmp_path_factory.getbasetemp() / "uavhitch-cache"))


@pytest.fixture(scope="module")
def nodes():
    return sorted(load_city("coquimbo").road.nodes)


def _good(nodes: list) -> dict:
    return {
        "seed": 3,
        "network": {"city": "coquimbo", "n_interchanges": 10, "n_routes": 3},
        "depots": {"nodes": nodes[:1]},
        "packages": {"nodes": nodes[1:3]},
        "fleet": {"n_uavs": 2},
    }


def _problems(tmp_path, data: dict) -> tuple[str, ...]:
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(data))
    with pytest.raises(InvalidScenarioError) as info:
        load_scenario(path)
    return info.value.problems


def test_the_good_file_loads(tmp_path, nodes):
    path = tmp_path / "good.toml"
    path.write_text(tomli_w.dumps(_good(nodes)))
    s = load_scenario(path)
    assert s.depot_nodes == tuple(nodes[:1]) and s.package_nodes == tuple(nodes[1:3])
    assert s.n_uavs == 2 and s.seed == 3


def test_every_table_problem_is_listed(tmp_path, nodes):
    data = _good(nodes)
    data["colour"] = "red"
    data["seed"] = -1
    data["network"].update(n_routes=-1, zoom=3)
    data["uav"] = {"speed": -3.0, "budget_mode": "twice", "flight_budget": 600.0}
    data["fleet"] = {"n_uavs": "two", "capacity": 0}
    data["pricing"] = {"rho": 1.5, "b": -1.0}
    data["depots"] = {"nodes": [1], "lonlat": [[0.0, 0.0]]}
    data["packages"] = {"nodes": [], "max_snap_m": 0}
    problems = _problems(tmp_path, data)
    assert problems == (
        "unknown top-level key(s) colour",
        "seed: must be >= 0, got -1",
        "network: unknown key(s) zoom",
        "network.n_routes: must be >= 0, got -1",
        "pricing: rho must be in (0, 1), got 1.5",
        "pricing: b must be > 0, got -1.0",
        "uav.speed: must be a finite number > 0, got -3.0",
        "uav.budget_mode: must be 'per_leg' or 'round_trip', got 'twice'",
        "fleet.n_uavs: must be an integer, got 'two'",
        "fleet.capacity: must be >= 1, got 0",
        "depots: give exactly one of nodes, lonlat",
        "packages.nodes: must be a non-empty list of road node ids",
        "packages.max_snap_m: must be a finite number > 0, got 0",
    )


def test_placement_problems_come_with_the_table_problems(tmp_path, nodes):
    data = _good(nodes)
    data["uav"] = {"flight_budget": -1.0}
    data["depots"] = {"nodes": ["nowhere", nodes[0], "elsewhere"]}
    # one point 0.1 degree (about 11 km) out at sea, one on land
    road = load_city("coquimbo").road
    lon, lat = road.nodes[nodes[5]]["lon"], road.nodes[nodes[5]]["lat"]
    data["packages"] = {"lonlat": [[lon, lat], [lon - 0.1, lat]], "xy": [[0.0, 0.0]]}
    problems = _problems(tmp_path, data)
    assert len(problems) == 4
    assert problems[0] == "uav.flight_budget: must be a finite number > 0, got -1.0"
    assert problems[1] == "depots.nodes: not road nodes of the network: ['nowhere', 'elsewhere']"
    assert problems[2].startswith(
        "packages.lonlat: 1 point(s) farther than max_snap_m=500 m from every road node: #1"
    )
    assert problems[3] == "packages.xy: need 2 [x, y] pairs"


def test_csv_and_network_problems_together(tmp_path, nodes):
    (tmp_path / "p.csv").write_text("lon,lat\n-71.3,-29.9\nabc,-29.9\n")
    data = _good(nodes)
    data["packages"] = {"csv": "p.csv"}
    data["depots"] = {"nodes": [nodes[0], "nowhere"]}
    data["fleet"]["capacity"] = 0
    problems = _problems(tmp_path, data)
    assert problems == (
        "fleet.capacity: must be >= 1, got 0",
        "depots.nodes: not road nodes of the network: ['nowhere']",
        f"{tmp_path / 'p.csv'}: rows [3] have no valid numeric lon/lat",
    )
    # an unsound [network] stops the second pass: only the tables are reported
    data["network"] = {"city": "atlantis", "graphml": "x.graphml"}
    assert _problems(tmp_path, data) == (
        "network: give exactly one of city, graphml, osm",
        "fleet.capacity: must be >= 1, got 0",
    )


def test_the_message_lists_them_and_names_the_file(tmp_path, nodes):
    data = _good(nodes)
    data["uav"] = {"speed": 0}
    data["fleet"]["capacity"] = 0
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(data))
    with pytest.raises(InvalidScenarioError) as info:
        load_scenario(path)
    assert str(info.value) == (
        f"{path}: invalid scenario (2 problems):\n"
        "  - uav.speed: must be a finite number > 0, got 0\n"
        "  - fleet.capacity: must be >= 1, got 0"
    )
    # with one problem the message is that problem alone
    data["fleet"]["capacity"] = 1
    path.write_text(tomli_w.dumps(data))
    with pytest.raises(InvalidScenarioError) as info:
        load_scenario(path)
    assert str(info.value) == "uav.speed: must be a finite number > 0, got 0"
    assert info.value.problems == ("uav.speed: must be a finite number > 0, got 0",)


def test_cli_prints_every_problem_and_exits_2(tmp_path, nodes, capsys):
    data = _good(nodes)
    data["uav"] = {"speed": -1.0}
    data["depots"] = {"nodes": ["nowhere"]}
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(data))
    assert main(["plan", "--scenario", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"uavhitch plan: error: {path}: invalid scenario (2 problems):")
    assert "  - uav.speed: must be a finite number > 0, got -1.0" in err
    assert "  - depots.nodes: not road nodes of the network: ['nowhere']" in err
    assert "Traceback" not in err


def test_scenario_value_lists_every_problem():
    net = build_network("coquimbo", n_interchanges=5, n_routes=2, seed=1)
    good = make_scenario(net, n_depots=1, n_packages=2, n_uavs=1)
    with pytest.raises(InvalidScenarioError) as info:
        Scenario(
            network=net,
            depot_nodes=("nowhere",),
            depot_xy=np.zeros((2, 2)),
            package_nodes=(),
            package_xy=np.zeros((0, 2)),
            n_uavs=0,
            uav=good.uav,
            capacity=1,
            pricing=good.pricing,
            seed=-1,
        )
    assert info.value.problems == (
        "depots.xy: need 1 finite (x, y) rows, got shape (2, 2)",
        "depots.nodes: not road nodes: ['nowhere']",
        "packages: at least one package is needed",
        "fleet.n_uavs: must be >= 1, got 0",
        "seed: must be >= 0, got -1",
    )
    with pytest.raises(InvalidScenarioError) as info:
        UavParams(speed=float("nan"), flight_budget="long", budget_mode="never")
    assert [p.split(":")[0] for p in info.value.problems] == [
        "uav.speed",
        "uav.flight_budget",
        "uav.budget_mode",
    ]


def test_error_survives_pickling():
    # runs on a Dask worker come back pickled: the message must survive
    exc = InvalidScenarioError("a: bad", "b: worse", source="f.toml")
    again = pickle.loads(pickle.dumps(exc))
    assert str(again) == str(exc)
    assert isinstance(again, InvalidScenarioError)
    with pytest.raises(TypeError):
        InvalidScenarioError()
