"""Adapters: SearchSpace.from_scenario and solve on the bundled city."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _rules import plan_rule_violations

from uavhitch.errors import DataUnavailableError
from uavhitch.planning import PLANNERS, SearchSpace
from uavhitch.solver import solve
from uavhitch.verify import verify_plan


@pytest.fixture(scope="module")
def scenario():
    import uavhitch.scenario as scen

    try:
        net = scen.build_network("coquimbo", n_interchanges=20, n_routes=10, seed=1)
    except DataUnavailableError as exc:  # pragma: no cover
        pytest.skip(f"bundled city unavailable: {exc}")
    return scen.make_scenario(
        net,
        n_depots=2,
        n_packages=12,
        n_uavs=3,
        uav=scen.UavParams(speed=15.0, flight_budget=600.0),
        seed=2,
    )


def test_space_mirrors_the_scenario(scenario) -> None:
    space = SearchSpace.from_scenario(scenario)
    net = scenario.network
    assert space.n_depots == 2 and space.n_packages == 12
    assert space.n_interchanges == net.interchange_xy.shape[0]
    assert np.array_equal(space.wait, net.wait)
    assert [r.id for r in space.routes] == [r.id for r in net.routes]
    assert space.flight_budget == 600.0 and space.capacity == scenario.capacity


@pytest.mark.parametrize("name", sorted(PLANNERS))
def test_solve_is_valid_and_deterministic(scenario, name) -> None:
    res = solve(scenario, planner=name)
    data = json.loads(res.plan.to_json())
    assert verify_plan(data) == []
    assert plan_rule_violations(data) == []
    assert res.plan.delivered + len(res.plan.failed) == 12
    assert "expected_payment" in res.plan.metrics
    assert solve(scenario, planner=name).plan.to_json() == res.plan.to_json()


def test_unreachable_packages_fail_with_the_reason() -> None:
    import uavhitch.scenario as scen

    try:
        net = scen.build_network("coquimbo", n_interchanges=20, n_routes=10, seed=1)
    except DataUnavailableError as exc:  # pragma: no cover
        pytest.skip(f"bundled city unavailable: {exc}")
    tiny = scen.make_scenario(
        net,
        n_depots=1,
        n_packages=5,
        n_uavs=2,
        uav=scen.UavParams(speed=15.0, flight_budget=2.0),
        seed=3,
    )
    res = solve(tiny, planner="cabps")
    assert res.plan.delivered == 0 and len(res.plan.failed) == 5
    assert all(
        f.reason.startswith("unreachable: no depot-package-depot way") for f in res.plan.failed
    )
    assert verify_plan(json.loads(res.plan.to_json())) == []
