"""Stochastic execution of plans (uavhitch.simulate)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavhitch.errors import InvalidInputError
from uavhitch.plan import (
    FlyLeg,
    Plan,
    PlanNode,
    PlanParams,
    PlanRoute,
    RideLeg,
    Subtask,
    UavSchedule,
)
from uavhitch.pricing import PricingParams, expected_wait_slots, waiting_time_seconds
from uavhitch.simulate import WaitSampler, simulate_plan
from uavhitch.verify import verify_plan

SPEED = 10.0
PRICING = PricingParams(slot_seconds=30.0)


def ride_plan(n_uavs: int = 1, *, capacity: int = 1, alpha: float = 0.3) -> Plan:
    """Each UAV: d0 → i0, ride r0 i0 → i1, i1 → g_k, g_k → d0 (all boarding i0 at 100 s)."""
    wait = float(waiting_time_seconds([alpha], PRICING)[0])
    nodes = {
        "d0": PlanNode("depot", 0.0, 0.0),
        "i0": PlanNode("interchange", 1000.0, 0.0, wait=wait),
        "i1": PlanNode("interchange", 5000.0, 0.0, wait=wait),
    }
    routes = {"r0": PlanRoute(("i0", "i1"), (0.0, 400.0))}
    uavs = []
    t_board = 100.0
    for k in range(n_uavs):
        g = f"g{k}"
        nodes[g] = PlanNode("package", 5000.0, 300.0 + 10.0 * k)
        start = t_board + k * (wait + 1.0) if capacity == 1 else t_board
        dist_back = math.hypot(5000.0, nodes[g].y)
        legs = (
            FlyLeg("d0", "i0", start - 100.0, start),
            RideLeg("r0", "i0", "i1", start, start + wait, start + wait + 400.0),
        )
        t = legs[-1].arrive
        legs += (FlyLeg("i1", g, t, t + nodes[g].y / SPEED),)
        t = legs[-1].arrive
        legs += (FlyLeg(g, "d0", t, t + dist_back / SPEED),)
        sub = Subtask("d0", g, "d0", start - 100.0, legs[-1].arrive, legs)
        uavs.append(UavSchedule(f"u{k}", (sub,)))
    return Plan.build(
        planner="handmade",
        params=PlanParams(SPEED, 2000.0, "round_trip", capacity),
        nodes=nodes,
        routes=routes,
        uavs=uavs,
        failed=[],
    )


def fly_only_plan() -> Plan:
    nodes = {"d0": PlanNode("depot", 0.0, 0.0), "g0": PlanNode("package", 300.0, 400.0)}
    legs = (FlyLeg("d0", "g0", 0.0, 50.0), FlyLeg("g0", "d0", 50.0, 100.0))
    sub = Subtask("d0", "g0", "d0", 0.0, 100.0, legs)
    return Plan.build(
        planner="handmade",
        params=PlanParams(SPEED, 200.0, "per_leg", 1),
        nodes=nodes,
        routes={},
        uavs=[UavSchedule("u0", (sub,))],
        failed=[],
    )


def test_handmade_plans_are_valid() -> None:
    assert verify_plan(ride_plan(1)) == []
    assert verify_plan(ride_plan(3)) == []
    assert verify_plan(ride_plan(3, capacity=3)) == []
    assert verify_plan(fly_only_plan()) == []


@pytest.mark.parametrize("alpha", [0.05, 0.3, 0.9, 0.99, 1.0])
def test_sampler_survival_gives_the_pricing_modules_expected_wait(alpha: float) -> None:
    sampler = WaitSampler(alpha, PRICING)
    exact = expected_wait_slots(alpha, b=PRICING.b, rho=PRICING.rho, horizon=None)
    assert sampler.expected_slots() == pytest.approx(exact, rel=1e-9, abs=1e-12)


def test_without_rides_execution_is_the_plan() -> None:
    result = simulate_plan(fly_only_plan(), alpha={}, pricing=PRICING, runs=5, seed=1)
    assert np.all(result.makespan == 100.0)
    assert np.all(result.total_payment == 0.0)
    assert np.all(result.mean_delivery_time == 50.0)


def test_mean_realised_wait_matches_the_planned_expected_wait() -> None:
    plan = ride_plan(1, alpha=0.3)
    res = simulate_plan(plan, alpha={"i0": 0.3}, pricing=PRICING, runs=4000, seed=7)
    _, lo, hi = res.mean_ci("mean_wait_per_ride", z=3.29)  # 99.9 %
    planned = res.planned["mean_wait_per_ride"]
    assert lo <= planned <= hi
    # makespan moves with the realised wait, one for one
    planned_rest = plan.makespan - planned
    assert np.allclose(res.makespan - res.total_wait, planned_rest)


def test_capacity_makes_later_uavs_queue() -> None:
    one = simulate_plan(
        ride_plan(3, capacity=1, alpha=0.1), alpha={"i0": 0.1}, pricing=PRICING, runs=200, seed=3
    )
    three = simulate_plan(
        ride_plan(3, capacity=3, alpha=0.1), alpha={"i0": 0.1}, pricing=PRICING, runs=200, seed=3
    )
    assert np.all(three.total_queue == 0.0)
    assert one.total_queue.mean() > 0.0


def test_same_seed_same_result_and_different_seed_differs() -> None:
    plan = ride_plan(2, alpha=0.3)
    a = simulate_plan(plan, alpha={"i0": 0.3}, pricing=PRICING, runs=50, seed=11)
    b = simulate_plan(plan, alpha={"i0": 0.3}, pricing=PRICING, runs=50, seed=11)
    c = simulate_plan(plan, alpha={"i0": 0.3}, pricing=PRICING, runs=50, seed=12)
    assert np.array_equal(a.makespan, b.makespan)
    assert not np.array_equal(a.makespan, c.makespan)
    assert a.to_dict() == b.to_dict()


def test_bad_input() -> None:
    plan = ride_plan(1)
    with pytest.raises(InvalidInputError, match="'i0'"):
        simulate_plan(plan, alpha={}, pricing=PRICING)
    with pytest.raises(InvalidInputError, match="'i0'"):
        simulate_plan(plan, alpha={"i0": 1.5}, pricing=PRICING)
    with pytest.raises(InvalidInputError, match="runs"):
        simulate_plan(plan, alpha={"i0": 0.5}, pricing=PRICING, runs=0)
