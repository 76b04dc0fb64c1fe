"""Algorithm 1 end to end on synthetic spaces: every planner's plans are valid."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _planning_synth import random_space, random_tours
from _rules import plan_rule_violations
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.errors import InvalidInputError
from uavhitch.planning import PLANNERS, PlannerOptions, SearchSpace, get_planner, plan_tours
from uavhitch.verify import verify_plan


def _check(plan) -> None:
    data = json.loads(plan.to_json())
    assert verify_plan(data) == []
    assert plan_rule_violations(data) == []


_scenarios = st.fixed_dictionaries(
    {
        "seed": st.integers(0, 10**6),
        "n_interchanges": st.integers(2, 10),
        "n_routes": st.integers(0, 5),
        "n_depots": st.integers(1, 3),
        "n_packages": st.integers(0, 7),
        "budget": st.floats(120.0, 700.0),
        "mode": st.sampled_from(["per_leg", "round_trip"]),
        "capacity": st.sampled_from([1, 2]),
    }
)


@settings(max_examples=80, deadline=None)
@given(_scenarios, st.integers(1, 4), st.sampled_from(sorted(PLANNERS)))
def test_every_planner_gives_valid_plans(params, n_uavs, name) -> None:
    space = random_space(size=5000.0, vehicle=(1.0, 3.0), **params)
    tours = random_tours(params["seed"], space, n_uavs)
    res = plan_tours(space, tours, planner=name, options=PlannerOptions(cbs_time_limit=5.0))
    _check(res.plan)
    plan = res.plan
    assert plan.planner == name
    assert plan.delivered + len(plan.failed) == space.n_packages
    assert len(res.timings) + sum("already is" in s for s in res.skipped) == sum(
        len(t) for t in tours
    )
    for f in plan.failed:
        assert f.reason


@settings(max_examples=30, deadline=None)
@given(_scenarios, st.integers(1, 4))
def test_failures_nest_direct_single_hop_cabps(params, n_uavs) -> None:
    """With one depot every subtask starts and ends there, and waiting never uses
    flight, so a subtask's feasibility does not depend on congestion or on the other
    subtasks: multi-hop paths include single-hop ones, which include direct flights."""
    params = params | {"n_depots": 1}
    space = random_space(size=5000.0, vehicle=(1.0, 3.0), **params)
    tours = random_tours(params["seed"], space, n_uavs)
    failed = {}
    for name in ("direct", "single_hop", "cabps", "cbs"):
        plan = plan_tours(space, tours, planner=name).plan
        _check(plan)
        failed[name] = {f.package for f in plan.failed}
    assert failed["direct"] >= failed["single_hop"] >= failed["cabps"]
    assert failed["cbs"] == failed["cabps"]


def test_hitching_extends_the_range() -> None:
    # a long corridor: the package is out of direct range, a bus covers most of it
    space = SearchSpace(
        depot_xy=[[0.0, 0.0]],
        package_xy=[[12000.0, 0.0]],
        interchange_xy=[[300.0, 0.0], [6000.0, 0.0], [11700.0, 0.0]],
        wait=[30.0, 30.0, 30.0],
        routes=[
            type("R", (), {"id": "east", "stops": (0, 1), "times": np.array([0.0, 400.0])})(),
            type("R", (), {"id": "east2", "stops": (1, 2), "times": np.array([0.0, 400.0])})(),
            type(
                "R", (), {"id": "west", "stops": (2, 1, 0), "times": np.array([0.0, 400.0, 800.0])}
            )(),
        ],
        uav_speed=15.0,
        flight_budget=160.0,
        capacity=1,
    )
    tours = [[(0, 1, 0)]]
    assert [f.package for f in plan_tours(space, tours, planner="direct").plan.failed] == ["g0"]
    # one ride per leg cannot bridge 5700 m + 5700 m of flight (budget 80 s each way)
    assert [f.package for f in plan_tours(space, tours, planner="single_hop").plan.failed] == ["g0"]
    res = plan_tours(space, tours, planner="cabps")
    _check(res.plan)
    assert res.plan.delivered == 1
    legs = res.plan.uavs[0].subtasks[0].legs
    assert [leg.kind for leg in legs] == ["fly", "ride", "ride", "fly", "fly", "ride", "fly"]


def test_budget_too_small_records_reasons() -> None:
    for mode, text in (
        ("per_leg", "per_leg: 0.5 s each way"),
        ("round_trip", "round_trip: 1 s in all"),
    ):
        space = random_space(3, budget=1.0, mode=mode, n_packages=4)
        res = plan_tours(space, random_tours(3, space, 2), planner="cabps")
        _check(res.plan)
        assert res.plan.delivered == 0
        assert len(res.plan.failed) == 4
        assert all(text in f.reason and f.uav is not None for f in res.plan.failed)


def test_unallocated_package_is_recorded_not_dropped() -> None:
    space = random_space(4, n_packages=3, budget=2000.0)
    res = plan_tours(space, [[(0, 2, 0)]], planner="direct")
    _check(res.plan)
    reasons = {f.package: f.reason for f in res.plan.failed}
    assert reasons == {"g1": "not allocated to any UAV", "g2": "not allocated to any UAV"}


def test_failed_subtask_leaves_uav_at_its_depot() -> None:
    space = SearchSpace(
        depot_xy=[[0.0, 0.0], [1000.0, 0.0]],
        package_xy=[[100000.0, 0.0], [0.0, 900.0]],
        interchange_xy=np.zeros((0, 2)),
        wait=[],
        routes=(),
        uav_speed=10.0,
        flight_budget=400.0,
    )
    # the far package fails; the UAV never went to d1 and starts the next from d0
    res = plan_tours(space, [[(0, 2, 1), (1, 3, 0)]], planner="direct")
    _check(res.plan)
    (sub,) = res.plan.uavs[0].subtasks
    assert sub.depot_from == "d0" and sub.start == 0.0 and sub.package == "g1"
    assert [f.package for f in res.plan.failed] == ["g0"]


def test_round_trip_returns_to_nearest_depot_and_continues_from_it() -> None:
    space = SearchSpace(
        depot_xy=[[0.0, 0.0], [2000.0, 0.0]],
        package_xy=[[1800.0, 0.0], [2000.0, 500.0]],
        interchange_xy=np.zeros((0, 2)),
        wait=[],
        routes=(),
        uav_speed=10.0,
        flight_budget=400.0,
        budget_mode="round_trip",
    )
    res = plan_tours(space, [[(0, 2, 0), (0, 3, 0)]], planner="cabps")
    _check(res.plan)
    first, second = res.plan.uavs[0].subtasks
    assert first.depot_to == "d1" and first.end == pytest.approx(200.0)
    assert second.depot_from == "d1" and second.start == first.end


def test_repositions_are_planned_or_skipped() -> None:
    space = random_space(5, n_depots=3, n_packages=2, budget=100000.0)
    res = plan_tours(space, [[(0, None, 0), (0, None, 2), (2, 3, 2)]], planner="cabps")
    _check(res.plan)
    subs = res.plan.uavs[0].subtasks
    assert [s.package for s in subs] == [None, "g0"]
    assert subs[0].depot_to == "d2" and len(res.skipped) == 1


def test_determinism_identical_json() -> None:
    space = random_space(11, n_interchanges=10, n_routes=4, n_packages=8, capacity=1, budget=300.0)
    tours = random_tours(11, space, 3)
    for name in PLANNERS:
        a = plan_tours(space, tours, planner=name).plan.to_json()
        b = plan_tours(
            random_space(11, n_interchanges=10, n_routes=4, n_packages=8, capacity=1, budget=300.0),
            tours,
            planner=name,
        ).plan.to_json()
        assert a == b


def test_metrics_are_consistent() -> None:
    space = random_space(
        12, n_interchanges=10, n_routes=5, n_packages=6, budget=300.0, vehicle=(1.0, 3.0)
    )
    payment = np.arange(space.n_interchanges, dtype=float)
    plan = plan_tours(space, random_tours(12, space, 2), planner="cabps", payment=payment).plan
    rides = [leg for _, s in plan.subtasks() for leg in s.legs if leg.kind == "ride"]
    assert plan.metrics["rides"] == len(rides)
    assert plan.metrics["expected_payment"] == pytest.approx(sum(int(r.from_[1:]) for r in rides))
    assert plan.metrics["total_wait_time"] == pytest.approx(sum(r.depart - r.board for r in rides))


def test_bad_inputs() -> None:
    with pytest.raises(InvalidInputError, match="capacity must be an integer >= 1"):
        random_space(1, capacity=0)
    with pytest.raises(InvalidInputError, match="NaN"):
        SearchSpace([[np.nan, 0.0]], [[1.0, 1.0]], [[0.0, 0.0]], [1.0], (), 15.0, 100.0)
    with pytest.raises(
        InvalidInputError,
        match="unknown planner 'astar'; known planners: cabps, cbs, direct, single_hop",
    ):
        get_planner("astar")
    space = random_space(1)
    with pytest.raises(InvalidInputError, match="unknown planner"):
        plan_tours(space, [], planner="nope")
    with pytest.raises(InvalidInputError, match="appears twice"):
        plan_tours(space, [[(0, 2, 0)], [(1, 2, 1)]])
    with pytest.raises(InvalidInputError, match="not a depot index"):
        plan_tours(space, [[(7, 2, 0)]])
    with pytest.raises(InvalidInputError, match="not a package point index"):
        plan_tours(space, [[(0, 1, 0)]])
    with pytest.raises(InvalidInputError, match="budget_mode"):
        random_space(1, mode="both")
    with pytest.raises(InvalidInputError, match="cbs_time_limit"):
        PlannerOptions(cbs_time_limit=0)


def test_congestion_gives_holds_that_the_checkers_need() -> None:
    """Two UAVs want the same interchange at once (capacity 1): the second holds. Removing
    the hold (boarding at arrival) must break rule 8 in both checkers."""
    from uavhitch.planning import SpaceRoute

    space = SearchSpace(
        depot_xy=[[0.0, 0.0]],
        package_xy=[[6000.0, 600.0], [6000.0, -600.0]],
        interchange_xy=[[150.0, 0.0], [6000.0, 0.0]],
        wait=[100.0, 100.0],
        routes=[
            SpaceRoute("east", (0, 1), np.array([0.0, 100.0])),
            SpaceRoute("west", (1, 0), np.array([0.0, 100.0])),
        ],
        uav_speed=15.0,
        flight_budget=500.0,
        capacity=1,
    )
    res = plan_tours(space, [[(0, 1, 0)], [(0, 2, 0)]], planner="cabps")
    _check(res.plan)
    data = json.loads(res.plan.to_json())
    legs = data["uavs"][1]["subtasks"][0]["legs"]
    assert [leg["kind"] for leg in legs[:3]] == ["fly", "hold", "ride"]
    assert res.plan.metrics["total_hold_time"] >= 100.0 - 1e-9
    # tamper: drop the hold and board on arrival (occupying the interchange meanwhile)
    hold = legs.pop(1)
    legs[1]["board"] = hold["start"]
    assert any("capacity" in v.lower() for v in verify_plan(data))
    assert any("capacity" in v for v in plan_rule_violations(data))
