"""The replan policy's mid-subtask re-routing, ground holds, swaps and forecasts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavhitch.execute import (
    FixedWaits,
    ReplanOptions,
    StageIWaits,
    execute_plan,
    execution_context,
)
from uavhitch.execute._engine import Job, UavState
from uavhitch.execute.policies import Replan, _ground_hold
from uavhitch.execute.waits import WaitSampler
from uavhitch.plan import (
    FlyLeg,
    HoldLeg,
    Plan,
    PlanNode,
    PlanParams,
    PlanRoute,
    RideLeg,
    Subtask,
    UavSchedule,
)
from uavhitch.pricing import PricingParams
from uavhitch.verify import verify_plan

SPEED = 10.0


def _fly(a: str, b: str, nodes: dict[str, PlanNode], t: float) -> FlyLeg:
    d = math.hypot(nodes[a].x - nodes[b].x, nodes[a].y - nodes[b].y)
    return FlyLeg(a, b, t, t + d / SPEED)


def two_interchange_plan() -> Plan:
    """u0 and u1 planned through i0 (capacity 1), u1 holding; i2, 300 m away, is free.

    Both ride to i1 (400 s) and fly to their package; the budget (800 s of flight in
    all) rules out flying there. Queueing at i0 gets u1 on a vehicle at 160 s (after
    u0's 60 s wait); flying on to i2 (30 s) boards at 135 s.
    """
    nodes = {
        "d0": PlanNode("depot", 0.0, 0.0),
        "i0": PlanNode("interchange", 1000.0, 0.0, wait=60.0),
        "i2": PlanNode("interchange", 1000.0, 300.0, wait=60.0),
        "i1": PlanNode("interchange", 5000.0, 0.0, wait=60.0),
        "g0": PlanNode("package", 5000.0, 200.0),
        "g1": PlanNode("package", 5000.0, 250.0),
    }
    routes = {
        "r0": PlanRoute(("i0", "i1"), (0.0, 400.0)),
        "r1": PlanRoute(("i2", "i1"), (0.0, 400.0)),
    }
    uavs = []
    for k, (g, start) in enumerate((("g0", 0.0), ("g1", 5.0))):
        legs: list = [_fly("d0", "i0", nodes, start)]
        arrive = legs[-1].arrive
        board = 100.0 + 60.0 * k
        if board > arrive:
            legs.append(HoldLeg("i0", arrive, board))
        legs.append(RideLeg("r0", "i0", "i1", board, board + 60.0, board + 460.0))
        legs.append(_fly("i1", g, nodes, legs[-1].arrive))
        legs.append(_fly(g, "d0", nodes, legs[-1].arrive))
        sub = Subtask("d0", g, "d0", start, legs[-1].arrive, tuple(legs))
        uavs.append(UavSchedule(f"u{k}", (sub,)))
    return Plan.build(
        planner="handmade",
        params=PlanParams(SPEED, 800.0, "round_trip", 1),  # no straight flight to g1
        nodes=nodes,
        routes=routes,
        uavs=uavs,
        failed=[],
    )


def _reach(plan: Plan, uav: str) -> float:
    (sub,) = next(u for u in plan.uavs if u.id == uav).subtasks
    return next(leg.finish for leg in sub.legs if getattr(leg, "to", None) == sub.package)


def test_the_two_interchange_plan_is_valid() -> None:
    assert verify_plan(two_interchange_plan()) == []


def test_a_queued_uav_flies_on_to_a_free_interchange() -> None:
    plan = two_interchange_plan()
    waits = FixedWaits.from_plan(plan)
    ex = execute_plan(plan, policy="replan", waits=waits)
    assert verify_plan(ex) == []
    assert ex.metrics["reroutes"] >= 1
    (sub,) = ex.uavs[1].subtasks
    rides = [leg for leg in sub.legs if isinstance(leg, RideLeg)]
    assert [(r.route, r.from_) for r in rides] == [("r1", "i2")]
    hops = [(leg.from_, leg.to) for leg in sub.legs if isinstance(leg, FlyLeg)]
    assert hops[:2] == [("d0", "i0"), ("i0", "i2")]
    assert not any(isinstance(leg, HoldLeg) for leg in sub.legs)  # no queueing
    # boards i2 at 105 + 30 s, rides 60 + 400 s, flies 25 s to g1
    assert rides[0].board == pytest.approx(135.0)
    assert _reach(ex, "u1") == pytest.approx(135.0 + 460.0 + 25.0)
    # the same run without re-routing queues at i0 until u0's vehicle has left
    stay = execute_plan(
        plan, policy="replan", waits=waits, options=ReplanOptions(reroute_queued=False)
    )
    assert verify_plan(stay) == []
    (sub,) = stay.uavs[1].subtasks
    assert [leg for leg in sub.legs if isinstance(leg, HoldLeg)] == [HoldLeg("i0", 105.0, 160.0)]
    assert _reach(stay, "u1") == pytest.approx(160.0 + 460.0 + 25.0)
    assert _reach(plan, "u1") == _reach(stay, "u1")
    # open loop replays the plan
    assert _reach(execute_plan(plan, waits=waits), "u1") == pytest.approx(_reach(plan, "u1"))


def test_a_queued_uav_stays_when_queueing_is_earlier() -> None:
    # i2 is 1 km (100 s) away: queueing 55 s at i0 is earlier, so u1 stays
    plan = two_interchange_plan()
    nodes = dict(plan.nodes)
    nodes["i2"] = PlanNode("interchange", 1000.0, 1000.0, wait=60.0)
    far = Plan.build(
        planner="handmade",
        params=plan.params,
        nodes=nodes,
        routes=plan.routes,
        uavs=plan.uavs,
        failed=[],
    )
    assert verify_plan(far) == []
    ex = execute_plan(far, policy="replan", waits=FixedWaits.from_plan(far))
    assert verify_plan(ex) == []
    assert ex.metrics["reroutes"] == 0
    assert _reach(ex, "u1") == pytest.approx(160.0 + 460.0 + 25.0)


def one_way_plan() -> Plan:
    """One delivery planned back to d0 (250 s) though d1 is 50 s from the package."""
    nodes = {
        "d0": PlanNode("depot", 0.0, 0.0),
        "d1": PlanNode("depot", 3000.0, 0.0),
        "i0": PlanNode("interchange", 0.0, 5000.0, wait=60.0),
        "g0": PlanNode("package", 2500.0, 0.0),
    }
    out = _fly("d0", "g0", nodes, 0.0)
    back = _fly("g0", "d0", nodes, out.arrive)
    sub = Subtask("d0", "g0", "d0", 0.0, back.arrive, (out, back))
    return Plan.build(
        planner="handmade",
        params=PlanParams(SPEED, 2000.0, "per_leg", 1),
        nodes=nodes,
        routes={},
        uavs=[UavSchedule("u0", (sub,))],
        failed=[],
    )


def test_the_last_subtask_returns_to_the_depot_reached_earliest() -> None:
    plan = one_way_plan()
    assert verify_plan(plan) == []
    waits = FixedWaits.from_plan(plan)
    ex = execute_plan(plan, policy="replan", waits=waits)
    assert verify_plan(ex) == []
    (sub,) = ex.uavs[0].subtasks
    assert sub.depot_to == "d1"
    assert ex.makespan == pytest.approx(250.0 + 50.0)
    assert ex.metrics["reroutes"] == 1
    keep = execute_plan(
        plan, policy="replan", waits=waits, options=ReplanOptions(any_depot_last=False)
    )
    assert keep.uavs[0].subtasks[0].depot_to == "d0"
    assert keep.makespan == pytest.approx(plan.makespan)
    assert keep.metrics["reroutes"] == 0


def test_ground_hold_moves_a_hold_before_the_first_ride_to_the_depot() -> None:
    legs = [
        FlyLeg("d0", "i0", 0.0, 100.0),
        HoldLeg("i0", 100.0, 130.0),
        RideLeg("r0", "i0", "i1", 130.0, 190.0, 590.0),
        HoldLeg("i1", 590.0, 600.0),
    ]
    moved, delay = _ground_hold(legs)
    assert delay == 30.0
    assert moved == [FlyLeg("d0", "i0", 30.0, 130.0), legs[2], legs[3]]
    # a hold after a ride stays where it is
    assert _ground_hold(legs[2:]) == (legs[2:], 0.0)
    assert _ground_hold(legs[:1]) == (legs[:1], 0.0)


@pytest.mark.parametrize("alpha", [0.05, 0.3, 0.9])
def test_residual_wait_is_the_conditional_mean(alpha: float) -> None:
    pricing = PricingParams(slot_seconds=30.0)
    s = WaitSampler(alpha, pricing)
    # P(N = n) from the survival function, tail continued geometrically
    n_max = 20_000
    surv = list(s.survival)
    while len(surv) < n_max + 2:
        surv.append(surv[-1] * (1.0 - s.tail_accept))
    surv_a = np.asarray(surv)
    pmf = surv_a[:-1] - surv_a[1:]
    n = np.arange(pmf.size)
    for m in (0, 1, 3, 10):
        want = float((n[m:] * pmf[m:]).sum() / pmf[m:].sum())
        assert s.expected_from(m) == pytest.approx(want, rel=1e-9)
    waits = StageIWaits({"i": alpha}, pricing)
    assert waits.residual("i", 0.0) == pytest.approx(waits.expected("i"))
    # still waiting after 45 s: at least 2 slots, so E[N | N >= 2] × 30 − 45 s remain
    assert waits.residual("i", 45.0) == pytest.approx(s.expected_from(2) * 30.0 - 45.0)
    assert FixedWaits({"i": 60.0}).residual("i", 45.0) == 15.0


def _policy(plan: Plan) -> Replan:
    ctx = execution_context(plan)
    return Replan(ctx.index, ctx.times, ReplanOptions())


def test_a_swap_balances_where_no_single_move_does() -> None:
    plan = two_interchange_plan()
    policy = _policy(plan)
    long_job = Job("d0", "g0", "d0", None, 600.0)
    short_job = Job("d0", "g1", "d0", None, 300.0)
    ua = UavState(0, "u0", [long_job], "d0", 0.0)
    ub = UavState(1, "u1", [short_job], "d0", 0.0)
    policy._engine_uavs = [ua, ub]
    finish = [1000.0 + 600.0, 900.0 + 300.0]
    # moving the long job to u1 would end it at 1,800 s, later than 1,600 s
    best = policy._best_transfer(ua, 0, [1000.0, 900.0], [0, 0], finish)
    assert best is not None and best[0] >= finish[0]
    swap = policy._best_swap(ua, 0, finish)
    assert swap is not None
    val, i, b, j, fa, fb = swap
    assert (i, b, j) == (0, 1, 0)
    assert (fa, fb) == (1300.0, 1500.0) and val == 1500.0


def test_projected_finishes_wait_for_releases() -> None:
    plan = two_interchange_plan()
    policy = _policy(plan)
    jobs = [Job("d0", "g0", "d0", None, 100.0, release=1000.0), Job("d0", "g1", "d0", None, 50.0)]
    assert policy._run(0.0, 0, jobs) == 1150.0
    assert policy._run(2000.0, 0, jobs) == 2150.0
    assert policy._run(0.0, 0, jobs[::-1]) == 1100.0
