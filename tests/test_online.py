"""Packages released during the day (uavhitch.online) and the executor's release rule."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from uavhitch.cli import main
from uavhitch.errors import DataUnavailableError, InvalidInputError
from uavhitch.execute import FixedWaits, StageIWaits, execute_plan
from uavhitch.online import (
    parse_arrivals,
    parse_duration,
    plan_offline,
    plan_online,
    poisson_releases,
)
from uavhitch.simulate import alpha_by_interchange
from uavhitch.verify import verify_plan


@pytest.fixture(scope="module")
def scenario():
    import uavhitch.scenario as scen

    try:
        net = scen.build_network("coquimbo", n_interchanges=30, n_routes=20, seed=3)
    except DataUnavailableError as exc:  # pragma: no cover
        pytest.skip(f"bundled city unavailable: {exc}")
    return scen.make_scenario(
        net,
        n_depots=2,
        n_packages=30,
        n_uavs=4,
        uav=scen.UavParams(speed=15.0, flight_budget=600.0),
        seed=4,
    )


def _starts(plan):
    return {s.package: s.start for _, s in plan.subtasks() if s.package is not None}


def test_online_plan_serves_nothing_before_its_release(scenario) -> None:
    rel = poisson_releases(30, 20.0, seed=1)
    horizon = float(np.sort(rel)[24])  # the last 5 packages come after the horizon
    res = plan_online(scenario, rel, horizon=horizon, step=300.0)
    assert verify_plan(res.plan) == []
    for g, start in _starts(res.plan).items():
        assert start >= rel[int(g[1:])]
        # decided at a step boundary at or after the release
        assert start >= np.ceil(rel[int(g[1:])] / 300.0) * 300.0 - 1e-9
    late = [f for f in res.plan.failed if f.reason.startswith("released after the horizon")]
    assert res.late == len(late) == 5
    assert res.plan.delivered + len(res.plan.failed) == 30
    assert res.mean_delivery >= res.lower_bound_delivery
    assert 0.0 < res.utilisation <= 1.0
    # every package node carries its release, and the file says so
    data = json.loads(res.plan.to_json())
    assert all("release" in n for n in data["nodes"].values() if n["kind"] == "package")


def test_offline_reference_knows_the_releases(scenario) -> None:
    rel = poisson_releases(30, 20.0, seed=1)
    on = plan_online(scenario, rel, horizon=1e6, step=600.0)
    off = plan_offline(scenario, rel, horizon=1e6)
    assert verify_plan(off.plan) == []
    assert off.plan.delivered == on.plan.delivered
    # no step delay: the reference delivers no later on average
    assert off.mean_delivery <= on.mean_delivery + 1e-6
    assert off.lower_bound_delivery == pytest.approx(on.lower_bound_delivery)


def test_online_is_deterministic(scenario) -> None:
    rel = poisson_releases(30, 20.0, seed=2)
    a = plan_online(scenario, rel, horizon=1e6).plan.to_json()
    assert a == plan_online(scenario, rel, horizon=1e6).plan.to_json()


def test_verifier_refuses_service_before_release(scenario) -> None:
    res = plan_online(scenario, poisson_releases(30, 20.0, seed=1), horizon=1e6)
    data = json.loads(res.plan.to_json())
    sub = data["uavs"][0]["subtasks"][-1]
    data["nodes"][sub["package"]]["release"] = sub["start"] + 100.0
    assert any("before" in v and "released" in v for v in verify_plan(data))


@pytest.mark.parametrize("policy", ["open_loop", "ordered", "replan"])
def test_executed_online_plans_keep_releases(scenario, policy: str) -> None:
    rel = poisson_releases(30, 20.0, seed=1)
    plan = plan_online(scenario, rel, horizon=1e6).plan
    waits = StageIWaits(alpha_by_interchange(scenario), scenario.pricing)
    for run in range(4):
        ex = execute_plan(plan, policy=policy, waits=waits, run=run)
        assert verify_plan(ex) == []
        for g, start in _starts(ex).items():
            assert start >= rel[int(g[1:])] - 1e-9
    if policy != "replan":
        # waits as planned: a UAV starts each subtask as soon as it is free and the
        # package released, not at the step the plan decided it, so never later
        ex = execute_plan(plan, policy=policy, waits=FixedWaits.from_plan(plan))
        assert verify_plan(ex) == []
        assert ex.makespan <= plan.makespan + 1e-6


def test_parsers_and_bad_input(scenario) -> None:
    assert parse_duration("8h") == 28800.0
    assert parse_duration("5min") == 300.0
    assert parse_duration("90") == 90.0
    assert parse_arrivals("poisson:125") == 125.0
    for bad in ("8 hours", "-1h", "0"):
        with pytest.raises(InvalidInputError, match="duration"):
            parse_duration(bad)
    with pytest.raises(InvalidInputError, match="poisson:RATE_PER_H"):
        parse_arrivals("uniform:3")
    with pytest.raises(InvalidInputError, match="releases must hold 30"):
        plan_online(scenario, [0.0] * 29, horizon=100.0)
    with pytest.raises(InvalidInputError, match="planners"):
        plan_online(scenario, [0.0] * 30, horizon=100.0, planner="cbs")


def test_cli_online(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "online.json"
    args = ["plan", "--packages", "20", "--uavs", "3", "--depots", "2", "--interchanges", "30"]
    args += ["--routes", "20", "--online", "--arrivals", "poisson:20", "--horizon", "45min"]
    assert main([*args, "--out", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["violations"] == []
    assert s["online"]["released_after_horizon"] > 0
    assert s["online"]["delivered"] + s["online"]["failed"] == 20
    assert verify_plan(json.loads(out.read_text())) == []
    assert main(["plan", "--online", "--out", str(out)]) == 2
    assert "--online needs --arrivals" in capsys.readouterr().err
    assert main(["plan", "--arrivals", "poisson:3", "--out", str(out)]) == 2
    assert "--arrivals needs --online" in capsys.readouterr().err


def test_replan_waits_for_releases_when_it_balances() -> None:
    # Layer 1 in the loop projects each UAV's work with the releases: it no longer
    # moves a package in front of work that is ready (the UAV would stand idle until
    # the release) nor counts a UAV waiting for a release as free. On this online plan
    # (100 packages at 60 per hour, 10 UAVs) replan was 894 s [676, 1,113] later than
    # open loop over these 5 runs before.
    import uavhitch.scenario as scen

    try:
        net = scen.build_network("coquimbo", n_interchanges=60, n_routes=60, seed=0)
    except DataUnavailableError as exc:  # pragma: no cover
        pytest.skip(f"bundled city unavailable: {exc}")
    sc = scen.make_scenario(
        net, n_depots=5, n_packages=100, n_uavs=10, uav=scen.UavParams(15.0, 600.0), seed=0
    )
    plan = plan_online(sc, poisson_releases(100, 60.0, seed=0), horizon=1e6).plan
    waits = StageIWaits(alpha_by_interchange(sc), sc.pricing)
    ms = {}
    for policy in ("open_loop", "replan"):
        runs = [execute_plan(plan, policy=policy, waits=waits, run=r) for r in range(5)]
        assert all(verify_plan(ex) == [] for ex in runs)
        ms[policy] = np.mean([ex.makespan for ex in runs])
    assert ms["replan"] < ms["open_loop"]


def test_scenario_release_times_are_the_default(scenario) -> None:
    import dataclasses

    rel = poisson_releases(30, 20.0, seed=5)
    own = dataclasses.replace(scenario, package_release=rel)
    explicit = plan_online(scenario, rel, horizon=1e6)
    assert plan_online(own, horizon=1e6).plan.to_json() == explicit.plan.to_json()
    assert (
        plan_offline(own, horizon=1e6).plan.to_json()
        == plan_offline(scenario, rel, horizon=1e6).plan.to_json()
    )
    # explicit times win over the scenario's own
    later = rel + 600.0
    assert plan_online(own, later, horizon=1e6).plan.to_json() != explicit.plan.to_json()
    with pytest.raises(InvalidInputError, match="needs release times"):
        plan_online(scenario, horizon=1e6)
