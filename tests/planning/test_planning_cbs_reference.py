"""The improved :func:`uavhitch.planning.cbs.plan_cbs` against basic CBS.

:func:`uavhitch.planning.cbs_basic.plan_cbs_basic` is the planner as of commit 468d9e0,
before the ICBS changes (independence detection, best-first on the sum of end times,
binary branching on the first conflict, per-round low-level cache). It is exhaustive
(its children cover every conflict-free plan), so on instances where both finish the
two must return the same optimal round cost.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence

import numpy as np
import pytest
from _planning_synth import random_space
from _rules import plan_rule_violations
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.errors import NoPathError
from uavhitch.planning import plan_tours
from uavhitch.planning._subtask import search_subtask
from uavhitch.planning.cbs import (
    _evaluate,
    _LowLevel,
    _Node,
    count_conflicts,
    find_cliques,
    find_conflict,
    plan_cbs,
)
from uavhitch.planning.cbs_basic import plan_cbs_basic as _reference_cbs
from uavhitch.planning.planner import (
    Outcome,
    PlannerOptions,
    SubtaskFailure,
    SubtaskPath,
    SubtaskRequest,
)
from uavhitch.planning.reservations import ReservationTable
from uavhitch.planning.search import SearchCounters
from uavhitch.planning.space import SearchSpace
from uavhitch.verify import verify_plan

_TIMEOUT = "CBS found no conflict-free round within its limit"


def _space(seed: int, n_i: int, capacity: int, mode: str) -> SearchSpace:
    # one depot, long waits, budgets that make rides necessary: many conflicts
    return random_space(
        seed,
        n_interchanges=n_i,
        n_routes=max(3, n_i // 3),
        n_depots=1,
        n_packages=6,
        size=5000.0,
        budget=400.0 if mode == "per_leg" else 320.0,
        mode=mode,
        capacity=capacity,
        wait=(60.0, 200.0),
        vehicle=(1.5, 3.0),
        max_stops=6,
    )


def _round(n: int, seed: int) -> list[SubtaskRequest]:
    reqs = [SubtaskRequest(k, 0, k, 0, float((seed * 7 + 13 * k) % 30)) for k in range(n)]
    return sorted(reqs, key=lambda r: (r.start, r.uav))


def _table(space: SearchSpace, seed: int, prefill: bool) -> ReservationTable:
    table = ReservationTable(space.n_interchanges, space.capacity)
    if prefill:
        i = seed % space.n_interchanges
        table.add(i, 20.0, 20.0 + float(space.wait[i]))
    return table


def _finished(out: Sequence[Outcome]) -> bool:
    return not any(isinstance(o, SubtaskFailure) and _TIMEOUT in o.reason for o in out)


def _round_cost(out: Sequence[Outcome]) -> float:
    return sum(o.end for o in out if isinstance(o, SubtaskPath))


_instances = given(
    st.integers(0, 10**5),
    st.integers(8, 30),
    st.sampled_from([1, 2]),
    st.sampled_from(["per_leg", "round_trip"]),
    st.integers(2, 6),
    st.booleans(),
)


@settings(max_examples=60, deadline=None)
@_instances
def test_new_cbs_round_cost_equals_reference_optimum(seed, n_i, capacity, mode, n, prefill):
    _check_against_reference(seed, n_i, capacity, mode, n, prefill)


def test_new_cbs_equals_reference_on_a_sweep_with_conflicts() -> None:
    """40 fixed draws of the property test; many of them must really branch."""
    rng = np.random.default_rng(5)
    branched = 0
    for _ in range(40):
        seed, n_i = int(rng.integers(10**5)), int(rng.integers(8, 31))
        cap, mode = int(rng.choice([1, 2])), str(rng.choice(["per_leg", "round_trip"]))
        n, prefill = int(rng.integers(2, 7)), bool(rng.integers(2))
        branched += _check_against_reference(seed, n_i, cap, mode, n, prefill) > 0
    assert branched >= 6


def _check_against_reference(
    seed: int, n_i: int, capacity: int, mode: str, n: int, prefill: bool
) -> int:
    """Both CBS on one round; equal optimal costs. Returns the reference's node count."""
    space = _space(seed, n_i, capacity, mode)
    reqs = _round(n, seed)
    t_ref, t_new = _table(space, seed, prefill), _table(space, seed, prefill)
    c_ref = SearchCounters()
    ref = _reference_cbs(
        space,
        reqs,
        t_ref,
        options=PlannerOptions(cbs_time_limit=30.0, cbs_max_nodes=3000),
        counters=c_ref,
    )
    new = plan_cbs(
        space, reqs, t_new, options=PlannerOptions(cbs_time_limit=30.0), counters=SearchCounters()
    )
    # the new CBS finishes these tiny rounds (the reference may run out of nodes)
    assert _finished(new)
    placed = {k: o for k, o in enumerate(new) if isinstance(o, SubtaskPath)}
    assert find_conflict(space, _table(space, seed, prefill), placed) is None
    if _finished(ref):
        # the same subtasks are feasible, and both rounds are optimal: equal costs
        assert [type(o) for o in new] == [type(o) for o in ref]
        assert _round_cost(new) == pytest.approx(_round_cost(ref), rel=1e-9, abs=1e-6)
    return c_ref.cbs_nodes


@settings(max_examples=30, deadline=None)
@_instances
def test_clique_bound_is_admissible_at_the_root(seed, n_i, capacity, mode, n, prefill):
    """h(root) <= optimum - g(root), the optimum from the reference CBS."""
    space = _space(seed, n_i, capacity, mode)
    reqs = _round(n, seed)
    table = _table(space, seed, prefill)
    root = {}
    for a, r in enumerate(reqs):
        try:
            root[a] = search_subtask(space, r, table, max_rides=None)
        except NoPathError:
            continue
    low = _LowLevel(space, reqs, table, SearchCounters(), time.perf_counter() + 60.0)
    node = _Node({}, dict(root), sum(p.end for p in root.values()))
    _evaluate(space, table, node, low, PlannerOptions())
    # conflict-free exactly when there is no clique; the first clique is find_conflict's
    assert (node.cliques == ()) == (find_conflict(space, table, root) is None)
    assert (node.cliques == ()) == (count_conflicts(space, table, root) == 0)
    assert node.h >= 0.0
    ref = _reference_cbs(
        space,
        reqs,
        _table(space, seed, prefill),
        options=PlannerOptions(cbs_time_limit=30.0, cbs_max_nodes=3000),
        counters=SearchCounters(),
    )
    if _finished(ref):
        assert node.g + node.h <= _round_cost(ref) + 1e-6


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 10**5), st.integers(8, 30), st.sampled_from([1, 2]), st.integers(2, 6))
def test_new_cbs_plans_are_valid(seed, n_i, capacity, n_uavs) -> None:
    space = _space(seed, n_i, capacity, "per_leg")
    # the six packages spread over the tours: later rounds start from earlier ends
    tours = [[(0, 1 + g, 0) for g in range(6)[k::n_uavs]] for k in range(n_uavs)]
    res = plan_tours(space, tours, planner="cbs")
    data = json.loads(res.plan.to_json())
    assert verify_plan(data) == []
    assert plan_rule_violations(data) == []
    assert not any(_TIMEOUT in f.reason for f in res.plan.failed)
    cab = plan_tours(space, tours, planner="cabps")
    assert res.plan.delivered == cab.plan.delivered


def test_time_limit_is_checked_between_low_level_searches(monkeypatch) -> None:
    """A hard round (16 UAVs, one depot, every improvement off) stops near its limit."""
    space = random_space(
        3,
        n_interchanges=12,
        n_routes=6,
        n_depots=1,
        n_packages=16,
        size=5000.0,
        budget=260.0,
        capacity=1,
        wait=(60.0, 200.0),
        vehicle=(1.5, 3.0),
        max_stops=5,
    )
    reqs = [SubtaskRequest(k, 0, k, 0, 0.0) for k in range(16)]
    limit = 0.3
    t0 = time.perf_counter()
    out = plan_cbs(
        space,
        reqs,
        ReservationTable(12, 1),
        options=PlannerOptions(
            cbs_time_limit=limit, cbs_heuristic=False, cbs_cardinal=False, cbs_bypass=False
        ),
        counters=SearchCounters(),
    )
    elapsed = time.perf_counter() - t0
    assert elapsed < limit + 0.5
    assert all(isinstance(o, SubtaskFailure) for o in out)
    reasons = [o.reason for o in out if isinstance(o, SubtaskFailure)]
    timed_out = [r for r in reasons if r.startswith("CBS")]
    assert set(timed_out) == {f"{_TIMEOUT} (0.3 s)"} and len(timed_out) >= 2
    # the others are out of reach whatever the round does
    assert all(r.startswith("no path within the flight budget") for r in reasons if "CBS" not in r)


def test_find_cliques_lists_every_overflow() -> None:
    """Three UAVs overlapping at one interchange of capacity 1: one clique of three."""
    space = _space(1, 8, 1, "per_leg")
    req = SubtaskRequest(0, 0, 0, 0, 0.0)

    def occ(*ivs):
        return SubtaskPath(req, 0, 0.0, 0.0, (), tuple(ivs), 0.0)

    paths = {0: occ((2, 0.0, 100.0)), 1: occ((2, 10.0, 110.0)), 2: occ((2, 20.0, 120.0))}
    table = ReservationTable(8, 1)
    cl = find_cliques(space, table, paths)
    assert [(q.i, q.tau, [a for a, _, _ in q.members], q.need) for q in cl] == [
        (2, 10.0, [0, 1], 2),
        (2, 20.0, [0, 1, 2], 2),
    ]
    assert cl[1].excess == 2 and cl[1].end == 100.0
    assert find_conflict(space, table, paths) == (2, [(0, 0.0), (1, 10.0)], 100.0)
    # a fixed reservation raises the overflow: capacity 1 is taken by it
    table.add(2, 105.0, 200.0)
    cl = find_cliques(space, table, {1: paths[1], 2: paths[2]})
    assert [(q.tau, [a for a, _, _ in q.members], q.need, q.fixed_ends) for q in cl] == [
        (20.0, [1, 2], 2, ()),
        (105.0, [1, 2], 1, (200.0,)),
    ]
    assert cl[1].excess == 2 and cl[1].end == 110.0


@pytest.mark.parametrize("seed", [6, 11, 15])
def test_ten_uavs_one_depot_same_optimum_far_fewer_nodes(seed: int) -> None:
    """Rounds where the reference needs thousands of nodes: same optimum, < 1/4 nodes."""
    space = random_space(
        seed,
        n_interchanges=12,
        n_routes=6,
        n_depots=1,
        n_packages=10,
        size=5000.0,
        budget=400.0,
        capacity=1,
        wait=(60.0, 200.0),
        vehicle=(1.5, 3.0),
        max_stops=5,
    )
    reqs = [SubtaskRequest(k, 0, k, 0, 0.0) for k in range(10)]
    c_ref, c_new = SearchCounters(), SearchCounters()
    opts = PlannerOptions(cbs_time_limit=60.0, cbs_max_nodes=30000)
    ref = _reference_cbs(space, reqs, ReservationTable(12, 1), options=opts, counters=c_ref)
    table = ReservationTable(12, 1)
    new = plan_cbs(space, reqs, table, options=opts, counters=c_new)
    assert _finished(ref) and _finished(new)
    assert _round_cost(new) == pytest.approx(_round_cost(ref), rel=1e-9, abs=1e-6)
    assert c_ref.cbs_nodes > 1000 and 4 * c_new.cbs_nodes < c_ref.cbs_nodes
    placed = {k: o for k, o in enumerate(new) if isinstance(o, SubtaskPath)}
    assert find_conflict(space, ReservationTable(12, 1), placed) is None
