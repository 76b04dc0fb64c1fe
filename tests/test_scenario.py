import dataclasses

import numpy as np
import pytest
import tomli_w

from uavhitch.errors import InvalidScenarioError
from uavhitch.network import build_multimodal_network, load_city
from uavhitch.pricing import PricingParams, waiting_time_seconds
from uavhitch.scenario import (
    Scenario,
    UavParams,
    build_network,
    load_packages_csv,
    load_scenario,
    make_scenario,
    save_scenario,
    scenario_to_dict,
)


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("UAVHITCH_CACHE", str(tmp_path_factory.getbasetemp() / "uavhitch-cache"))


@pytest.fixture(scope="module")
def network():
    return build_network("coquimbo", n_interchanges=30, n_routes=20, seed=1, use_cache=False)


def test_build_network_one_call(network):
    assert network.city == "coquimbo"
    assert network.road.number_of_nodes() == 1226
    assert len([r for r in network.routes if r.kind == "road"]) == 20
    assert network.options["city"] == "coquimbo"
    assert network.options["n_interchanges"] == 30


def test_make_scenario_places_on_road_nodes(network):
    s = make_scenario(network, n_depots=4, n_packages=25, n_uavs=3, seed=11)
    assert s.n_depots == 4 and s.n_packages == 25
    assert len(set(s.depot_nodes)) == 4
    assert len(set(s.package_nodes)) == 25
    assert not set(s.depot_nodes) & set(s.package_nodes)
    assert np.array_equal(s.depot_xy, network.node_xy(list(s.depot_nodes)))
    assert np.array_equal(s.package_xy, network.node_xy(list(s.package_nodes)))
    again = make_scenario(network, n_depots=4, n_packages=25, n_uavs=3, seed=11)
    other = make_scenario(network, n_depots=4, n_packages=25, n_uavs=3, seed=12)
    assert again.depot_nodes == s.depot_nodes and again.package_nodes == s.package_nodes
    assert other.package_nodes != s.package_nodes
    assert s.to_dict()["packages"] == 25
    assert "fleet" in s.summary() and "25 packages" in s.summary()


def test_scenario_pricing_recomputes_waits(network):
    pricing = PricingParams(b=3.0, slot_seconds=10.0)
    s = make_scenario(network, n_depots=1, n_packages=2, n_uavs=1, pricing=pricing)
    assert s.pricing == pricing and s.network.pricing == pricing
    assert np.array_equal(s.network.wait, waiting_time_seconds(network.alpha, pricing))
    assert not np.array_equal(s.network.wait, network.wait)


def test_uav_params_checked():
    for kwargs, field in [
        (dict(speed=-1.0), "uav.speed"),
        (dict(speed=0), "uav.speed"),
        (dict(speed="fast"), "uav.speed"),
        (dict(flight_budget=0.0), "uav.flight_budget"),
        (dict(flight_budget=float("inf")), "uav.flight_budget"),
        (dict(budget_mode="both"), "uav.budget_mode"),
    ]:
        with pytest.raises(InvalidScenarioError, match=field):
            UavParams(**kwargs)


def test_scenario_checked(network):
    s = make_scenario(network, n_depots=2, n_packages=3, n_uavs=2)
    for changes, field in [
        (dict(capacity=0), "fleet.capacity"),
        (dict(n_uavs=0), "fleet.n_uavs"),
        (dict(n_uavs=1.5), "fleet.n_uavs"),
        (dict(depot_nodes=("nowhere", s.depot_nodes[1])), "depots.nodes"),
        (dict(package_xy=np.zeros((2, 2))), "packages.xy"),
        (dict(depot_nodes=(), depot_xy=np.zeros((0, 2))), "depots"),
        (dict(seed=-1), "seed"),
    ]:
        with pytest.raises(InvalidScenarioError, match=field):
            dataclasses.replace(s, **changes)
    with pytest.raises(InvalidScenarioError, match="n_depots"):
        make_scenario(network, n_depots=0, n_packages=3, n_uavs=1)


def assert_same(a: Scenario, b: Scenario) -> None:
    assert a.depot_nodes == b.depot_nodes
    assert a.package_nodes == b.package_nodes
    assert np.array_equal(a.depot_xy, b.depot_xy)
    assert np.array_equal(a.package_xy, b.package_xy)
    assert (a.n_uavs, a.capacity, a.uav, a.pricing, a.seed) == (
        b.n_uavs,
        b.capacity,
        b.uav,
        b.pricing,
        b.seed,
    )
    assert a.network.interchange_nodes == b.network.interchange_nodes
    assert a.network.routes == b.network.routes
    assert np.array_equal(a.network.wait, b.network.wait)


def test_toml_round_trip(network, tmp_path):
    s = make_scenario(
        network,
        n_depots=3,
        n_packages=8,
        n_uavs=2,
        capacity=2,
        uav=UavParams(speed=12.0, flight_budget=900.0, budget_mode="round_trip"),
        pricing=PricingParams(rho=0.8),
        seed=5,
    )
    path = tmp_path / "s.toml"
    save_scenario(s, path)
    back = load_scenario(path)
    assert_same(s, back)
    # exact package positions off the nodes survive too
    off = dataclasses.replace(s, package_xy=s.package_xy + 7.25)
    save_scenario(off, path)
    assert_same(off, load_scenario(path))


def test_toml_with_lonlat_and_csv(network, tmp_path):
    road = network.road
    nodes = sorted(road.nodes)[:4]
    lonlat = [[road.nodes[n]["lon"] + 1e-5, road.nodes[n]["lat"]] for n in nodes]
    (tmp_path / "p.csv").write_text(
        "name,Lat,Lon\n" + "".join(f"p{i},{lat},{lon}\n" for i, (lon, lat) in enumerate(lonlat))
    )
    data = {
        "seed": 0,
        "network": {"city": "coquimbo", "n_interchanges": 30, "n_routes": 20, "seed": 1},
        "depots": {"lonlat": lonlat[:2]},
        "packages": {"csv": "p.csv"},
        "fleet": {"n_uavs": 1},
    }
    path = tmp_path / "s.toml"
    path.write_text(tomli_w.dumps(data))
    s = load_scenario(path)
    assert s.depot_nodes == tuple(nodes[:2])
    assert s.package_nodes == tuple(nodes)
    # the exact point is kept: 1e-5 degree of longitude is about 0.96 m east
    shift = s.package_xy - network.node_xy(nodes)
    assert np.all((shift[:, 0] > 0.9) & (shift[:, 0] < 1.0))
    save_scenario(s, tmp_path / "again.toml")
    assert_same(s, load_scenario(tmp_path / "again.toml"))


BASE = {
    "network": {"city": "coquimbo", "n_interchanges": 10, "n_routes": 3},
    "depots": {"nodes": []},
    "packages": {"nodes": []},
    "fleet": {"n_uavs": 1},
}


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (lambda d: d.update(colour="red"), "unknown top-level key"),
        (lambda d: d["network"].update(zoom=3), "network: unknown key"),
        (lambda d: d.update(uav={"speed": -3.0}), "uav.speed"),
        (lambda d: d.update(uav={"speed": "fast"}), "uav.speed"),
        (lambda d: d.update(uav={"budget_mode": "twice"}), "uav.budget_mode"),
        (lambda d: d.update(uav={"wings": 4}), "uav: unknown key"),
        (lambda d: d["fleet"].update(capacity=0), "fleet.capacity"),
        (lambda d: d["fleet"].update(n_uavs="two"), "fleet.n_uavs"),
        (lambda d: d.pop("fleet"), r"fleet: missing table"),
        (lambda d: d["network"].update(graphml="x.graphml"), "exactly one of city, graphml, osm"),
        (lambda d: d["network"].update(n_interchanges="many"), "network.n_interchanges"),
        (lambda d: d["network"].update(n_routes=-1), "network.n_routes"),
        (lambda d: d["network"].update(bus_times="never"), "network.bus_times"),
        (lambda d: d["network"].update(city="atlantis"), "network: unknown city"),
        (lambda d: d.update(pricing={"rho": 1.5}), "pricing"),
        (lambda d: d.update(pricing={"colour": 1}), "pricing"),
        (lambda d: d.update(depots={"nodes": ["nowhere"]}), "depots.nodes"),
        (lambda d: d.update(depots={"lonlat": [[0.0, 0.0]]}), "depots.lonlat"),
        (lambda d: d.update(depots={"lonlat": [[500.0, 0.0]]}), "depots.lonlat"),
        (lambda d: d.update(packages={"nodes": [1], "csv": "x.csv"}), "packages: give exactly one"),
        (lambda d: d.update(seed=-2), "seed"),
        (lambda d: d.update(network=[1, 2]), "network: must be a table"),
    ],
)
def test_toml_errors_name_the_field(tmp_path, change, field):
    nodes = sorted(load_city("coquimbo").road.nodes)
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in BASE.items()}
    data["depots"] = {"nodes": nodes[:1]}
    data["packages"] = {"nodes": nodes[1:3]}
    change(data)
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(data))
    with pytest.raises(InvalidScenarioError, match=field):
        load_scenario(path)


def test_toml_syntax_error_and_missing_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[network\ncity = ")
    with pytest.raises(InvalidScenarioError, match="not valid TOML"):
        load_scenario(path)
    with pytest.raises(InvalidScenarioError, match="cannot read"):
        load_scenario(tmp_path / "absent.toml")


def test_csv_snapping(network, tmp_path):
    road = network.road
    nodes = sorted(road.nodes)[10:13]
    rows = [(road.nodes[n]["lon"], road.nodes[n]["lat"] + 2e-5) for n in nodes]
    path = tmp_path / "p.csv"
    path.write_text("longitude,latitude\n" + "".join(f"{a},{b}\n" for a, b in rows))
    snapped, xy = load_packages_csv(path, network)
    assert snapped == tuple(nodes)
    assert np.all(np.hypot(*(xy - network.node_xy(nodes)).T) < 3.0)
    # a point 0.1 degree (about 11 km) out at sea, in row 3 of the file
    far = [*rows[:1], (rows[1][0] - 0.1, rows[1][1]), *rows[2:]]
    path.write_text("lon,lat\n" + "".join(f"{a},{b}\n" for a, b in far))
    with pytest.raises(
        InvalidScenarioError, match=r"1 point\(s\) farther than max_snap_m=500 m.*row 3"
    ):
        load_packages_csv(path, network)
    snapped_far, _ = load_packages_csv(path, network, max_snap_m=20000.0)
    assert len(snapped_far) == 3
    path.write_text("lon,lat\n-71.3,-29.9\nabc,-29.9\n")
    with pytest.raises(InvalidScenarioError, match=r"rows \[3\]"):
        load_packages_csv(path, network)
    path.write_text("x,y\n1,2\n")
    with pytest.raises(InvalidScenarioError, match="'lon' and 'lat'"):
        load_packages_csv(path, network)


def test_network_built_in_python_saves_and_loads_back(tmp_path):
    # on a bundled city: the file names the city
    net = build_multimodal_network(load_city("coquimbo"), n_interchanges=5, n_routes=2)
    s = make_scenario(net, n_depots=1, n_packages=3, n_uavs=1)
    assert scenario_to_dict(s)["network"]["city"] == "coquimbo"
    save_scenario(s, tmp_path / "city.toml")
    again = load_scenario(tmp_path / "city.toml")
    assert again.network.interchange_nodes == net.interchange_nodes
    assert [r.stops for r in again.network.routes] == [r.stops for r in net.routes]
    # on a graph in memory: only save_scenario can (it writes the graph beside the file)
    raw = build_multimodal_network(load_city("coquimbo").road, n_interchanges=5, n_routes=2)
    s = make_scenario(raw, n_depots=1, n_packages=3, n_uavs=1)
    with pytest.raises(InvalidScenarioError, match="in-memory"):
        scenario_to_dict(s)
    save_scenario(s, tmp_path / "graph.toml")
    assert (tmp_path / "graph-roads.graphml").is_file()
    assert load_scenario(tmp_path / "graph.toml").network.interchange_nodes == (
        raw.interchange_nodes
    )


def test_graphml_scenario(tmp_path):
    import networkx as nx

    road = load_city("coquimbo").road
    nx.write_graphml(road, tmp_path / "city.graphml")
    net = build_network(graphml=tmp_path / "city.graphml", n_interchanges=8, n_routes=4)
    s = make_scenario(net, n_depots=1, n_packages=2, n_uavs=1)
    save_scenario(s, tmp_path / "s.toml")
    assert_same(s, load_scenario(tmp_path / "s.toml"))
