"""The executor (uavhitch.execute): exact replay, policies, verification, paired draws."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uavhitch.errors import DataUnavailableError, InvalidInputError
from uavhitch.execute import (
    POLICIES,
    FixedWaits,
    ReplanOptions,
    StageIWaits,
    execute_plan,
    execution_context,
    space_from_plan,
)
from uavhitch.execute.waits import alpha_from_wait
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
from uavhitch.pricing import PricingParams, waiting_time_seconds
from uavhitch.simulate import alpha_by_interchange, paired_difference, simulate_plan
from uavhitch.solver import solve
from uavhitch.verify import verify_plan

PRICING = PricingParams(slot_seconds=30.0)


@pytest.fixture(scope="module")
def network():
    import uavhitch.scenario as scen

    try:
        return scen.build_network("coquimbo", n_interchanges=30, n_routes=20, seed=3)
    except DataUnavailableError as exc:  # pragma: no cover
        pytest.skip(f"bundled city unavailable: {exc}")


def _scenario(network, *, seed: int, capacity: int = 1, packages: int = 16, uavs: int = 4):
    from uavhitch.scenario import UavParams, make_scenario

    return make_scenario(
        network,
        n_depots=2,
        n_packages=packages,
        n_uavs=uavs,
        uav=UavParams(speed=15.0, flight_budget=600.0),
        capacity=capacity,
        seed=seed,
    )


@pytest.fixture(scope="module")
def planned(network):
    scenario = _scenario(network, seed=5)
    return scenario, solve(scenario, planner="cabps").plan


def queue_plan() -> Plan:
    """Three UAVs planned through one interchange of capacity 1; u1 and u2 hold."""
    wait = 60.0
    nodes = {
        "d0": PlanNode("depot", 0.0, 0.0),
        "i0": PlanNode("interchange", 1000.0, 0.0, wait=wait),
        "i1": PlanNode("interchange", 5000.0, 0.0, wait=wait),
    }
    routes = {"r0": PlanRoute(("i0", "i1"), (0.0, 400.0))}
    uavs = []
    for k in range(3):
        g = f"g{k}"
        nodes[g] = PlanNode("package", 5000.0, 300.0 + 10.0 * k)
        arrive = 100.0 + 5.0 * k  # they reach i0 5 s apart, each boards when the last left
        board = 100.0 + k * wait
        legs: tuple = (FlyLeg("d0", "i0", arrive - 100.0, arrive),)
        if board > arrive:
            legs += (HoldLeg("i0", arrive, board),)
        legs += (RideLeg("r0", "i0", "i1", board, board + wait, board + wait + 400.0),)
        t = legs[-1].arrive
        legs += (FlyLeg("i1", g, t, t + nodes[g].y / 10.0),)
        t = legs[-1].arrive
        back = math.hypot(5000.0, nodes[g].y) / 10.0
        legs += (FlyLeg(g, "d0", t, t + back),)
        uavs.append(UavSchedule(f"u{k}", (Subtask("d0", g, "d0", 0.0 + 5.0 * k, t + back, legs),)))
    return Plan.build(
        planner="handmade",
        params=PlanParams(10.0, 2000.0, "round_trip", 1),
        nodes=nodes,
        routes=routes,
        uavs=uavs,
        failed=[],
    )


def _same_times(a: Plan, b: Plan) -> float:
    """Largest difference of any time stamp between two plans of the same shape."""
    worst = 0.0
    assert [u.id for u in a.uavs] == [u.id for u in b.uavs]
    for ua, ub in zip(a.uavs, b.uavs, strict=True):
        assert len(ua.subtasks) == len(ub.subtasks)
        for sa, sb in zip(ua.subtasks, ub.subtasks, strict=True):
            assert (sa.depot_from, sa.package, sa.depot_to) == (
                sb.depot_from,
                sb.package,
                sb.depot_to,
            )
            assert [leg.kind for leg in sa.legs] == [leg.kind for leg in sb.legs]
            worst = max(worst, abs(sa.start - sb.start), abs(sa.end - sb.end))
            for la, lb in zip(sa.legs, sb.legs, strict=True):
                worst = max(worst, abs(la.begin - lb.begin), abs(la.finish - lb.finish))
    return worst


def test_queue_plan_is_valid() -> None:
    assert verify_plan(queue_plan()) == []


@pytest.mark.parametrize("policy", ["open_loop", "ordered"])
def test_zero_variance_reproduces_a_plan_with_holds(policy: str) -> None:
    plan = queue_plan()
    ex = execute_plan(plan, policy=policy, waits=FixedWaits.from_plan(plan))
    assert verify_plan(ex) == []
    assert _same_times(plan, ex) <= 1e-9
    assert ex.makespan == pytest.approx(plan.makespan, abs=1e-9)
    assert ex.execution is not None and ex.execution["policy"] == policy


@pytest.mark.parametrize("policy", ["open_loop", "ordered"])
def test_zero_variance_reproduces_planned_scenarios(network, policy: str) -> None:
    for seed, capacity in ((5, 1), (6, 1), (7, 2)):
        scenario = _scenario(network, seed=seed, capacity=capacity, packages=20)
        plan = solve(scenario, planner="cabps").plan
        ex = execute_plan(plan, policy=policy, waits=FixedWaits.from_plan(plan))
        assert verify_plan(ex) == []
        assert _same_times(plan, ex) <= 1e-6
        assert ex.metrics["total_hold_time"] == pytest.approx(
            plan.metrics["total_hold_time"], abs=1e-6
        )


def _boarding_order(plan: Plan) -> dict[str, list[str]]:
    rows: dict[str, list[tuple[float, int, str]]] = {}
    for n, u in enumerate(plan.uavs):
        for sub in u.subtasks:
            for leg in sub.legs:
                if isinstance(leg, RideLeg):
                    rows.setdefault(leg.from_, []).append((leg.board, n, u.id))
    return {k: [uid for _, _, uid in sorted(v)] for k, v in rows.items()}


def test_ordered_keeps_the_planned_order_and_open_loop_does_not(planned) -> None:
    scenario, plan = planned
    waits = StageIWaits(alpha_by_interchange(scenario), scenario.pricing)
    want = _boarding_order(plan)
    assert any(len(v) > 1 for v in want.values())  # some interchange is shared
    open_differs = 0
    for run in range(20):
        ex = execute_plan(plan, policy="ordered", waits=waits, run=run)
        assert verify_plan(ex) == []
        assert _boarding_order(ex) == want
        open_differs += _boarding_order(execute_plan(plan, waits=waits, run=run)) != want
    assert open_differs > 0


@settings(
    max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(seed=st.integers(0, 10_000), capacity=st.integers(1, 2), run=st.integers(0, 10_000))
def test_every_executed_run_of_every_policy_verifies(network, seed, capacity, run) -> None:
    scenario = _scenario(network, seed=seed, capacity=capacity, packages=12, uavs=3)
    plan = solve(scenario, planner="cabps").plan
    waits = StageIWaits(alpha_by_interchange(scenario), scenario.pricing)
    context = execution_context(plan)
    for policy in POLICIES:
        ex = execute_plan(plan, policy=policy, waits=waits, seed=seed, run=run, context=context)
        assert verify_plan(ex) == [], policy
        # every package delivered or failed exactly once, the plan's failures kept
        assert ex.delivered + len(ex.failed) == plan.delivered + len(plan.failed)
        assert {f.package for f in plan.failed} <= {f.package for f in ex.failed}
        assert ex.delivered == plan.delivered or policy == "replan"


def test_replan_with_a_uav_the_plan_leaves_idle(network) -> None:
    # More UAVs than packages: some UAVs have no subtask, hence no known depot; Layer 1
    # in the loop must leave them idle rather than fail on them (it raised KeyError).
    scenario = _scenario(network, seed=11, packages=3, uavs=6)
    plan = solve(scenario, planner="cabps").plan
    assert any(not u.subtasks for u in plan.uavs)
    waits = StageIWaits(alpha_by_interchange(scenario), scenario.pricing)
    context = execution_context(plan)
    for run in range(5):
        ex = execute_plan(plan, policy="replan", waits=waits, seed=1, run=run, context=context)
        assert verify_plan(ex) == []
        assert ex.delivered + len(ex.failed) == plan.delivered + len(plan.failed)
        idle = {u.id for u in plan.uavs if not u.subtasks}
        assert all(not u.subtasks for u in ex.uavs if u.id in idle)


def test_executed_run_round_trips_through_json(planned) -> None:
    scenario, plan = planned
    waits = StageIWaits(alpha_by_interchange(scenario), scenario.pricing)
    ex = execute_plan(plan, policy="replan", waits=waits, seed=1, run=2)
    text = ex.to_json()
    data = json.loads(text)
    assert data["execution"] == {"policy": "replan", "seed": 1, "run": 2, "slot_seconds": 30.0}
    assert Plan.from_json(text).to_json() == text
    assert verify_plan(data) == []
    rides = [leg for u in data["uavs"] for s in u["subtasks"] for leg in s["legs"]]
    assert all("slots" in leg for leg in rides if leg["kind"] == "ride")


def test_verifier_rejects_a_tampered_executed_run(planned) -> None:
    scenario, plan = planned
    waits = StageIWaits(alpha_by_interchange(scenario), scenario.pricing)
    data = json.loads(execute_plan(plan, policy="open_loop", waits=waits, run=3).to_json())
    ride = next(
        leg
        for u in data["uavs"]
        for s in u["subtasks"]
        for leg in s["legs"]
        if leg["kind"] == "ride"
    )
    ride["slots"] += 1  # the realised wait no longer matches its slot count
    assert any("slots" in v for v in verify_plan(data))
    ride["slots"] -= 1
    data["params"]["flight_budget"] = 10.0  # the flights now break the budget
    assert any("budget" in v for v in verify_plan(data))


def test_same_seed_same_bytes_and_paired_draws(planned) -> None:
    scenario, plan = planned
    waits = StageIWaits(alpha_by_interchange(scenario), scenario.pricing)
    for policy in POLICIES:
        a = execute_plan(plan, policy=policy, waits=waits, seed=4, run=7)
        b = execute_plan(plan, policy=policy, waits=waits, seed=4, run=7)
        c = execute_plan(plan, policy=policy, waits=waits, seed=4, run=8)
        assert a.to_json() == b.to_json()
        assert a.to_json() != c.to_json()
    # the k-th boarding at an interchange draws the same wait under every policy
    draws = {}
    for policy in ("open_loop", "ordered"):
        ex = execute_plan(plan, policy=policy, waits=waits, seed=4, run=7)
        per_node: dict[str, list[tuple[float, int | None]]] = {}
        for u in ex.uavs:
            for s in u.subtasks:
                for leg in s.legs:
                    if isinstance(leg, RideLeg):
                        per_node.setdefault(leg.from_, []).append((leg.board, leg.slots))
        draws[policy] = {k: sorted(v) for k, v in per_node.items()}
    for node, rows in draws["ordered"].items():
        ordered_slots = [s for _, s in rows]
        open_slots = [s for _, s in draws["open_loop"][node]]
        assert ordered_slots == open_slots  # same stream, boardings in time order


def test_simulate_pairs_policies_and_verifies(planned) -> None:
    scenario, plan = planned
    alpha = alpha_by_interchange(scenario)
    res = {
        p: simulate_plan(
            plan, alpha=alpha, pricing=scenario.pricing, runs=8, seed=2, policy=p, verify=True
        )
        for p in POLICIES
    }
    for p, r in res.items():
        assert r.invalid_runs == 0
        d = r.to_dict()
        assert d["policy"] == p
        assert set(d) >= {"makespan", "total_queue", "runs", "seed", "rides"}
        assert d["makespan"]["planned"] == plan.makespan
    mean, lo, hi = paired_difference(res["open_loop"], res["open_loop"])
    assert (mean, lo, hi) == (0.0, 0.0, 0.0)
    mean, lo, hi = paired_difference(res["open_loop"], res["replan"])
    assert lo <= mean <= hi
    again = simulate_plan(plan, alpha=alpha, pricing=scenario.pricing, runs=8, seed=2)
    assert np.array_equal(again.makespan, res["open_loop"].makespan)


def test_replan_without_reallocation_keeps_every_uavs_packages(planned) -> None:
    scenario, plan = planned
    waits = StageIWaits(alpha_by_interchange(scenario), scenario.pricing)
    for longest_first in (False, True):
        options = ReplanOptions(reallocate=False, longest_first=longest_first)
        ex = execute_plan(plan, policy="replan", waits=waits, run=1, options=options)
        assert verify_plan(ex) == []
        assert ex.metrics["moves"] == 0
        for u, v in zip(plan.uavs, ex.uavs, strict=True):
            mine = [s.package for s in u.subtasks if s.package]
            done = [s.package for s in v.subtasks if s.package]
            assert sorted(done) == sorted(mine)
            if not longest_first:
                assert done == mine


def test_longest_first_sequences_round_trips_by_decreasing_duration(planned) -> None:
    from uavhitch.execute import execution_context
    from uavhitch.execute._engine import Job
    from uavhitch.execute.policies import Replan

    _, plan = planned
    ctx = execution_context(plan)
    policy = Replan(ctx.index, ctx.times, ReplanOptions())
    d0, d1 = ctx.index.depots[0], ctx.index.depots[1]
    g = ctx.index.packages
    agenda = [
        Job(d0, g[0], d0, None, 100.0),
        Job(d0, g[1], d0, None, 300.0),
        Job(d0, g[2], d1, None, 50.0),  # not a round trip: the blocks end here
        Job(d1, g[3], d1, None, 10.0),
        Job(d1, g[4], d1, None, 20.0),
    ]
    out = policy._longest_first(agenda)
    assert [j.package for j in out] == [g[1], g[0], g[2], g[4], g[3]]


def test_space_from_plan_recovers_the_planners_space(planned) -> None:
    scenario, plan = planned
    from uavhitch.planning import SearchSpace

    ours = space_from_plan(plan).space
    theirs = SearchSpace.from_scenario(scenario)
    assert np.array_equal(ours.wait, theirs.wait)
    assert np.allclose(ours.points_xy, theirs.points_xy)
    assert np.allclose(ours.fly_pi, theirs.fly_pi)
    assert [r.stops for r in ours.routes] == [r.stops for r in theirs.routes]


@pytest.mark.parametrize("alpha", [0.02, 0.1, 0.3, 0.77, 1.0])
def test_alpha_from_wait_inverts_stage_one(alpha: float) -> None:
    wait = float(waiting_time_seconds([alpha], PRICING)[0])
    assert alpha_from_wait(wait, PRICING) == pytest.approx(alpha, rel=1e-9)


def test_bad_input_is_named() -> None:
    plan = queue_plan()
    with pytest.raises(InvalidInputError, match="unknown policy 'fast'"):
        execute_plan(plan, policy="fast", waits=FixedWaits.from_plan(plan))
    with pytest.raises(InvalidInputError, match="interval"):
        ReplanOptions(interval=0.0)
    with pytest.raises(InvalidInputError, match="'i0'"):
        execute_plan(plan, waits=StageIWaits({}, PRICING))
    with pytest.raises(InvalidInputError, match="below the expected wait at alpha = 1"):
        alpha_from_wait(0.5, PRICING)


def scheduled_plan(arrive: float = 100.0) -> Plan:
    """One UAV rides a bus leaving i0 every 300 s (from t = 50 s) to i1."""
    from uavhitch.network.timetable import expected_wait, stop_departures

    departures = tuple(50.0 + 300.0 * k for k in range(12))
    window = 3600.0
    times = (0.0, 400.0)
    wait = tuple(expected_wait(stop_departures(departures, times, k), window) for k in range(2))
    nodes = {
        "d0": PlanNode("depot", 0.0, 0.0),
        "i0": PlanNode("interchange", 1000.0, 0.0, wait=999.0),  # not used: the route's is
        "i1": PlanNode("interchange", 5000.0, 0.0, wait=999.0),
        "g0": PlanNode("package", 5000.0, 300.0),
    }
    routes = {"bus": PlanRoute(("i0", "i1"), times, departures, window, wait)}
    board, w = arrive, wait[0]
    legs = (
        FlyLeg("d0", "i0", arrive - 100.0, arrive),
        RideLeg("bus", "i0", "i1", board, board + w, board + w + 400.0),
    )
    t = legs[-1].arrive
    legs += (FlyLeg("i1", "g0", t, t + 30.0),)
    back = math.hypot(5000.0, 300.0) / 10.0
    legs += (FlyLeg("g0", "d0", t + 30.0, t + 30.0 + back),)
    sub = Subtask("d0", "g0", "d0", arrive - 100.0, t + 30.0 + back, legs)
    return Plan.build(
        planner="handmade",
        params=PlanParams(10.0, 2000.0, "round_trip", 1),
        nodes=nodes,
        routes=routes,
        uavs=[UavSchedule("u0", (sub,))],
        failed=[],
    )


def test_scheduled_rides_leave_at_the_next_departure() -> None:
    from uavhitch.execute import TimetableWaits

    plan = scheduled_plan()
    assert verify_plan(plan) == []
    # zero variance: the timetable's expected wait, as planned
    ex = execute_plan(plan, policy="ordered", waits=FixedWaits.from_plan(plan))
    assert _same_times(plan, ex) <= 1e-9
    # the clock known: the UAV ready at 100 s takes the bus of 350 s (50 + 300)
    waits = TimetableWaits(plan, StageIWaits({"i0": 0.5, "i1": 0.5}, PRICING))
    ex = execute_plan(plan, waits=waits)
    ride = next(leg for leg in ex.uavs[0].subtasks[0].legs if isinstance(leg, RideLeg))
    assert (ride.board, ride.depart) == (100.0, 350.0)
    assert verify_plan(ex) == []
    data = json.loads(ex.to_json())
    for leg in data["uavs"][0]["subtasks"][0]["legs"]:
        if leg["kind"] == "ride":
            leg["depart"] -= 10.0  # no bus leaves then
            leg["arrive"] -= 10.0
    assert any("no departure of its route" in v for v in verify_plan(data))
    # past the last departure (3350 s) the timetable repeats with its window
    late = scheduled_plan(arrive=3400.0)
    ride = next(
        leg
        for leg in execute_plan(late, waits=waits).uavs[0].subtasks[0].legs
        if isinstance(leg, RideLeg)
    )
    assert ride.depart == pytest.approx(50.0 + 3600.0)
