"""CBS: conflict-free, optimal per round (never beaten by CABPS), time limit."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _planning_synth import random_space
from _rules import plan_rule_violations
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.planning import (
    PlannerOptions,
    ReservationTable,
    SearchCounters,
    SearchSpace,
    SpaceRoute,
    SubtaskPath,
    SubtaskRequest,
    plan_tours,
)
from uavhitch.planning.cabps import plan_cabps
from uavhitch.planning.cbs import find_conflict, plan_cbs
from uavhitch.verify import verify_plan


def _congested(seed: int, capacity: int, mode: str):
    # few interchanges, long waits, budgets that make rides necessary
    return random_space(
        seed,
        n_interchanges=4,
        n_routes=3,
        n_depots=1,
        n_packages=6,
        size=5000.0,
        budget=260.0 if mode == "per_leg" else 200.0,
        mode=mode,
        capacity=capacity,
        wait=(60.0, 200.0),
        vehicle=(1.5, 3.0),
        max_stops=4,
    )


def _requests(space, n: int, seed: int) -> list[SubtaskRequest]:
    starts = [float((seed * 7 + 13 * k) % 40) for k in range(n)]
    reqs = [SubtaskRequest(k, 0, k, 0, starts[k]) for k in range(n)]
    return sorted(reqs, key=lambda r: (r.start, r.uav))


def _prefilled(space, seed: int) -> ReservationTable:
    table = ReservationTable(space.n_interchanges, space.capacity)
    i = seed % space.n_interchanges
    table.add(i, 30.0, 30.0 + float(space.wait[i]))
    return table


@settings(max_examples=25, deadline=None)
@given(
    st.integers(0, 10**5),
    st.sampled_from([1, 2]),
    st.sampled_from(["per_leg", "round_trip"]),
    st.integers(2, 6),
)
def test_cabps_never_beats_cbs_round_optimum(seed, capacity, mode, n) -> None:
    space = _congested(seed, capacity, mode)
    reqs = _requests(space, n, seed)
    t1, t2 = _prefilled(space, seed), _prefilled(space, seed)
    opts = PlannerOptions(cbs_time_limit=20.0)
    cab = plan_cabps(space, reqs, t1, options=opts, counters=SearchCounters())
    cbs = plan_cbs(space, reqs, t2, options=opts, counters=SearchCounters())
    ok_cab = [o for o in cab if isinstance(o, SubtaskPath)]
    ok_cbs = [o for o in cbs if isinstance(o, SubtaskPath)]
    # the same subtasks are feasible (waiting uses no flight)
    assert [isinstance(o, SubtaskPath) for o in cab] == [isinstance(o, SubtaskPath) for o in cbs]
    assert (
        find_conflict(space, _prefilled(space, seed), {k: o for k, o in enumerate(ok_cbs)}) is None
    )
    assert sum(o.end for o in ok_cbs) <= sum(o.end for o in ok_cab) + 1e-6
    # each CBS path is at least as late as the agent's own unconstrained optimum
    for o in ok_cbs:
        solo = plan_cabps(
            space, [o.request], _prefilled(space, seed), options=opts, counters=SearchCounters()
        )[0]
        assert isinstance(solo, SubtaskPath)
        assert o.end >= solo.end - 1e-6


def _two_uavs() -> tuple[SearchSpace, list[SubtaskRequest]]:
    space = SearchSpace(
        depot_xy=[[0.0, 0.0]],
        package_xy=[[3000.0, 15.0], [6000.0, 600.0]],
        interchange_xy=[[150.0, 0.0], [3000.0, 0.0], [6000.0, 0.0]],
        wait=[100.0, 100.0, 100.0],
        routes=[SpaceRoute("east", (0, 1, 2), np.array([0.0, 50.0, 100.0]))],
        uav_speed=15.0,
        flight_budget=820.0,
        capacity=1,
    )
    return space, [SubtaskRequest(0, 0, 0, 0, 0.0), SubtaskRequest(1, 0, 1, 0, 5.0)]


def test_cbs_strictly_better_than_prioritized_order() -> None:
    """The priority order of CABPS costs time that CBS recovers (the lemma's gap).

    UAV 0 (first by start time) gains 39 s by riding; UAV 1, arriving 5 s later at the
    same interchange, gains far more but must then hold for the whole wait. CBS sends
    UAV 0 straight and lets UAV 1 ride.
    """
    space, reqs = _two_uavs()
    opts = PlannerOptions()
    cab = plan_cabps(space, reqs, ReservationTable(3, 1), options=opts, counters=SearchCounters())
    cbs = plan_cbs(space, reqs, ReservationTable(3, 1), options=opts, counters=SearchCounters())
    assert all(isinstance(o, SubtaskPath) for o in cab + cbs)
    out_cab = [o.arrive_package for o in cab]  # type: ignore[union-attr]
    out_cbs = [o.arrive_package for o in cbs]  # type: ignore[union-attr]
    assert out_cab == pytest.approx([161.0, 350.0 + 1e-9], abs=0.01)
    assert out_cbs == pytest.approx([3000.0375 / 15.0, 255.0], abs=0.01)
    gap = sum(o.end for o in cab) - sum(o.end for o in cbs)  # type: ignore[union-attr]
    assert gap == pytest.approx(350.0 - 255.0 - (200.0025 - 161.0), abs=0.01)
    # and a hold appears only in the CABPS plan
    assert any(leg.kind == "hold" for leg in cab[1].legs)  # type: ignore[union-attr]
    assert not any(leg.kind == "hold" for o in cbs for leg in o.legs)  # type: ignore[union-attr]


def test_cbs_time_limit_fails_the_round_with_a_reason() -> None:
    space, reqs = _two_uavs()
    out = plan_cbs(
        space,
        reqs,
        ReservationTable(3, 1),
        options=PlannerOptions(cbs_max_nodes=1),
        counters=SearchCounters(),
    )
    assert [o.reason for o in out] == [  # type: ignore[union-attr]
        "CBS found no conflict-free round within its limit (1 nodes)"
    ] * 2
    res = plan_tours(
        space,
        [[(0, 1, 0)], [(0, 2, 0)]],
        planner="cbs",
        options=PlannerOptions(cbs_time_limit=1e-9),
    )
    assert res.plan.delivered == 0
    assert {f.reason for f in res.plan.failed} == {
        "CBS found no conflict-free round within its limit (1e-09 s)"
    }


def test_cbs_pipeline_plans_are_valid() -> None:
    space = _congested(8, 1, "per_leg")
    tours = [[(0, 1 + k, 0)] for k in range(6)]
    res = plan_tours(space, tours, planner="cbs")
    data = json.loads(res.plan.to_json())
    assert verify_plan(data) == [] and plan_rule_violations(data) == []
    cab = plan_tours(space, tours, planner="cabps")
    assert res.plan.delivered == cab.plan.delivered
    # the conflicting pair of _two_uavs is merged into one CBS group and resolved
    space2, _ = _two_uavs()
    res2 = plan_tours(space2, [[(0, 1, 0)], [(0, 2, 0)]], planner="cbs")
    assert res2.counters.cbs_nodes >= 2 and res2.plan.delivered == 2
