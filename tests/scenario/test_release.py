"""Release times from a CSV column or a scenario field, and ``plan --online`` using them."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from hypothesis import given
from hypothesis import strategies as st

from uavhitch.cli import main
from uavhitch.errors import InvalidScenarioError
from uavhitch.network import load_city
from uavhitch.scenario import (
    build_network,
    load_release_csv,
    load_scenario,
    make_scenario,
    parse_clock,
    parse_release,
    save_scenario,
)
from uavhitch.verify import verify_plan


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("UAVHITCH_CACHE", str(tmp_path_factory.getbasetemp() / "uavhitch-cache"))


@pytest.fixture(scope="module")
def road():
    return load_city("coquimbo").road


@pytest.fixture(scope="module")
def nodes(road):
    return sorted(road.nodes)


def _scenario_dict(nodes: list, packages: dict) -> dict:
    return {
        "seed": 1,
        "network": {"city": "coquimbo", "n_interchanges": 20, "n_routes": 10},
        "depots": {"nodes": nodes[:2]},
        "packages": packages,
        "fleet": {"n_uavs": 3},
        "uav": {"speed": 15.0, "flight_budget": 1200.0},
    }


def _write(tmp_path: Path, data: dict, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(tomli_w.dumps(data))
    return path


def _csv(tmp_path: Path, road, nodes: list, releases: list[str], header: str = "release") -> Path:
    lines = [f"id,lon,lat,{header}"]
    for i, (n, r) in enumerate(zip(nodes, releases, strict=True)):
        lines.append(f"p{i},{road.nodes[n]['lon']},{road.nodes[n]['lat']},{r}")
    path = tmp_path / "packages.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


# ------------------------------------------------------------------ one value


@pytest.mark.parametrize(
    ("value", "expected"),
    [(0, 0.0), (90, 90.0), (5400.5, 5400.5), ("600", 600.0), (" 7.5 ", 7.5), (np.int64(3), 3.0)],
)
def test_numbers_are_seconds_from_the_start(value, expected) -> None:
    assert parse_release(value) == expected


def test_clock_times_are_relative_to_the_day_start() -> None:
    start = parse_clock("08:00")
    assert start == 8 * 3600
    assert parse_release("08:30", day_start=start) == 1800.0
    assert parse_release("08:00", day_start=start) == 0.0
    assert parse_release("14:05:30", day_start=start) == 6 * 3600 + 5 * 60 + 30
    assert parse_release("25:00", day_start=start) == 17 * 3600  # past midnight, as in GTFS


@pytest.mark.parametrize(
    ("value", "day_start", "message"),
    [
        ("08:30", None, "clock time '08:30' needs packages.day_start"),
        ("07:59", 8 * 3600.0, "is before the day start (08:00:00)"),
        ("nan", None, "must be a finite number of seconds, got 'nan'"),
        (math.nan, None, "must be a finite number of seconds, got nan"),
        ("inf", None, "must be a finite number of seconds"),
        (-1, None, "must be >= 0 s"),
        ("-0.5", None, "must be >= 0 s"),
        ("soon", None, "not a number of seconds nor a clock time HH:MM[:SS]: 'soon'"),
        ("", None, "is empty"),
        (True, None, "must be a number of seconds or a clock time, got True"),
        ([1], None, "must be a number of seconds or a clock time"),
        ("8:61", 0.0, "not a clock time HH:MM[:SS]"),
        ("48:00", 0.0, "not a clock time HH:MM[:SS] (hours 0-47)"),
        (2e9, None, "must be <= 1e+09 s"),
    ],
)
def test_bad_values_say_why(value, day_start, message) -> None:
    with pytest.raises(ValueError) as info:
        parse_release(value, day_start=day_start)
    assert message in str(info.value)


@given(st.integers(0, 47), st.integers(0, 59), st.integers(0, 59), st.integers(0, 47 * 3600))
def test_clock_minus_day_start(h: int, m: int, s: int, start: int) -> None:
    clock = f"{h:02d}:{m:02d}:{s:02d}"
    t = h * 3600 + m * 60 + s
    if t >= start:
        assert parse_release(clock, day_start=float(start)) == t - start
    else:
        with pytest.raises(ValueError, match="before the day start"):
            parse_release(clock, day_start=float(start))


# ------------------------------------------------------------------ CSV column


def test_csv_release_column(tmp_path, road, nodes) -> None:
    chosen = nodes[10:15]
    csv_path = _csv(tmp_path, road, chosen, ["0", "600", "08:45", "09:00:30", "3600.5"])
    data = _scenario_dict(nodes, {"csv": csv_path.name, "day_start": "08:00"})
    s = load_scenario(_write(tmp_path, data))
    assert s.package_nodes == tuple(chosen)  # each point snaps to its own road node
    np.testing.assert_array_equal(s.package_release, [0.0, 600.0, 2700.0, 3630.0, 3600.5])
    assert s.to_dict()["released_s"] == [0.0, 3630.0]
    assert "released" in s.summary()


def test_csv_without_the_column_has_no_releases(tmp_path, road, nodes) -> None:
    path = tmp_path / "p.csv"
    n = nodes[10]
    path.write_text(f"lon,lat\n{road.nodes[n]['lon']},{road.nodes[n]['lat']}\n")
    assert load_release_csv(path) is None
    s = load_scenario(_write(tmp_path, _scenario_dict(nodes, {"csv": "p.csv"})))
    assert s.package_release is None


def test_csv_reports_every_bad_cell_with_file_row_and_column(tmp_path, road, nodes) -> None:
    values = ["0", "nan", "-5", "soon", "", "08:30", "120"]
    csv_path = _csv(tmp_path, road, nodes[10:17], values, header="Release")
    data = _scenario_dict(nodes, {"csv": csv_path.name})
    data["fleet"]["capacity"] = 0  # a table problem is reported with them
    with pytest.raises(InvalidScenarioError) as info:
        load_scenario(_write(tmp_path, data))
    where = f"{csv_path}: row"
    assert info.value.problems == (
        "fleet.capacity: must be >= 1, got 0",
        f"{where} 3, column 'Release': must be a finite number of seconds, got 'nan'",
        f"{where} 4, column 'Release': must be >= 0 s (seconds from the plan's start), got '-5'",
        f"{where} 5, column 'Release': not a number of seconds nor a clock time HH:MM[:SS]: 'soon'",
        f"{where} 6, column 'Release': is empty (every package needs a release time when the "
        "column is given)",
        f"{where} 7, column 'Release': clock time '08:30' needs packages.day_start "
        '(e.g. day_start = "08:00")',
    )
    assert str(tmp_path / "s.toml") in str(info.value)  # the message names the scenario file


def test_csv_row_numbers_are_file_lines(tmp_path) -> None:
    path = tmp_path / "p.csv"
    path.write_text('lon,lat,release\n-71.2,-29.9,1\n\n-71.2,-29.9,x\n"-71.2",-29.9,\n')
    with pytest.raises(InvalidScenarioError) as info:
        load_release_csv(path)
    assert [p.split(":")[1].strip() for p in info.value.problems] == [
        "row 4, column 'release'",
        "row 5, column 'release'",
    ]


def test_release_in_csv_and_table_is_refused(tmp_path, road, nodes) -> None:
    csv_path = _csv(tmp_path, road, nodes[10:12], ["0", "60"])
    data = _scenario_dict(nodes, {"csv": csv_path.name, "release": [0, 60]})
    with pytest.raises(InvalidScenarioError, match="give the release times in one place"):
        load_scenario(_write(tmp_path, data))


# ------------------------------------------------------------------ TOML field


def test_toml_release_field_and_round_trip(tmp_path, nodes) -> None:
    packages = {"nodes": nodes[10:14], "release": [0, 90.25, "08:10", 7200], "day_start": "08:00"}
    s = load_scenario(_write(tmp_path, _scenario_dict(nodes, packages)))
    np.testing.assert_array_equal(s.package_release, [0.0, 90.25, 600.0, 7200.0])
    saved = tmp_path / "saved.toml"
    save_scenario(s, saved)
    back = load_scenario(saved)
    assert back.package_release is not None
    assert back.package_release.tobytes() == s.package_release.tobytes()
    assert back.package_nodes == s.package_nodes
    save_scenario(back, tmp_path / "again.toml")  # a second round trip is byte-identical
    assert (tmp_path / "again.toml").read_text() == saved.read_text()


def test_toml_release_problems_all_listed(tmp_path, nodes) -> None:
    packages = {"nodes": nodes[10:14], "release": [0, -1, "x", "nan"]}
    with pytest.raises(InvalidScenarioError) as info:
        load_scenario(_write(tmp_path, _scenario_dict(nodes, packages)))
    assert info.value.problems == (
        "packages.release[1]: must be >= 0 s (seconds from the plan's start), got -1",
        "packages.release[2]: not a number of seconds nor a clock time HH:MM[:SS]: 'x'",
        "packages.release[3]: must be a finite number of seconds, got 'nan'",
    )
    packages = {"nodes": nodes[10:14], "release": [0, 1], "day_start": "8h"}
    with pytest.raises(InvalidScenarioError) as info:
        load_scenario(_write(tmp_path, _scenario_dict(nodes, packages)))
    assert info.value.problems == ("packages.day_start: not a clock time HH:MM[:SS] "
                                   "(hours 0-47): '8h'",)  # fmt: skip
    packages = {"nodes": nodes[10:14], "release": [0, 1]}
    with pytest.raises(InvalidScenarioError) as info:
        load_scenario(_write(tmp_path, _scenario_dict(nodes, packages)))
    assert info.value.problems == ("packages.release: need 4 release times, got 2",)
    packages = {"nodes": nodes[10:14], "release": 5}
    with pytest.raises(InvalidScenarioError, match="must be a list with one release time"):
        load_scenario(_write(tmp_path, _scenario_dict(nodes, packages)))


def test_make_scenario_checks_releases(nodes) -> None:
    net = build_network("coquimbo", n_interchanges=10, n_routes=3)
    with pytest.raises(InvalidScenarioError) as info:
        make_scenario(net, n_depots=1, n_packages=3, n_uavs=1, package_release=[0, np.nan, -2])
    assert info.value.problems == (
        "packages.release[1]: must be finite, >= 0 and <= 1e+09 s, got nan",
        "packages.release[2]: must be finite, >= 0 and <= 1e+09 s, got -2.0",
    )
    with pytest.raises(InvalidScenarioError, match="need 3 release times"):
        make_scenario(net, n_depots=1, n_packages=3, n_uavs=1, package_release=[0, 1])
    s = make_scenario(net, n_depots=1, n_packages=3, n_uavs=1, package_release=[5, 0, 1])
    assert s.package_release is not None and not s.package_release.flags.writeable


def test_solve_refuses_release_times_it_would_ignore() -> None:
    import dataclasses

    from uavhitch import solve

    net = build_network("coquimbo", n_interchanges=10, n_routes=3)
    s = make_scenario(net, n_depots=1, n_packages=3, n_uavs=1, package_release=[5, 0, 1])
    with pytest.raises(InvalidScenarioError, match="plan_online or plan_offline"):
        solve(s)
    plan = solve(dataclasses.replace(s, package_release=None)).plan
    assert verify_plan(plan) == [] and plan.delivered + len(plan.failed) == 3


# ------------------------------------------------------------------ plan --online


def test_plan_online_uses_the_files_release_times(tmp_path, road, nodes, capsys) -> None:
    chosen = nodes[100:112]
    releases = ["0", "0", "300", "08:10", "900", "1200", "1500", "1800", "08:40", "2700", "3000",
                "09:30"]  # fmt: skip
    csv_path = _csv(tmp_path, road, chosen, releases)
    data = _scenario_dict(nodes, {"csv": csv_path.name, "day_start": "08:00"})
    scenario = _write(tmp_path, data)
    expected = load_scenario(scenario).package_release
    out = tmp_path / "online.json"
    args = ["plan", "--scenario", str(scenario), "--online", "--horizon", "1h", "--out", str(out)]
    assert main([*args, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["releases"] == "scenario" and summary["arrivals_per_h"] is None
    assert summary["violations"] == []
    plan = json.loads(out.read_text())
    assert verify_plan(plan) == []
    got = {nid: n["release"] for nid, n in plan["nodes"].items() if n["kind"] == "package"}
    assert got == {f"g{i}": float(r) for i, r in enumerate(expected)}
    # the package released at 09:30 (5,400 s) is past the 1 h horizon: a recorded failure
    late = [f for f in plan["failed"] if "released after the horizon" in f["reason"]]
    assert [f["package"] for f in late] == ["g11"]
    assert summary["online"]["released_after_horizon"] == 1
    served = {s["package"]: s["start"] for u in plan["uavs"] for s in u["subtasks"]}
    assert all(served[g] >= got[g] for g in served if g in got)
    assert summary["online"]["delivered"] + summary["online"]["failed"] == 12
    assert main(args) == 0
    assert "released as the scenario gives" in capsys.readouterr().out


def test_plan_release_errors(tmp_path, nodes, capsys) -> None:
    with_release = _write(
        tmp_path, _scenario_dict(nodes, {"nodes": nodes[10:12], "release": [0, 60]}), "r.toml"
    )
    without = _write(tmp_path, _scenario_dict(nodes, {"nodes": nodes[10:12]}), "n.toml")
    out = str(tmp_path / "p.json")
    cases = [
        (["--scenario", str(with_release)], "its packages have release times; plan it with "
         "--online"),
        (["--scenario", str(with_release), "--online", "--arrivals", "poisson:5"],
         "the scenario gives its packages' release times; drop --arrivals"),
        (["--scenario", str(without), "--online"], "gives no release times"),
    ]  # fmt: skip
    for extra, message in cases:
        assert main(["plan", *extra, "--out", out]) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err
        assert len(err.strip().splitlines()) == 1
