"""Conflict-based search over interchange occupancy: the optimal baseline (Sec. V-C).

CBS plans one round of Algorithm 1 jointly. The reservations of earlier rounds are
fixed (the low level holds for them, as CABPS does); inside the round, agents ignore
each other at first and the high level resolves conflicts.

* Objective: the **sum of the end times** of the round's subtasks (sum of costs), the
  quantity compared with CABPS in the paper's lemma (cbsOPT vs quasiOPT).
* Conflict (a *clique*): an instant τ at which more than C̄ UAVs occupy one
  interchange i, counting the fixed reservations Φ of earlier rounds. ``S`` are the
  round's agents occupying i at τ (occupancy ``[s_k, e_k)``), ``Φ(τ)`` the fixed
  intervals covering τ, ``need = C̄ − |Φ(τ)| + 1``.
* Branching: on ``need`` agents ``B ⊆ S`` with ``E = min`` of the ends of ``B`` and
  ``Φ(τ)``; child k forbids agent k ∈ B to start occupying i during ``[s_k, E)``.
* Completeness (the children cover every conflict-free plan of the node): if in some
  conflict-free plan every k in B started at i at some ``t_k ∈ [s_k, E)``, then at
  ``T = max(max_k t_k, max Φ(τ) starts) < E`` each of them still occupies i (``T < E
  ≤ s_k + W_i ≤ t_k + W_i``) and so does Φ(τ), i.e. ``|B| + |Φ(τ)| > C̄`` UAVs: an
  overflow. So every conflict-free plan satisfies at least one child.
* Admissible heuristic (a clique bound, in the spirit of ICBS-h / CG of Felner et al.
  2018 for resources of capacity C̄): apply the argument above to the whole of ``S``
  with ``E_S = min`` of the ends of ``S`` and ``Φ(τ)``. At most ``C̄ − |Φ(τ)|`` agents
  of S may start at i in ``[s_k, E_S)``, so at least ``m = |S| + |Φ(τ)| − C̄`` of them
  obey "not in ``[s_k, E_S)``", and each such agent then costs at least
  ``Δ_k = c(cons_k ∪ {(i, [s_k, E_S))}) − c(cons_k)`` more than in the node (the low
  level is exact). A clique therefore forces an increase of at least the sum of its
  ``m`` smallest ``Δ_k``; over agent-disjoint cliques (chosen greedily) the bounds
  add up. ``h`` is that sum, a lower bound on the extra cost of every conflict-free
  plan in the node's subtree.
* High level: A* on ``f = g + h`` (``g`` the node's sum of end times); ties go to
  fewer conflicts, then to the older node. The first conflict-free node popped is
  optimal: every open node's ``f`` bounds its subtree's optimum from below, and the
  children of a node cover its subtree.
* Conflict choice (ICBS prioritisation): in each clique the ``need`` members with the
  largest ``Δ_k`` are the branch; the clique branched on is the earliest (τ, i) among
  the cardinal ones (every child costs more), else among the semi-cardinal ones (some
  child does), else the earliest. Any clique is a valid branch, so the choice changes
  speed, never the optimum. (Measured: the earliest cardinal clique beats the clique
  with the largest least increase by far on congested rounds.)
* Bypass (Boyarski et al. 2015): a child whose cost equals its parent's and that has
  fewer conflicts gives its path to the parent (the path is also optimal under the
  parent's constraints) instead of being branched on; the parent is re-queued.
* Symmetry: the covering children above may overlap (a plan can satisfy several
  children); a disjoint split (one child with a positive "must start in [s_k, E)"
  constraint) would remove duplicates, but the low level supports only forbidden
  start intervals, so the duplicates are tamed by the heuristic instead.
* Duplicates: the conflict-free plans that satisfy a node's constraints (its feasible
  set) depend on the constraints alone, and a node's subtree covers that set (by the
  covering argument, applied at every branch). Overlapping children reach one
  constraint set by several orders of branching (constrain a then b, or b then a);
  such a set is generated once and later copies are dropped, which loses no plan.
* Low-level results are cached per round by (agent, constraint set): the same sets
  recur across branches, across the clique bounds and across the re-solves of merged
  groups.
* Low level: :func:`uavhitch.planning._subtask.search_subtask` with the agent's
  forbidden start intervals (the UAV holds through them).
* Limits: :attr:`PlannerOptions.cbs_time_limit` seconds (default 10, checked before
  every low-level search and every node) and :attr:`PlannerOptions.cbs_max_nodes`
  expanded nodes per round; when passed, every subtask of the round fails with the
  :class:`~uavhitch.errors.SearchTimeoutError` message as reason.
"""

from __future__ import annotations

import heapq
import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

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

__all__ = ["Clique", "count_conflicts", "find_cliques", "find_conflict", "plan_cbs"]

logger = logging.getLogger(__name__)

Constraints = Mapping[int, tuple[tuple[float, float], ...]]
_EPS = 1e-9


@dataclass(frozen=True)
class Clique:
    """An overflow of interchange ``i`` at instant ``tau``.

    ``members`` are ``(agent, start, end)`` of the round's agents occupying ``i`` at
    ``tau`` (sorted by agent), ``fixed_ends`` the ends of the fixed reservations
    covering ``tau``, and ``need = capacity − len(fixed_ends) + 1`` the number of
    agents a branch constrains.
    """

    i: int
    tau: float
    members: tuple[tuple[int, float, float], ...]
    fixed_ends: tuple[float, ...]
    need: int

    @property
    def excess(self) -> int:
        """``m``: how many members must avoid ``[s_k, end)`` in every conflict-free plan."""
        return len(self.members) - self.need + 1

    @property
    def end(self) -> float:
        """``E_S``: the earliest end among the members and the fixed reservations."""
        return min([e for _, _, e in self.members] + list(self.fixed_ends))


def find_conflict(
    space: SearchSpace,
    table: ReservationTable,
    paths: Mapping[int, SubtaskPath],
) -> tuple[int, list[tuple[int, float]], float] | None:
    """The first occupancy conflict of ``paths`` over the fixed ``table``.

    Returns
    -------
    tuple or None
        ``(interchange, [(agent, start), ...], E)``: the agents to branch on with their
        occupancy starts (the lowest-indexed ``need``), and the end of the forbidden
        start intervals; ``None`` when the paths are conflict-free.
    """
    cliques = find_cliques(space, table, paths)
    if not cliques:
        return None
    c = min(cliques, key=lambda q: (q.tau, q.i))
    chosen = c.members[: c.need]
    end = min([e for _, _, e in chosen] + list(c.fixed_ends))
    return c.i, [(a, s) for a, s, _ in chosen], end


def find_cliques(
    space: SearchSpace,
    table: ReservationTable,
    paths: Mapping[int, SubtaskPath],
) -> list[Clique]:
    """Every overflow of ``paths`` over the fixed ``table``, one per distinct member set.

    The instants examined at each interchange are the occupancy starts (of the paths,
    and of the fixed reservations within the paths' span): the number of occupants
    only rises at a start. An instant whose member set was already seen at the same
    interchange with as many fixed reservations (or is contained in the previous
    instant's, with no more fixed ones) adds nothing to the bound and is skipped.
    Sorted by (τ, interchange).
    """
    by_i: dict[int, list[tuple[float, float, int]]] = {}
    for a in sorted(paths):
        for i, s, e in paths[a].occupancy:
            by_i.setdefault(i, []).append((s, e, a))
    cap = space.capacity
    out: list[Clique] = []
    for i in sorted(by_i):
        mine = by_i[i]
        lo = min(s for s, _, _ in mine)
        hi = max(e for _, e, _ in mine)
        fixed = [(s, e) for s, e in table.intervals(i) if e > lo and s < hi]
        starts = sorted({s for s, _, _ in mine} | {s for s, _ in fixed if s >= lo})
        prev: tuple[frozenset[int], int] = (frozenset(), 0)
        seen: set[tuple[frozenset[int], int]] = set()
        for tau in starts:
            phi = [e for s, e in fixed if s <= tau < e]
            members = tuple(sorted((a, s, e) for s, e, a in mine if s <= tau < e))
            if len(phi) + len(members) <= cap:
                prev = (frozenset(), 0)
                continue
            key = (frozenset(a for a, _, _ in members), len(phi))
            weaker = key[0] <= prev[0] and key[1] <= prev[1]
            prev = key
            if key in seen or weaker:
                continue
            seen.add(key)
            out.append(Clique(i, tau, members, tuple(sorted(phi)), cap - len(phi) + 1))
    out.sort(key=lambda q: (q.tau, q.i))
    return out


def count_conflicts(
    space: SearchSpace, table: ReservationTable, paths: Mapping[int, SubtaskPath]
) -> int:
    """How many occupancy starts of ``paths`` find their interchange already full.

    Used only to break ties between conflict-tree nodes of equal ``f`` (fewer
    conflicts first) and to accept a bypass, neither of which affects optimality.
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


def plan_cbs(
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
    low = _LowLevel(space, requests, table, counters, deadline)
    while solution is not None:
        found = find_conflict(space, table, solution)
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
        sub, failure = _cbs_group(space, table, {a: root[a] for a in group}, options, low)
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


class _OverTime(Exception):
    """The round's deadline passed (raised between low-level searches)."""


class _LowLevel:
    """Cached exact low-level searches of one round, with the deadline checked first."""

    def __init__(
        self,
        space: SearchSpace,
        requests: Sequence[SubtaskRequest],
        table: ReservationTable,
        counters: SearchCounters,
        deadline: float,
    ) -> None:
        self.space, self.requests, self.table = space, requests, table
        self.counters, self.deadline = counters, deadline
        self.cache: dict[tuple[int, Any], SubtaskPath | None] = {}

    def check(self) -> None:
        if time.perf_counter() > self.deadline:
            raise _OverTime

    def path(
        self, a: int, cons: Mapping[int, tuple[tuple[float, float], ...]]
    ) -> SubtaskPath | None:
        key = (a, tuple(sorted(cons.items())))
        if key in self.cache:
            return self.cache[key]
        self.check()
        try:
            res: SubtaskPath | None = search_subtask(
                self.space,
                self.requests[a],
                self.table,
                max_rides=None,
                forbidden=cons,
                counters=self.counters,
            )
        except NoPathError:  # pragma: no cover - constraints only delay (holds use no flight)
            res = None
        self.cache[key] = res
        return res


AgentCons = dict[int, tuple[tuple[float, float], ...]]


def _with(cons: AgentCons, i: int, lo: float, hi: float) -> AgentCons:
    mine = dict(cons)
    mine[i] = tuple(sorted((*mine.get(i, ()), (lo, hi))))
    return mine


@dataclass
class _Node:
    cons: dict[int, AgentCons]
    paths: dict[int, SubtaskPath]
    g: float
    h: float = 0.0
    n_conf: int = 0
    cliques: tuple[Clique, ...] = ()
    deltas: tuple[tuple[float, ...], ...] = ()


def _evaluate(
    space: SearchSpace,
    table: ReservationTable,
    node: _Node,
    low: _LowLevel,
    options: PlannerOptions,
) -> None:
    """Fill the node's cliques, their members' Δ_k, the clique bound h and the conflicts."""
    node.cliques = tuple(find_cliques(space, table, node.paths))
    node.n_conf = count_conflicts(space, table, node.paths) if node.cliques else 0
    deltas = []
    bounds = []
    if not (options.cbs_heuristic or options.cbs_cardinal):
        node.h, node.deltas = 0.0, ()
        return
    for q in node.cliques:
        e_s = q.end
        ds = []
        for a, s, _ in q.members:
            p = low.path(a, _with(node.cons.get(a, {}), q.i, s, e_s))
            ds.append(float("inf") if p is None else max(0.0, p.end - node.paths[a].end))
        deltas.append(tuple(ds))
        bounds.append((sum(sorted(ds)[: q.excess]), q))
    node.deltas = tuple(deltas)
    if not options.cbs_heuristic:
        node.h = 0.0
        return
    # greedy agent-disjoint packing of the clique bounds (admissible: see module doc)
    used: set[int] = set()
    h = 0.0
    for b, q in sorted(bounds, key=lambda x: (-x[0], x[1].tau, x[1].i)):
        ags = {a for a, _, _ in q.members}
        if ags & used:
            continue
        used |= ags
        h += b
    node.h = h


def _branch(node: _Node, options: PlannerOptions) -> tuple[Clique, list[tuple[int, float]], float]:
    """The clique and agents to branch on (cardinal first) and the intervals' end."""
    if not options.cbs_cardinal:
        first = node.cliques[0]
        head = first.members[: first.need]
        end = min([e for _, _, e in head] + list(first.fixed_ends))
        return first, [(a, s) for a, s, _ in head], end
    best: tuple[Any, ...] | None = None
    for q, ds in zip(node.cliques, node.deltas, strict=True):
        order = sorted(range(len(q.members)), key=lambda k: (-ds[k], q.members[k][0]))
        pick = sorted(order[: q.need])
        # 0 cardinal (every child costs more), 1 semi-cardinal, 2 non-cardinal
        up = [ds[k] > _EPS for k in pick]
        rank = 0 if all(up) else 1 if any(up) else 2
        key = (rank, q.tau, q.i)
        if best is None or key < best[0]:
            best = (key, q, pick)
    if best is None:  # pragma: no cover - only called on nodes with cliques
        raise RuntimeError("CBS branched on a conflict-free node")
    _, q, pick = best
    chosen = [q.members[k] for k in pick]
    end = min([e for _, _, e in chosen] + list(q.fixed_ends))
    return q, [(a, s) for a, s, _ in chosen], end


def _cbs_group(
    space: SearchSpace,
    table: ReservationTable,
    root: dict[int, SubtaskPath],
    options: PlannerOptions,
    low: _LowLevel,
) -> tuple[dict[int, SubtaskPath] | None, str | None]:
    """A* CBS over the agents of ``root``; ``(None, reason)`` past the limits."""
    seq = 0
    expanded = 0
    heap: list[tuple[float, int, int, _Node]] = []

    def push(node: _Node) -> None:
        nonlocal seq
        seq += 1
        heapq.heappush(heap, (node.g + node.h, node.n_conf, seq, node))

    seen: set[Any] = set()
    try:
        start = _Node({}, dict(root), _cost(root))
        _evaluate(space, table, start, low, options)
        push(start)
        while heap:
            low.check()
            node = heapq.heappop(heap)[3]
            expanded += 1
            if not node.cliques:
                return node.paths, None
            if expanded >= options.cbs_max_nodes:
                msg = (
                    "CBS found no conflict-free round within its limit "
                    f"({options.cbs_max_nodes} nodes)"
                )
                return None, str(SearchTimeoutError(msg))
            q, chosen, end = _branch(node, options)
            children = []
            bypass = None
            for a, s in chosen:
                mine = _with(node.cons.get(a, {}), q.i, s, end)
                path = low.path(a, mine)
                if path is None:  # pragma: no cover
                    continue
                child_paths = dict(node.paths)
                child_paths[a] = path
                g = node.g - node.paths[a].end + path.end
                if options.cbs_bypass and g <= node.g + _EPS:
                    n_conf = count_conflicts(space, table, child_paths)
                    if n_conf < node.n_conf:
                        bypass = (a, path)
                        break
                child_cons = dict(node.cons)
                child_cons[a] = mine
                children.append(_Node(child_cons, child_paths, g))
            if bypass is not None:
                node.paths = dict(node.paths)
                node.paths[bypass[0]] = bypass[1]
                node.g = _cost(node.paths)
                _evaluate(space, table, node, low, options)
                push(node)
                continue
            for child in children:
                if options.cbs_dedupe:
                    key = _cons_key(child.cons)
                    if key in seen:  # the same feasible set is already in the tree
                        continue
                    seen.add(key)
                _evaluate(space, table, child, low, options)
                push(child)
    except _OverTime:
        msg = f"CBS found no conflict-free round within its limit ({options.cbs_time_limit:g} s)"
        return None, str(SearchTimeoutError(msg))
    finally:
        low.counters.cbs_nodes += expanded
    return None, str(SearchTimeoutError("CBS exhausted its conflict tree"))  # pragma: no cover


def _cons_key(cons: Mapping[int, AgentCons]) -> Any:
    return tuple(sorted((a, tuple(sorted(c.items()))) for a, c in cons.items() if c))


def _cost(paths: Mapping[int, SubtaskPath]) -> float:
    return float(sum(p.end for p in paths.values()))
