"""Reference CBS (the planner as of commit 468d9e0, before the ICBS changes) and
property tests of the improved :func:`uavhitch.planning.cbs.plan_cbs` against it.

``_reference_cbs`` is a verbatim copy of the old high level (independence detection,
best-first on the sum of end times, binary branching on the first conflict, per-round
low-level cache). It is exhaustive (its children cover every conflict-free plan), so on
instances where both finish the two must return the same optimal round cost.
"""

from __future__ import annotations

import heapq
import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from uavhitch.errors import NoPathError, SearchTimeoutError
from uavhitch.planning._subtask import (
    Outcome,
    PlannerOptions,
    SubtaskFailure,
    SubtaskPath,
    SubtaskRequest,
    search_subtask,
)
from uavhitch.planning.reservations import ReservationTable
from uavhitch.planning.search import SearchCounters
from uavhitch.planning.space import SearchSpace

logger = logging.getLogger(__name__)

Constraints = Mapping[int, tuple[tuple[float, float], ...]]


def _ref_find_conflict(
    space: SearchSpace,
    table: ReservationTable,
    paths: Mapping[int, SubtaskPath],
) -> tuple[int, list[tuple[int, float]], float] | None:
    """The first occupancy conflict of ``paths`` over the fixed ``table``.

    Returns
    -------
    tuple or None
        ``(interchange, [(agent, start), ...], E)``: the agents to branch on with their
        occupancy starts, and the end of the forbidden start intervals; ``None`` when
        the paths are conflict-free.
    """
    by_i: dict[int, list[tuple[float, float, int]]] = {}
    for a in sorted(paths):
        for i, s, e in paths[a].occupancy:
            by_i.setdefault(i, []).append((s, e, a))
    best: tuple[float, int] | None = None
    found = None
    cap = space.capacity
    for i in sorted(by_i):
        mine = by_i[i]
        lo = min(s for s, _, _ in mine)
        hi = max(e for _, e, _ in mine)
        fixed = [(s, e) for s, e in table.intervals(i) if e > lo and s < hi]
        starts = sorted({s for s, _, _ in mine} | {s for s, _ in fixed if s >= lo})
        for tau in starts:
            if best is not None and (tau, i) >= best:
                break
            phi = [(s, e) for s, e in fixed if s <= tau < e]
            agents = sorted(((a, s, e) for s, e, a in mine if s <= tau < e))
            if len(phi) + len(agents) > cap:
                need = cap - len(phi) + 1
                chosen = agents[:need]
                end = min([e for _, e in phi] + [e for _, _, e in chosen])
                best = (tau, i)
                found = (i, [(a, s) for a, s, _ in chosen], end)
                break
    return found


def _ref_count_conflicts(
    space: SearchSpace, table: ReservationTable, paths: Mapping[int, SubtaskPath]
) -> int:
    """How many occupancy starts of ``paths`` find their interchange already full.

    Used only to break ties between conflict-tree nodes of equal cost (fewer
    conflicts first), which keeps CBS optimal.
    """
    by_i: dict[int, list[tuple[float, float]]] = {}
    for p in paths.values():
        for i, s, e in p.occupancy:
            by_i.setdefault(i, []).append((s, e))
    n = 0
    for i, mine in by_i.items():
        lo = min(s for s, _ in mine)
        hi = max(e for _, e in mine)
        ivs = mine + [(s, e) for s, e in table.intervals(i) if e > lo and s < hi]
        for s, _ in mine:
            if sum(1 for a, b in ivs if a <= s < b) > space.capacity:
                n += 1
    return n


def _reference_cbs(
    space: SearchSpace,
    requests: Sequence[SubtaskRequest],
    table: ReservationTable,
    *,
    options: PlannerOptions,
    counters: SearchCounters,
) -> list[Outcome]:
    """The ``cbs`` planner: an optimal (sum of end times) conflict-free round.

    Independence detection (Standley 2010) splits the round: every agent starts alone
    with its own optimum; when the paths of different groups conflict, their groups
    merge and CBS re-solves the merged group. The objective is a sum over agents and
    each group's optimum bounds its agents' cost in any joint plan from below, so the
    union of the group optima, once conflict-free, is optimal for the round.
    """
    t_begin = time.perf_counter()
    deadline = t_begin + options.cbs_time_limit
    outcomes: list[Outcome | None] = [None] * len(requests)
    root: dict[int, SubtaskPath] = {}
    for a, req in enumerate(requests):
        try:
            root[a] = search_subtask(space, req, table, max_rides=None, counters=counters)
        except NoPathError as exc:  # infeasible whatever the others do: holds use no flight
            outcomes[a] = SubtaskFailure(req, str(exc))
    group_of = {a: a for a in root}
    members: dict[int, list[int]] = {a: [a] for a in root}
    solution: dict[int, SubtaskPath] | None = dict(root)
    failure: str | None = None
    # low-level results of this round by (agent, constraints): the table is fixed
    # during the round, so a result depends on nothing else
    cache: dict[tuple[int, Any], SubtaskPath | None] = {}
    while solution is not None:
        found = _ref_find_conflict(space, table, solution)
        if found is None:
            break
        # the chosen agents alone overflow the interchange, and no group's own
        # solution does: they belong to two groups or more
        gids = sorted({group_of[a] for a, _ in found[1]})
        if len(gids) < 2:  # pragma: no cover - a group's own solution is conflict-free
            raise RuntimeError("CBS group solution has an internal conflict")
        keep = gids[0]
        for g in gids[1:]:
            for a in members.pop(g):
                group_of[a] = keep
                members[keep].append(a)
        group = sorted(members[keep])
        sub, failure = _ref_cbs_group(
            space,
            requests,
            group,
            {a: root[a] for a in group},
            table,
            deadline,
            options,
            counters,
            cache,
        )
        if sub is None:
            solution = None
            break
        solution.update(sub)
    elapsed = time.perf_counter() - t_begin
    share = elapsed / max(1, len(requests))
    result: list[Outcome] = []
    for a, req in enumerate(requests):
        out = outcomes[a]
        if out is not None:
            result.append(replace(out, seconds=share))
        elif solution is None:
            result.append(SubtaskFailure(req, failure or "CBS failed", share))
        else:
            path = solution[a]
            table.add_all(path.occupancy)
            result.append(replace(path, seconds=share))
    if failure:
        logger.warning("%s (round of %d subtasks)", failure, len(requests))
    return result


def _ref_cbs_group(
    space: SearchSpace,
    requests: Sequence[SubtaskRequest],
    group: Sequence[int],
    root: dict[int, SubtaskPath],
    table: ReservationTable,
    deadline: float,
    options: PlannerOptions,
    counters: SearchCounters,
    cache: dict[tuple[int, Any], SubtaskPath | None],
) -> tuple[dict[int, SubtaskPath] | None, str | None]:
    """Best-first CBS over the agents of ``group``; ``(None, reason)`` past the limits."""
    seq = 0
    heap: list[tuple[float, int, int]] = [
        (_ref_cost(root), _ref_count_conflicts(space, table, root), seq)
    ]
    store: dict[
        int, tuple[dict[int, dict[int, tuple[tuple[float, float], ...]]], dict[int, SubtaskPath]]
    ] = {seq: ({}, root)}
    expanded = 0
    try:
        while heap:
            _, _, node = heapq.heappop(heap)
            cons, paths = store.pop(node)
            expanded += 1
            conflict = _ref_find_conflict(space, table, paths)
            if conflict is None:
                return paths, None
            over_time = time.perf_counter() > deadline
            if over_time or expanded >= options.cbs_max_nodes:
                limit = (
                    f"{options.cbs_time_limit:g} s"
                    if over_time
                    else f"{options.cbs_max_nodes} nodes"
                )
                msg = f"CBS found no conflict-free round within its limit ({limit})"
                return None, str(SearchTimeoutError(msg))
            i, chosen, end = conflict
            for a, s in chosen:
                mine = dict(cons.get(a, {}))
                mine[i] = tuple(sorted((*mine.get(i, ()), (s, end))))
                key = (a, tuple(sorted(mine.items())))
                if key not in cache:  # the same constraint sets recur across branches
                    try:
                        cache[key] = search_subtask(
                            space,
                            requests[a],
                            table,
                            max_rides=None,
                            forbidden=mine,
                            counters=counters,
                        )
                    except NoPathError:  # pragma: no cover - constraints only delay
                        cache[key] = None
                path = cache[key]
                if path is None:  # pragma: no cover
                    continue
                child_cons = dict(cons)
                child_cons[a] = mine
                child_paths = dict(paths)
                child_paths[a] = path
                seq += 1
                store[seq] = (child_cons, child_paths)
                entry = (
                    _ref_cost(child_paths),
                    _ref_count_conflicts(space, table, child_paths),
                    seq,
                )
                heapq.heappush(heap, entry)
    finally:
        counters.cbs_nodes += expanded
    return None, str(SearchTimeoutError("CBS exhausted its conflict tree"))  # pragma: no cover


def _ref_cost(paths: Mapping[int, SubtaskPath]) -> float:
    return float(sum(p.end for p in paths.values()))


# ---------------------------------------------------------------------------
# property tests: the improved CBS against the reference
# ---------------------------------------------------------------------------

import json  # noqa: E402

import pytest  # noqa: E402
from _planning_synth import random_space  # noqa: E402
from _rules import plan_rule_violations  # noqa: E402
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from uavhitch.planning import cbs as cbs_mod  # noqa: E402
from uavhitch.planning import plan_tours  # noqa: E402
from uavhitch.planning.cbs import (  # noqa: E402
    _evaluate,
    _LowLevel,
    _Node,
    count_conflicts,
    find_cliques,
    find_conflict,
    plan_cbs,
)
from uavhitch.verify import verify_plan  # noqa: E402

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
    _evaluate(space, table, node, low)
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
    monkeypatch.setitem(cbs_mod._FEATURES, "heuristic", False)
    monkeypatch.setitem(cbs_mod._FEATURES, "cardinal", False)
    monkeypatch.setitem(cbs_mod._FEATURES, "bypass", False)
    limit = 0.3
    t0 = time.perf_counter()
    out = plan_cbs(
        space,
        reqs,
        ReservationTable(12, 1),
        options=PlannerOptions(cbs_time_limit=limit),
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
