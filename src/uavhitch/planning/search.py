"""Exact resource-constrained shortest paths (the paper's A*_MCSP, Sec. V-C-3).

:func:`constrained_shortest_path` is the generic form on a :class:`networkx.DiGraph`:
minimise the sum of one edge weight subject to upper budgets on the sums of any
number of edge resources. It is a label-setting A* search:

* a label is a partial path ending at a node, with its cost and its resource vector;
* labels leave a priority queue in order of ``cost + h(node)``, where ``h`` is the
  exact unconstrained cost to the target (reverse Dijkstra), an admissible and
  consistent heuristic; hence labels at one node leave the queue in non-decreasing
  cost, and a label is dominated exactly when an earlier label at the same node uses
  no more of every resource (Pareto dominance on (cost, resources));
* a label is pruned when ``used + lb_to_target > budget`` for some resource, where
  ``lb_to_target`` is a reverse Dijkstra on that resource alone (eligibility test);
* the first label at the target to leave the queue is optimal.

The multimodal, time-dependent version used by the planners lives in
:mod:`uavhitch.planning.space`; it follows the same scheme on numpy arrays.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import networkx as nx
import numpy as np

from uavhitch.errors import InvalidInputError, NoPathError
from uavhitch.planning.reservations import ReservationTable
from uavhitch.planning.space import SearchSpace

__all__ = [
    "PathLeg",
    "PathResult",
    "SearchCounters",
    "constrained_shortest_path",
    "earliest_arrivals",
    "multimodal_search",
    "read_orlib_rcsp",
]

_SLACK = 1e-9


def constrained_shortest_path(
    G: nx.DiGraph,
    source: Hashable,
    target: Hashable,
    *,
    weight: str = "weight",
    resources: Sequence[str] = ("flight",),
    budgets: Sequence[float] = (math.inf,),
    node_resources: Sequence[str] | None = None,
) -> tuple[float, list[Hashable]]:
    """Cheapest ``source``→``target`` path whose resource sums stay within budgets.

    Parameters
    ----------
    G
        Directed graph; every edge carries ``weight`` and each name in ``resources``
        (non-negative finite numbers).
    source, target
        Nodes of ``G``.
    weight
        Edge attribute minimised.
    resources
        Edge attributes constrained (any number, possibly none).
    budgets
        Upper limit of each resource's sum, in the order of ``resources``.
    node_resources
        Optional node attributes, one per resource, whose values are added to the
        resources of every path through the node (source and target included), as
        in the OR-Library RCSP format's vertex consumption.

    Returns
    -------
    tuple
        ``(cost, path)``, ``path`` the list of nodes from ``source`` to ``target``.

    Raises
    ------
    InvalidInputError
        Missing node, negative / NaN / infinite weight or resource, mismatched
        ``resources`` and ``budgets``.
    NoPathError
        No path satisfies the budgets.

    Examples
    --------
    >>> G = nx.DiGraph()
    >>> G.add_edge("s", "t", weight=1.0, flight=5.0)
    >>> G.add_edge("s", "a", weight=2.0, flight=1.0)
    >>> G.add_edge("a", "t", weight=2.0, flight=1.0)
    >>> constrained_shortest_path(G, "s", "t", resources=("flight",), budgets=(3.0,))
    (4.0, ['s', 'a', 't'])
    """
    resources = tuple(resources)
    budgets_arr = np.asarray(budgets, dtype=float).reshape(-1)
    if len(resources) != budgets_arr.size:
        raise InvalidInputError(
            f"{len(resources)} resources but {budgets_arr.size} budgets; "
            "give one budget per resource"
        )
    if np.isnan(budgets_arr).any() or (budgets_arr < 0).any():
        raise InvalidInputError("budgets must be non-negative numbers")
    if source not in G:
        raise InvalidInputError(f"source {source!r} is not a node of the graph")
    if target not in G:
        raise InvalidInputError(f"target {target!r} is not a node of the graph")
    if node_resources is not None and len(node_resources) != len(resources):
        raise InvalidInputError("node_resources must name one node attribute per resource")

    nodes = list(G.nodes)
    index = {v: k for k, v in enumerate(nodes)}
    n, n_res = len(nodes), len(resources)
    tails, heads, costs, cons = [], [], [], []
    for u, v, data in G.edges(data=True):
        tails.append(index[u])
        heads.append(index[v])
        costs.append(_number(data, weight, (u, v)))
        cons.append([_number(data, r, (u, v)) for r in resources])
    vcons = np.zeros((n, n_res))
    if node_resources is not None:
        for k, v in enumerate(nodes):
            vcons[k] = [_number(G.nodes[v], r, v, default=0.0) for r in node_resources]
    cost_arr = np.asarray(costs, dtype=float)
    cons_arr = np.asarray(cons, dtype=float).reshape(len(tails), n_res)
    # a vertex's consumption is charged on entering it (the source's at the start)
    cons_arr = cons_arr + vcons[np.asarray(heads, dtype=int)] if tails else cons_arr
    found = _label_setting(
        n,
        np.asarray(tails, dtype=int),
        np.asarray(heads, dtype=int),
        cost_arr,
        cons_arr,
        index[source],
        index[target],
        budgets_arr,
        vcons[index[source]],
    )
    if found is None:
        raise NoPathError(
            f"no path from {source!r} to {target!r} within the budgets "
            + ", ".join(f"{r} <= {b:g}" for r, b in zip(resources, budgets_arr, strict=True))
        )
    cost, path = found
    return cost, [nodes[k] for k in path]


def _number(data: dict, key: str, where: object, default: float | None = None) -> float:
    if key not in data:
        if default is not None:
            return default
        raise InvalidInputError(f"edge {where!r} has no attribute {key!r}")
    try:
        value = float(data[key])
    except (TypeError, ValueError):
        raise InvalidInputError(f"{where!r}: attribute {key!r} is not a number") from None
    if not math.isfinite(value) or value < 0:
        raise InvalidInputError(
            f"{where!r}: attribute {key!r} must be finite and >= 0, got {value!r}"
        )
    return value


def _reverse_dijkstra(
    n: int, tails: np.ndarray, heads: np.ndarray, w: np.ndarray, target: int
) -> np.ndarray:
    """Cheapest cost from every node to ``target`` under edge costs ``w``."""
    radj: list[list[tuple[int, float]]] = [[] for _ in range(n)]
    for t, h, c in zip(tails.tolist(), heads.tolist(), w.tolist(), strict=True):
        radj[h].append((t, c))
    dist = np.full(n, math.inf)
    dist[target] = 0.0
    heap = [(0.0, target)]
    while heap:
        d, v = heapq.heappop(heap)
        if d > dist[v]:
            continue
        for u, c in radj[v]:
            nd = d + c
            if nd < dist[u]:
                dist[u] = nd
                heapq.heappush(heap, (nd, u))
    return dist


def _label_setting(
    n: int,
    tails: np.ndarray,
    heads: np.ndarray,
    cost: np.ndarray,
    cons: np.ndarray,
    source: int,
    target: int,
    budgets: np.ndarray,
    source_cons: np.ndarray,
) -> tuple[float, list[int]] | None:
    n_res = budgets.size
    h = _reverse_dijkstra(n, tails, heads, cost, target)
    lbs = (
        np.stack(
            [_reverse_dijkstra(n, tails, heads, cons[:, r], target) for r in range(n_res)], axis=1
        )
        if n_res
        else np.zeros((n, 0))
    )
    limit = budgets + _SLACK * np.maximum(1.0, budgets)
    if not math.isfinite(h[source]) or (source_cons + lbs[source] > limit).any():
        return None
    out: list[list[tuple[int, float, np.ndarray]]] = [[] for _ in range(n)]
    order = np.argsort(tails, kind="stable")
    starts = np.searchsorted(tails[order], np.arange(n + 1))
    for k in range(n):
        for e in order[starts[k] : starts[k + 1]]:
            out[k].append((int(heads[e]), float(cost[e]), cons[e]))
    # settled resource vectors per node (labels leave the queue in cost order per node)
    settled: list[list[np.ndarray]] = [[] for _ in range(n)]
    parent: list[int] = [-1]
    node_of: list[int] = [source]
    heap: list[tuple[float, float, int]] = [(h[source], 0.0, 0)]
    res_of: list[np.ndarray] = [source_cons.astype(float)]
    while heap:
        _, g, lab = heapq.heappop(heap)
        v = node_of[lab]
        r = res_of[lab]
        if any(bool((s <= r).all()) for s in settled[v]):
            continue
        settled[v].append(r)
        if v == target:
            path = []
            while lab >= 0:
                path.append(node_of[lab])
                lab = parent[lab]
            return g, path[::-1]
        for w_, c, rc in out[v]:
            if not math.isfinite(h[w_]):
                continue
            nr = r + rc
            if (nr + lbs[w_] > limit).any():
                continue
            if any(bool((s <= nr).all()) for s in settled[w_]):
                continue
            ng = g + c
            parent.append(lab)
            node_of.append(w_)
            res_of.append(nr)
            heapq.heappush(heap, (ng + h[w_], ng, len(node_of) - 1))
    return None


def read_orlib_rcsp(path: str | Path) -> tuple[nx.DiGraph, int, int, np.ndarray, np.ndarray]:
    """Read an OR-Library RCSP instance (Beasley & Christofides 1989).

    Format: ``n m K``; K lower resource limits; K upper limits; ``n`` lines of vertex
    consumption (K values each); ``m`` lines ``tail head cost r_1 .. r_K``. Vertices
    are numbered from 1; the source is 1 and the sink ``n``.

    Returns
    -------
    tuple
        ``(G, source, sink, lower, upper)``; edges carry ``weight`` and ``r0..r{K-1}``,
        nodes carry ``v0..v{K-1}`` (vertex consumption).
    """
    tokens = Path(path).read_text(encoding="utf-8").split()
    try:
        values = [float(t) for t in tokens]
    except ValueError as exc:
        raise InvalidInputError(f"{path}: not an OR-Library RCSP file ({exc})") from None
    if len(values) < 3:
        raise InvalidInputError(f"{path}: too short for an RCSP instance")
    n, m, k = (int(x) for x in values[:3])
    need = 3 + 2 * k + n * k + m * (3 + k)
    if len(values) != need:
        raise InvalidInputError(
            f"{path}: expected {need} numbers for n={n} m={m} K={k}, found {len(values)}"
        )
    p = 3
    lower = np.asarray(values[p : p + k])
    p += k
    upper = np.asarray(values[p : p + k])
    p += k
    G = nx.DiGraph()
    for v in range(1, n + 1):
        G.add_node(v, **{f"v{r}": values[p + r] for r in range(k)})
        p += k
    for _ in range(m):
        tail, head = int(values[p]), int(values[p + 1])
        attrs = {"weight": values[p + 2]} | {f"r{r}": values[p + 3 + r] for r in range(k)}
        if G.has_edge(tail, head):
            raise InvalidInputError(f"{path}: parallel edge {tail}->{head}")
        G.add_edge(tail, head, **attrs)
        p += 3 + k
    return G, 1, n, lower, upper


# ---------------------------------------------------------------------------
# The multimodal, time-dependent search used by the planners
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class PathLeg:
    """One leg of a found path in index form (converted to plan legs by the pipeline).

    ``kind`` is ``"fly"``, ``"hold"`` or ``"ride"``. Nodes are encoded as in
    :func:`multimodal_search`: interchanges ``0..I-1``, point ``p`` as ``I + p``.
    """

    kind: str
    a: int
    b: int
    begin: float
    end: float
    route: int = -1
    board: float = math.nan
    depart: float = math.nan


@dataclass(frozen=True)
class PathResult:
    """A path found by :func:`multimodal_search`."""

    arrival: float
    flight: float
    legs: tuple[PathLeg, ...]
    stage_ends: tuple[tuple[int, float, float], ...]
    """Per stage: (point reached, arrival time, flight used so far)."""
    occupancy: tuple[tuple[int, float, float], ...]
    """(interchange, board, depart) of every ride with a positive wait."""


@dataclass
class SearchCounters:
    """Work done by the searches (mutable, summed over calls)."""

    searches: int = 0
    labels_pushed: int = 0
    labels_expanded: int = 0
    cbs_nodes: int = 0
    direct: int = 0
    """Legs answered by the straight flight without a search (proved to be the answer)."""


def multimodal_search(
    space: SearchSpace,
    start: int,
    stages: Sequence[Sequence[int]],
    t0: float,
    budget: float,
    table: ReservationTable | None = None,
    *,
    max_rides: int | None = None,
    forbidden: Mapping[int, Sequence[tuple[float, float]]] | None = None,
    counters: SearchCounters | None = None,
) -> PathResult | None:
    """Earliest arrival through ``stages`` within a flight ``budget`` (exact).

    The UAV leaves point ``start`` at ``t0`` and must reach, in order, one point of
    each stage (e.g. ``[[g], depots]`` in round-trip mode: the package, then any
    depot); the flight used over all stages must stay within ``budget``. Rides from an
    interchange first wait for a free slot in ``table`` (a ``hold``), then occupy the
    interchange during ``[board, board + W_i)``.

    Exactness. Labels are ``(stage, rides, node, time, flight)``; they leave a
    priority queue in order of ``time + h`` where ``h`` is the static shortest time to
    the goal through the remaining stages (ignoring occupancy and budget), which is
    consistent because a real edge is never faster than its static counterpart. The
    graph is time-dependent only through the boarding time
    ``earliest_start(i, arrival)``, which is non-decreasing in the arrival time (FIFO):
    arriving earlier never leads to a later boarding. Hence a label with no later time
    and no more flight (and no more rides, when they are limited) than another at the
    same state can do everything the other can, no later: Pareto dominance on
    (arrival time, flight used) is exact, and since labels at one state leave the queue
    in non-decreasing time a popped label is dominated iff its flight is not below the
    least flight popped there before. A label is pruned when its flight plus the
    static least flight to the goal exceeds the budget. Flights leave only from a
    stage start or a ride arrival: flying on from a point reached by flight is never
    better than flying straight there (triangle inequality).

    Parameters
    ----------
    space
        The search space.
    start
        Point index (depots first, then packages).
    stages
        Target point sets, in order.
    t0
        Departure time.
    budget
        Flight allowed over all stages (s).
    table
        Fixed occupancy reservations (``None``: none).
    max_rides
        Rides allowed per stage (``None``: unlimited; 1: single hop; 0: flight only).
    forbidden
        Per interchange, half-open intervals of forbidden boarding times (CBS).
    counters
        Accumulates work done.

    Returns
    -------
    PathResult or None
        ``None`` when no path fits the budget.
    """
    res = _search(
        space,
        start,
        stages,
        t0,
        budget,
        table,
        max_rides=max_rides,
        forbidden=forbidden,
        counters=counters,
        collect=False,
    )
    return res  # type: ignore[return-value]


def earliest_arrivals(
    space: SearchSpace,
    start: int,
    targets: Sequence[int],
    t0: float,
    budget: float,
    *,
    max_rides: int | None = None,
    reverse: bool = False,
    counters: SearchCounters | None = None,
) -> dict[int, float]:
    """Earliest arrival at each reachable point of ``targets`` within ``budget``, no occupancy.

    One search for all targets: the heuristic is the least lower bound over the
    targets, which is admissible for each, and the search runs until every target's
    first goal label has left the queue (or the queue is empty); targets that even
    the static flight bound puts out of reach are not waited for.

    ``reverse``: search the reversed graph, giving for each target ``q`` the earliest
    time of the way ``q`` → ``start`` (flights are symmetric; a ride a→b becomes b→a
    with the same cost W_a + vehicle time). Without occupancy the graph is static,
    so this is exact; it answers "every package to this depot" in one search.
    """
    res = _search(
        space,
        start,
        [targets],
        t0,
        budget,
        None,
        max_rides=max_rides,
        forbidden=None,
        counters=counters,
        collect=True,
        reverse=reverse,
    )
    return res  # type: ignore[return-value]


def _search(
    space: SearchSpace,
    start: int,
    stages: Sequence[Sequence[int]],
    t0: float,
    budget: float,
    table: ReservationTable | None,
    *,
    max_rides: int | None,
    forbidden: Mapping[int, Sequence[tuple[float, float]]] | None,
    counters: SearchCounters | None,
    collect: bool,
    reverse: bool = False,
) -> PathResult | dict[int, float] | None:
    arrivals: dict[int, float] | None = {} if collect else None
    n_i = space.n_interchanges
    n_nodes = n_i + space.n_points
    n_st = len(stages)
    if n_st == 0:
        raise InvalidInputError("at least one stage is needed")
    targets = [np.asarray(sorted(set(int(p) for p in st)), dtype=np.int64) for st in stages]
    if any(t.size == 0 for t in targets):
        raise InvalidInputError("every stage needs at least one target point")
    n_p = space.n_points
    if not 0 <= int(start) < n_p or any(((t < 0) | (t >= n_p)).any() for t in targets):
        raise InvalidInputError(f"start and target points must be point indices 0..{n_p - 1}")
    if not (math.isfinite(t0) and math.isfinite(budget) and budget >= 0):
        raise InvalidInputError(
            f"t0 and budget must be finite (budget >= 0), got {t0!r}, {budget!r}"
        )
    if max_rides is not None and max_rides < 0:
        raise InvalidInputError(f"max_rides must be None or >= 0, got {max_rides!r}")
    if table is None:
        table = ReservationTable(n_i, space.capacity)
    forbidden = forbidden or {}
    wait = space.wait
    uniform = space.uniform_wait
    limit = budget + _SLACK * max(1.0, budget)

    # rest[s][k]: lower bounds (time, flight) from target k of stage s to the goal
    rest_t: list[np.ndarray] = [np.zeros(0)] * n_st
    rest_f: list[np.ndarray] = [np.zeros(0)] * n_st
    rest_t[-1] = np.zeros(targets[-1].size)
    rest_f[-1] = np.zeros(targets[-1].size)
    for s in range(n_st - 2, -1, -1):
        rt, rf = [], []
        for p in targets[s].tolist():
            best_t = best_f = math.inf
            for k, q in enumerate(targets[s + 1].tolist()):
                lt_, lf_ = space.lb_point_to_point(p, q, reverse=reverse)
                best_t = min(best_t, lt_ + rest_t[s + 1][k])
                best_f = min(best_f, lf_ + rest_f[s + 1][k])
            rt.append(best_t)
            rf.append(best_f)
        rest_t[s] = np.asarray(rt)
        rest_f[s] = np.asarray(rf)
    # h[s], hf[s]: (n_nodes,) lower bounds from any node in stage s to the goal
    h = np.full((n_st + 1, n_nodes), math.inf)
    hf = np.full((n_st + 1, n_nodes), math.inf)
    h[n_st, :] = 0.0
    hf[n_st, :] = 0.0
    for s in range(n_st):
        for k, p in enumerate(targets[s].tolist()):
            ht, hfl = space.lb_to_point(p, reverse=reverse)
            np.minimum(h[s, :n_i], ht + rest_t[s][k], out=h[s, :n_i])
            np.minimum(hf[s, :n_i], hfl + rest_f[s][k], out=hf[s, :n_i])
        # stage start points: the previous stage's targets (and the start for stage 0)
        starts = targets[s - 1].tolist() if s > 0 else [start]
        for p in starts:
            bt = bf = math.inf
            for k, q in enumerate(targets[s].tolist()):
                lt_, lf_ = space.lb_point_to_point(p, q, reverse=reverse) if p != q else (0.0, 0.0)
                bt = min(bt, lt_ + rest_t[s][k])
                bf = min(bf, lf_ + rest_f[s][k])
            h[s, n_i + p] = bt
            hf[s, n_i + p] = bf
    if not hf[0, n_i + start] <= limit:
        return {} if arrivals is not None else None

    n_r = 1 if max_rides is None else max_rides + 1
    shape = (n_st + 1, n_r, n_nodes)
    minf = np.full(shape, math.inf)  # least flight popped per state
    qt = np.full(shape, math.inf)  # fastest label queued per state ...
    qf = np.full(shape, math.inf)  # ... and its flight
    lt = np.full(shape, math.inf)  # leanest label queued per state: its time ...
    lf = np.full(shape, math.inf)  # ... and its flight
    n_goal = targets[-1].size
    if arrivals is not None:
        # targets that no path can reach within the budget are not waited for
        n_goal = sum(
            1
            for q in targets[-1].tolist()
            if space.lb_point_to_point(start, q, reverse=reverse)[1] <= limit
        )
        if n_goal == 0:
            return arrivals
    # a label: (time, flight, stage, rides, node, parent, kind, ride edge, board time);
    # kind 0 stage start, 1 flight, 2 ride
    labels: list[tuple[float, float, int, int, int, int, int, int, float]] = [
        (t0, 0.0, 0, 0, n_i + start, -1, 0, -1, math.nan)
    ]
    heap: list[tuple[float, float, int]] = [(t0 + h[0, n_i + start], t0, 0)]
    pushed = 1
    expanded = 0
    push = heapq.heappush
    append = labels.append

    def push_many(
        s: int,
        r: int,
        nodes: np.ndarray,
        ts: np.ndarray,
        fs: np.ndarray,
        par: int,
        kind: int,
        edges: np.ndarray | None,
        tb: float,
    ) -> None:
        nonlocal pushed
        best = minf[s, : r + 1, nodes].min(axis=1) if r else minf[s, 0, nodes]
        ok = (fs + hf[s, nodes] <= limit) & (fs < best)
        ok &= ~((qt[s, r, nodes] <= ts) & (qf[s, r, nodes] <= fs))
        ok &= ~((lt[s, r, nodes] <= ts) & (lf[s, r, nodes] <= fs))
        idx = np.flatnonzero(ok)
        if idx.size == 0:
            return
        nd, tt, ff = nodes[idx], ts[idx], fs[idx]
        faster = tt < qt[s, r, nd]
        qt[s, r, nd[faster]] = tt[faster]
        qf[s, r, nd[faster]] = ff[faster]
        leaner = ff < lf[s, r, nd]
        lt[s, r, nd[leaner]] = tt[leaner]
        lf[s, r, nd[leaner]] = ff[leaner]
        keys = (tt + h[s, nd]).tolist()
        nd_l, tt_l, ff_l = nd.tolist(), tt.tolist(), ff.tolist()
        ed_l = edges[idx].tolist() if edges is not None else [-1] * idx.size
        base = len(labels)
        for k in range(idx.size):
            append((tt_l[k], ff_l[k], s, r, nd_l[k], par, kind, ed_l[k], tb))
            push(heap, (keys[k], tt_l[k], base + k))
        pushed += idx.size

    all_inter = np.arange(n_i, dtype=np.int64)
    edge_ids = np.arange(space.ride_to.size, dtype=np.int64)
    track = max_rides is not None
    goal = -1
    while heap:
        _, t, lab = heapq.heappop(heap)
        _t, f, s, r, u, _p, kind, _e, _b = labels[lab]
        if s == n_st:
            if arrivals is None:
                goal = lab
                break
            if u - n_i not in arrivals:
                arrivals[u - n_i] = t
                if len(arrivals) >= n_goal:
                    break
            continue
        if f >= (minf[s, : r + 1, u].min() if r else minf[s, 0, u]):
            continue
        minf[s, r, u] = f
        expanded += 1
        can_fly = kind != 1 or u >= n_i  # points are stage starts
        may_ride = not track or r < max_rides  # type: ignore[operator]
        # board a vehicle at interchange u (all routes, all later stops)
        if u < n_i and may_ride:
            if reverse:  # static graph: no occupancy, no path kept
                sl = space.rides_into(u)
                if sl.stop > sl.start:
                    dest = space.rev_to[sl]
                    ts = t + space.rev_cost[sl]
                    push_many(
                        s,
                        r + 1 if track else 0,
                        dest,
                        ts,
                        np.full(dest.size, f),
                        lab,
                        2,
                        None,
                        math.nan,
                    )
                sl = slice(0, 0)
            else:
                sl = space.rides_from(u)
            if sl.stop > sl.start:
                # one boarding time per distinct wait: W_i, or a timetable's wait
                groups = (
                    ((float(wait[u]), sl),)
                    if uniform[u]
                    else tuple(
                        (float(w), edge_ids[sl][space.ride_wait[sl] == w])
                        for w in np.unique(space.ride_wait[sl])
                    )
                )
                for w, sel in groups:
                    tb = table.earliest_start(u, t, w, forbidden=forbidden.get(u, ()))
                    dest = space.ride_to[sel]
                    ts = tb + w + space.ride_dt[sel]
                    push_many(
                        s,
                        r + 1 if track else 0,
                        dest,
                        ts,
                        np.full(dest.size, f),
                        lab,
                        2,
                        edge_ids[sel],
                        tb,
                    )
        if not can_fly:
            continue
        row = space.fly_ii[u] if u < n_i else space.fly_pi[u - n_i]
        if n_i and may_ride:
            mask = all_inter != u
            push_many(s, r, all_inter[mask], t + row[mask], f + row[mask], lab, 1, None, math.nan)
        # fly to this stage's targets: the label moves on to the next stage
        tg = targets[s]
        frow = space.fly_pi[tg, u] if u < n_i else space.fly_points(u - n_i, tg)
        push_many(s + 1, 0, n_i + tg, t + frow, f + frow, lab, 1, None, math.nan)

    if counters is not None:
        counters.searches += 1
        counters.labels_pushed += pushed
        counters.labels_expanded += expanded
    if arrivals is not None:
        return arrivals
    if goal < 0:
        return None
    chain = []
    lab = goal
    while lab >= 0:
        chain.append(lab)
        lab = labels[lab][5]
    chain.reverse()
    legs: list[PathLeg] = []
    stage_ends: list[tuple[int, float, float]] = []
    occupancy: list[tuple[int, float, float]] = []
    for prev, cur in itertools.pairwise(chain):
        pt, _pf, ps, *_ = labels[prev]
        a = labels[prev][4]
        ct, cf, cs, _cr, b, _par, ckind, edge, tb = labels[cur]
        if ckind == 1:
            legs.append(PathLeg("fly", a, b, pt, ct))
        else:
            if tb > pt:
                legs.append(PathLeg("hold", a, a, pt, tb))
            dep = tb + float(space.ride_wait[edge])
            route = int(space.ride_route[edge])
            legs.append(PathLeg("ride", a, b, tb, ct, route=route, board=tb, depart=dep))
            if dep > tb:
                occupancy.append((a, tb, dep))
        if cs != ps:
            stage_ends.append((b - n_i, ct, cf))
    glab = labels[goal]
    return PathResult(
        arrival=glab[0],
        flight=glab[1],
        legs=tuple(legs),
        stage_ends=tuple(stage_ends),
        occupancy=tuple(occupancy),
    )
