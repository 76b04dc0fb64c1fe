"""Basic CBS: the textbook conflict-based search, kept as an independent optimal baseline.

The high level of Sharon et al. (2015) with independence detection (Standley 2010):
best-first on the sum of end times, binary branching on the earliest occupancy
conflict, a per-round cache of low-level results; the low level is the same exact
search as every planner's (:func:`~uavhitch.planning._subtask.search_subtask`). It is
exhaustive (its children cover every conflict-free plan), so it returns the same
optimal round cost as :func:`uavhitch.planning.cbs.plan_cbs` where both finish, with
far more nodes: that is what the tests cross-check and what ``benchmarks/bench_cbs.py``
measures. It is the planner ``cbs`` was before the improved high level (clique bound,
cardinal conflicts, bypass) replaced it; pass it to :func:`uavhitch.solve` as
``planner=plan_cbs_basic``.
"""

from __future__ import annotations

import heapq
import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

from uavhitch.errors import NoPathError, SearchTimeoutError
from uavhitch.planning._subtask import search_subtask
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

__all__ = ["plan_cbs_basic"]

logger = logging.getLogger(__name__)

Constraints = Mapping[int, tuple[tuple[float, float], ...]]


def _first_conflict(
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


def _count_conflicts(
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


def plan_cbs_basic(
    space: SearchSpace,
    requests: Sequence[SubtaskRequest],
    table: ReservationTable,
    *,
    options: PlannerOptions,
    counters: SearchCounters,
) -> list[Outcome]:
    """Basic CBS: an optimal (sum of end times) conflict-free round (the planner signature).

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
        found = _first_conflict(space, table, solution)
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
        sub, failure = _cbs_group(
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


def _cbs_group(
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
    heap: list[tuple[float, int, int]] = [(_cost(root), _count_conflicts(space, table, root), seq)]
    store: dict[
        int, tuple[dict[int, dict[int, tuple[tuple[float, float], ...]]], dict[int, SubtaskPath]]
    ] = {seq: ({}, root)}
    expanded = 0
    try:
        while heap:
            _, _, node = heapq.heappop(heap)
            cons, paths = store.pop(node)
            expanded += 1
            conflict = _first_conflict(space, table, paths)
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
                    _cost(child_paths),
                    _count_conflicts(space, table, child_paths),
                    seq,
                )
                heapq.heappush(heap, entry)
    finally:
        counters.cbs_nodes += expanded
    return None, str(SearchTimeoutError("CBS exhausted its conflict tree"))  # pragma: no cover


def _cost(paths: Mapping[int, SubtaskPath]) -> float:
    return float(sum(p.end for p in paths.values()))
