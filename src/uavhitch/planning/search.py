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

:func:`multimodal_search` is the multimodal, time-dependent version the planners use
(Algorithm 4's A* search, lines 3–18; :mod:`uavhitch.planning.cabps` maps each line
to its code) on a :class:`~uavhitch.planning.space.SearchSpace`, with the same scheme
on numpy arrays; :func:`earliest_arrivals` is its one-to-many form for Layer 1's
passage-time estimate.

Citations of the paper's pseudocode, here and in every module: "Algorithm N, line L"
in docstrings, "Alg. N, line L" in comments. Lines are numbered as the paper prints
them, every line counted, ``end`` lines included; so Algorithm 1's Layer 2 is lines
2–10 and Algorithm 4's Step 2 lines 3–17, as the paper's text says.
"""

from __future__ import annotations

import bisect
import functools
import heapq
import itertools
import math
from collections.abc import Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from itertools import repeat
from pathlib import Path
from typing import NamedTuple

import networkx as nx
import numpy as np

from uavhitch.errors import InvalidInputError, NoPathError
from uavhitch.planning.reservations import ReservationTable
from uavhitch.planning.space import SearchSpace

__all__ = [
    "PathLeg",
    "PathResult",
    "SearchCounters",
    "budget_limit",
    "constrained_shortest_path",
    "earliest_arrivals",
    "multimodal_search",
    "read_orlib_rcsp",
]

#: Relative slack on every flight budget (absolute below 1 s), for rounding only.
_SLACK = 1e-9


def budget_limit(budget: float) -> float:
    """The largest flight accepted within ``budget``: ``budget + 1e-9 max(1, budget)``.

    The one rounding rule of every planner's budget test (direct, single hop, the
    exact search): flight times are sums of distances over speeds, so a path exactly
    at the budget must not fail by a rounding error of the last bits.
    """
    return budget + _SLACK * max(1.0, budget)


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
        for r in node_resources:
            if not any(r in G.nodes[v] for v in nodes):
                raise InvalidInputError(
                    f"no node has attribute {r!r} named in node_resources (misspelt?); "
                    "nodes without it count 0, but an attribute on no node is an error"
                )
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
    raw = data[key]
    if isinstance(raw, bool | str | bytes) or not isinstance(raw, int | float | np.number):
        raise InvalidInputError(
            f"{where!r}: attribute {key!r} is not a number (got {type(raw).__name__} {raw!r})"
        )
    try:
        value = float(raw)
    except (TypeError, ValueError, OverflowError):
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
    limit = budgets + _SLACK * np.maximum(1.0, budgets)  # budget_limit, per resource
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

    This is Algorithm 4, lines 1–18, made exact (the line-by-line map is in
    :mod:`uavhitch.planning.cabps`).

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

    A one-stage leg that the straight flight cannot serve within the budget (without
    ride limits) also bounds the time still needed by the flight already used: ``h(u,
    f) = max(static bound, max_λ D_λ(u) - λ (budget - f))``, ``D_λ`` the static least
    ``time + λ flight`` to the goal (a Lagrangian relaxation of the budget; admissible
    and consistent, :func:`_far_leg_terms`). Labels at a state then leave the queue in
    order of ``time + h(u, f)``, so a popped label is tested against every label
    popped at its state (a staircase of times and flights), not against the least
    flight alone. On the dense-transit plan this expands about a fifth of the labels;
    the optimum is the same.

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
        ``None`` when no path fits the budget (Algorithm 4, line 18).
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


# ----------------------------------------------------------------- labels and bounds

#: How a label was reached: the start of the search, a flight, a ride.
_START, _FLY, _RIDE = 0, 1, 2


class _Label(NamedTuple):
    """A partial path of the multimodal search: its last step and where it stands."""

    time: float  #: arrival time at ``node``
    flight: float  #: flight used since the start, over all stages
    stage: int  #: stages completed (``len(stages)``: the goal is reached)
    rides: int  #: rides taken in this stage (always 0 when rides are not limited)
    node: int  #: interchange ``0..I-1`` or point ``I + p``
    parent: int  #: index of the label this one extends (-1: the start)
    kind: int  #: how ``node`` was reached: ``_START``, ``_FLY`` or ``_RIDE``
    edge: int  #: the ride edge of a ``_RIDE`` (-1 otherwise)
    board: float  #: boarding time of that ride (NaN otherwise)


#: How a search stores its labels: plain tuples of ``_Label``'s fields, in order. A
#: search may hold hundreds of thousands; the garbage collector stops tracking tuples
#: of numbers but keeps tracking ``NamedTuple`` instances, and scanning them made the
#: search about a tenth slower. Labels are read back with :data:`_as_label`.
_StoredLabel = tuple[float, float, int, int, int, int, int, int, float]

#: The ``_Label`` view of a stored label (``tuple.__new__``, no Python-level call).
_as_label = functools.partial(tuple.__new__, _Label)


class _RideLists(NamedTuple):
    """The ride table as Python lists (cached in the space), for the per-label loops."""

    slices: list[tuple[int, int]]  #: per interchange, the ride edges leaving it (first, end)
    uniform: list[bool]  #: per interchange, whether they all wait its W_i
    wait: list[float]  #: per interchange, W_i
    to: list[int]  #: per ride edge, the alighting interchange
    dt: list[float]  #: per ride edge, the vehicle time


def _ride_lists(space: SearchSpace) -> _RideLists:
    """:class:`_RideLists` of ``space`` (built once per space)."""
    hit = space._cache.get("ride_lists")
    if hit is None:
        hit = space._cache["ride_lists"] = _RideLists(
            list(itertools.pairwise(space.ride_start.tolist())),
            space.uniform_wait.tolist(),
            space.wait.tolist(),
            space.ride_to.tolist(),
            space.ride_dt.tolist(),
        )
    return hit


def _flights_on(space: SearchSpace, u: int, reverse: bool) -> tuple[np.ndarray, np.ndarray]:
    """The interchanges other than ``u`` where a ride leaves (arrives, ``reverse``),
    sorted by the flight from ``u``, and those flights (``u < 0``: from point ``-1 - u``).

    A label that flies to an interchange can only ride on from there, so a flight to
    one where no ride leaves leaves no label behind. Cached per interchange (a point
    starts a search or two: not cached, so that the cache stays ``I × I``)."""
    key = ("flights_on", reverse)
    per = space._cache.get(key)
    if per is None:
        e_start = space.rev_start if reverse else space.ride_start
        per = space._cache[key] = {"boarders": np.flatnonzero(e_start[1:] > e_start[:-1])}
    hit = per.get(u)
    if hit is None:
        boarders = per["boarders"]
        if u >= 0:
            boarders = boarders[boarders != u]
            row = space.fly_ii[u, boarders]
        else:
            row = space.fly_pi[-1 - u, boarders]
        order = np.argsort(row, kind="stable")
        hit = (boarders[order], row[order])
        if u >= 0:
            per[u] = hit
    return hit


def _check_query(
    space: SearchSpace,
    start: int,
    stages: Sequence[Sequence[int]],
    t0: float,
    budget: float,
    max_rides: int | None,
) -> list[np.ndarray]:
    """The sorted, distinct target points of each stage; raises on a malformed query."""
    if len(stages) == 0:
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
    return targets


def _goal_bounds(
    space: SearchSpace,
    start: int,
    targets: Sequence[np.ndarray],
    points: np.ndarray,
    *,
    reverse: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """Static lower bounds on the time and the flight still needed to reach the goal.

    Returns ``(to_goal_time, to_goal_flight)``, each of shape ``(S + 1, I + P)`` with
    ``P`` the search's own points (``points``, sorted: the start and the targets): row
    ``s`` bounds a label in stage ``s`` at each node, through the remaining stages
    (ignoring occupancy and the budget); row ``S`` (goal reached) is 0. The time row is
    the A* heuristic ``h``; the flight row prunes labels that cannot reach the goal
    within the budget. Only interchanges and the points where stage ``s`` can start
    (the start, or stage ``s - 1``'s targets) get finite values.
    """
    n_i = space.n_interchanges
    n_st = len(targets)
    # rest_*[s][k]: from target k of stage s through the later stages to the goal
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
    to_goal_t = np.full((n_st + 1, n_i + points.size), math.inf)
    to_goal_f = np.full((n_st + 1, n_i + points.size), math.inf)
    to_goal_t[n_st, :] = 0.0
    to_goal_f[n_st, :] = 0.0
    for s in range(n_st):
        for k, p in enumerate(targets[s].tolist()):
            ht, hfl = space.lb_to_point(p, reverse=reverse)
            np.minimum(to_goal_t[s, :n_i], ht + rest_t[s][k], out=to_goal_t[s, :n_i])
            np.minimum(to_goal_f[s, :n_i], hfl + rest_f[s][k], out=to_goal_f[s, :n_i])
        starts = targets[s - 1].tolist() if s > 0 else [start]
        for p in starts:
            bt = bf = math.inf
            for k, q in enumerate(targets[s].tolist()):
                lt_, lf_ = space.lb_point_to_point(p, q, reverse=reverse) if p != q else (0.0, 0.0)
                bt = min(bt, lt_ + rest_t[s][k])
                bf = min(bf, lf_ + rest_f[s][k])
            node = n_i + int(np.searchsorted(points, p))
            to_goal_t[s, node] = bt
            to_goal_f[s, node] = bf
    return to_goal_t, to_goal_f


#: Flight weights of the Lagrangian heuristic of far legs (:func:`_far_leg_terms`).
_FLIGHT_WEIGHTS = (0.25, 0.5, 1.0, 2.0)

#: Relative margin of :func:`_far_leg_terms` (rounding of a few sums of flight times).
_H_MARGIN = 1e-9


def _weighted_to(space: SearchSpace, goal: int, lam: float) -> np.ndarray:
    """:meth:`SearchSpace.weighted_time_bound` to point ``goal`` (cached for depots,
    the goals of every package's way back)."""
    if goal >= space.n_depots:
        return space.weighted_time_bound(space.fly_pi[goal], flight_weight=lam)
    key = ("weighted_to", goal, lam)
    hit = space._cache.get(key)
    if hit is None:
        hit = space._cache[key] = space.weighted_time_bound(space.fly_pi[goal], flight_weight=lam)
    return hit


def _far_leg_terms(
    space: SearchSpace, start: int, goal: int, limit: float, points: np.ndarray
) -> list[tuple[float, np.ndarray]] | None:
    """The Lagrangian terms of the A* heuristic of a leg that the straight flight cannot
    serve (``None`` for any other leg).

    The static time bound ignores the flight budget, so on a leg longer than the budget
    it sees the straight flight, and the search expands every label that could still
    beat it. For any weight ``λ >= 0`` a way on from a label at node ``u`` that has used
    ``f`` of flight flies at most ``limit - f`` more, so it takes at least ``D_λ(u) - λ
    (limit - f)``, with ``D_λ`` the static least ``time + λ flight`` to the goal
    (:meth:`SearchSpace.weighted_time_bound`). Returns ``(λ, c_λ)`` per weight with
    ``c_λ = D_λ - λ limit`` less a margin far above rounding, over the nodes of the
    search (interchanges, then ``points``; the goal's entry is never read): the
    heuristic of a label is ``max(static bound, max_λ c_λ[u] + λ f)``, admissible and
    consistent (an edge of time ``τ`` and flight ``φ <= τ`` lowers ``D_λ`` by at most
    ``τ + λ φ``).
    """
    direct = space.fly_point(start, goal)
    if direct <= limit:
        return None
    n_i = space.n_interchanges
    node = n_i + int(np.searchsorted(points, start))
    terms = []
    for lam in _FLIGHT_WEIGHTS:
        d = _weighted_to(space, goal, lam)
        c = np.full(n_i + points.size, -math.inf)
        c[:n_i] = d - lam * limit
        at_start = min((1.0 + lam) * direct, float(((1.0 + lam) * space.fly_pi[start] + d).min()))
        c[node] = at_start - lam * limit
        c -= _H_MARGIN * (1.0 + np.abs(c))
        terms.append((lam, c))
    return terms


# ------------------------------------------------------------------ the search itself


class _MultimodalSearch:
    """One label-setting A* search (Algorithm 4, lines 3–18; see :func:`multimodal_search`).

    A *state* is ``(stage, rides, node)``. The nodes are the interchanges ``0..I-1``
    and then only the ``P`` points this search can visit (its start and its targets,
    sorted; ``I + j`` is ``points[j]``), so that a search's arrays do not grow with the
    number of packages. Per state the search keeps what its dominance tests need, each
    an array of shape ``(S + 1, R, I + P)``:

    ``popped_flight``
        least flight of a label expanded there (labels at a state are expanded in
        non-decreasing time, so a later one is dominated unless it uses less flight);
    ``fastest_time``, ``fastest_flight``
        the earliest label queued there, and its flight;
    ``leanest_time``, ``leanest_flight``
        the label with the least flight queued there, and its time.

    A new label is not queued when one of these already has no later time and no
    more flight: the two queued labels catch many dominated labels before they enter
    the queue, the popped one catches the rest (exactly) as they leave it. The queue
    holds ``(time + h, time, label index)``: ties go to the earlier time, then to the
    older label, so the search is deterministic.
    """

    def __init__(
        self,
        space: SearchSpace,
        start: int,
        targets: list[np.ndarray],
        t0: float,
        limit: float,
        table: ReservationTable,
        *,
        max_rides: int | None,
        forbidden: Mapping[int, Sequence[tuple[float, float]]],
        reverse: bool,
    ) -> None:
        self.space = space
        self.targets = targets
        self.table = table
        self.forbidden = forbidden
        self.reverse = reverse
        self.limit = limit
        self.max_rides = max_rides
        self.track_rides = max_rides is not None
        self.n_i = space.n_interchanges
        self.n_stages = len(targets)
        self.points = np.unique(np.concatenate([np.asarray([start], dtype=np.int64), *targets]))
        self.points_l: list[int] = self.points.tolist()
        self.target_nodes = [self.n_i + np.searchsorted(self.points, t) for t in targets]
        self.to_goal_t, self.to_goal_f = _goal_bounds(
            space, start, targets, self.points, reverse=reverse
        )
        # a one-stage leg beyond the straight flight: heuristic in (node, flight), and a
        # popped label is tested against every label popped at its state (_popped_at)
        self.far = (
            _far_leg_terms(space, start, int(targets[0][0]), limit, self.points)
            if self.n_stages == 1
            and targets[0].size == 1
            and self.n_i
            and not reverse
            and max_rides is None
            else None
        )
        self.far_l = [(lam, c.tolist()) for lam, c in self.far] if self.far else []
        self.stairs: dict[int, tuple[list[float], list[float]]] = {}
        n_r = 1 if max_rides is None else max_rides + 1
        shape = (self.n_stages + 1, n_r, self.n_i + self.points.size)
        # the five arrays are views of one, so that a push reads all five at its nodes
        # in one indexing operation
        self.state = np.full((5, *shape), math.inf)
        self.popped_flight = self.state[0]
        self.fastest_time = self.state[1]
        self.fastest_flight = self.state[2]
        self.leanest_time = self.state[3]
        self.leanest_flight = self.state[4]
        rl = _ride_lists(space)
        self.ride_slices, self.uniform_l, self.wait_l = rl.slices, rl.uniform, rl.wait
        self.ride_to_l, self.ride_dt_l = rl.to, rl.dt
        # the bounds as Python lists, for the per-label loop of _push_rides0
        self.to_goal_t_l: list[list[float]] = self.to_goal_t.tolist()
        self.to_goal_f_l: list[list[float]] = self.to_goal_f.tolist()
        # per stage, the state arrays of no ride count, and the four a push writes
        self.rows0 = [
            (self.state[:, k, 0], *(self.state[j, k, 0] for j in range(1, 5)))
            for k in range(self.n_stages + 1)
        ]
        self.edge_ids = np.arange(space.ride_to.size, dtype=np.int64)
        # Alg. 4, lines 1 and 3: an empty priority queue Q, then push the start d
        node = self.start_node = self.n_i + int(np.searchsorted(self.points, start))
        self.labels: list[_StoredLabel] = [(t0, 0.0, 0, 0, node, -1, _START, -1, math.nan)]
        self.heap: list[tuple[float, float, int]] = [(t0 + self.h_at(node, 0.0), t0, 0)]
        self.pushed = 1
        self.expanded = 0
        self.cut_margin = 1e-9 * max(1.0, limit)  # of the flight limit's pre-cut in expand

    def h_at(self, node: int, flight: float) -> float:
        """The heuristic of a stage-0 label at ``node`` with ``flight`` used."""
        h = float(self.to_goal_t[0, node])
        for lam, c in self.far or ():
            h = max(h, float(c[node]) + lam * flight)
        return h

    def _keys(self, stage: int, nd: np.ndarray, tt: np.ndarray, ff: np.ndarray | float) -> list:
        """Queue keys ``time + h`` of labels at ``nd`` (Python floats)."""
        h = self.to_goal_t[stage, nd]
        if self.far is not None and stage == 0:
            for lam, c in self.far:
                h = np.maximum(h, c[nd] + lam * ff)
        return (tt + h).tolist()

    def reachable(self, start: int) -> bool:
        """Whether the static flight bound lets the start reach the goal at all."""
        return bool(self.to_goal_f[0, self.start_node] <= self.limit)

    # -------------------------------------------------------------- queueing

    def push(
        self,
        stage: int,
        rides: int,
        nodes: np.ndarray,
        times: np.ndarray,
        flights: np.ndarray | float,
        parent: int,
        kind: int,
        edges: np.ndarray | None,
        board: float,
    ) -> None:
        """Queue the labels that reach ``nodes`` at ``times`` with ``flights`` (vectorised).

        Alg. 4, line 10 (the flight limit, here with the static least flight still
        needed to the goal) and line 14 (push into ``Q``), less the dominated labels.
        ``nodes`` are distinct.
        """
        if rides == 0:
            self._push0(stage, nodes, times, flights, parent, kind, edges, board)
            return
        if not isinstance(flights, np.ndarray):
            flights = np.full(nodes.size, flights)
        popped = self.popped_flight[stage]
        least = popped[: rides + 1, nodes].min(axis=0) if rides else popped[0, nodes]
        fastest_t = self.fastest_time[stage, rides]
        fastest_f = self.fastest_flight[stage, rides]
        leanest_t = self.leanest_time[stage, rides]
        leanest_f = self.leanest_flight[stage, rides]
        ok = (flights + self.to_goal_f[stage, nodes] <= self.limit) & (flights < least)
        ok &= ~((fastest_t[nodes] <= times) & (fastest_f[nodes] <= flights))
        ok &= ~((leanest_t[nodes] <= times) & (leanest_f[nodes] <= flights))
        idx = np.flatnonzero(ok)
        if idx.size == 0:
            return
        nd, tt, ff = nodes[idx], times[idx], flights[idx]
        faster = tt < fastest_t[nd]
        fastest_t[nd[faster]] = tt[faster]
        fastest_f[nd[faster]] = ff[faster]
        leaner = ff < leanest_f[nd]
        leanest_t[nd[leaner]] = tt[leaner]
        leanest_f[nd[leaner]] = ff[leaner]
        self._queue(stage, rides, nd, tt, ff.tolist(), parent, kind, edges, idx, board)

    def _push0(
        self,
        stage: int,
        nodes: np.ndarray,
        times: np.ndarray,
        flights: np.ndarray | float,
        parent: int,
        kind: int,
        edges: np.ndarray | None,
        board: float,
    ) -> None:
        """:meth:`push` with no ride count (``rides == 0``): the same tests and updates,
        with the five state arrays read at ``nodes`` at once. ``flights``: one per node,
        or one for all (a ride uses none)."""
        scalar = not isinstance(flights, np.ndarray)
        st = self.state[:, stage, 0]
        here = st[:, nodes]  # popped flight, fastest (t, f), leanest (t, f)
        ok = flights + self.to_goal_f[stage, nodes] <= self.limit
        ok &= flights < here[0]
        ok &= (here[1] > times) | (here[2] > flights)
        ok &= (here[3] > times) | (here[4] > flights)
        idx = ok.nonzero()[0]
        n = idx.size
        if n == 0:
            return
        ff = flights
        if n == nodes.size:
            nd, tt = nodes, times
        else:
            nd, tt, here = nodes[idx], times[idx], here[:, idx]
            if not scalar:
                ff = ff[idx]  # type: ignore[index]
        faster = tt < here[1]
        if faster.any():
            at = nd[faster]
            st[1, at] = tt[faster]
            st[2, at] = ff if scalar else ff[faster]  # type: ignore[index]
        leaner = ff < here[4]
        if leaner.any():
            at = nd[leaner]
            st[3, at] = tt[leaner]
            st[4, at] = ff if scalar else ff[leaner]  # type: ignore[index]
        fl: Iterable[float] = repeat(float(ff), n) if scalar else ff.tolist()  # type: ignore[union-attr]
        keys = self._keys(stage, nd, tt, ff) if self.far is not None and stage == 0 else None
        self._queue(stage, 0, nd, tt, fl, parent, kind, edges, idx, board, keys)

    def _push_rides0(
        self, stage: int, a: int, z: int, board: float, wait: float, f: float, parent: int
    ) -> None:
        """:meth:`_push0` of the rides ``a..z-1`` (ride edges from one interchange, all
        waiting ``wait`` after ``board``) of the label ``parent`` with flight ``f``, one
        label at a time on Python floats: the same tests, updates, labels and queue
        entries in the same order, without numpy's per-call cost on a few edges."""
        st, w_fast_t, w_fast_f, w_lean_t, w_lean_f = self.rows0[stage]
        dest = self.ride_to_l[a:z]
        popped, fast_t, fast_f, lean_t, lean_f = st[:, self.space.ride_to[a:z]].tolist()
        to_f, to_t = self.to_goal_f_l[stage], self.to_goal_t_l[stage]
        limit, dt = self.limit, self.ride_dt_l
        labels, heap, heappush = self.labels, self.heap, heapq.heappush
        base = board + wait
        # a far leg's heuristic at flight f (rides use none): max(static, c_λ[v] + λ f)
        far = [(c, lam * f) for lam, c in self.far_l] if stage == 0 and self.far_l else None
        for j, v in enumerate(dest):
            if not (f + to_f[v] <= limit and f < popped[j]):
                continue
            tt = base + dt[a + j]
            if (fast_t[j] <= tt and fast_f[j] <= f) or (lean_t[j] <= tt and lean_f[j] <= f):
                continue
            if tt < fast_t[j]:
                w_fast_t[v] = tt
                w_fast_f[v] = f
            if f < lean_f[j]:
                w_lean_t[v] = tt
                w_lean_f[v] = f
            h = to_t[v]
            if far is not None:
                for c, lf in far:
                    x = c[v] + lf
                    if x > h:
                        h = x
            heappush(heap, (tt + h, tt, len(labels)))
            labels.append((tt, f, stage, 0, v, parent, _RIDE, a + j, board))
            self.pushed += 1

    def _queue(
        self,
        stage: int,
        rides: int,
        nd: np.ndarray,
        tt: np.ndarray,
        flights: Iterable[float],
        parent: int,
        kind: int,
        edges: np.ndarray | None,
        idx: np.ndarray,
        board: float,
        keys: list | None = None,
    ) -> None:
        """Append the kept labels (``nd``, ``tt``, ``flights``) and push them into ``Q``
        (``keys``: their queue keys, when the heuristic depends on the flight)."""
        n = nd.size
        if keys is None:
            keys = (tt + self.to_goal_t[stage, nd]).tolist()
        tt_l = tt.tolist()
        base = len(self.labels)
        self.labels.extend(  # the fields of _Label, in order
            zip(
                tt_l,
                flights,
                repeat(stage, n),
                repeat(rides, n),
                nd.tolist(),
                repeat(parent, n),
                repeat(kind, n),
                repeat(-1, n) if edges is None else edges[idx].tolist(),
                repeat(board, n),
                strict=True,
            )
        )
        heap, heappush = self.heap, heapq.heappush
        for entry in zip(keys, tt_l, range(base, base + n), strict=True):
            heappush(heap, entry)
        self.pushed += n

    # ------------------------------------------------------------- expanding

    def expand(self, index: int, label: _Label) -> None:
        """Queue every neighbour of a popped label (Alg. 4, lines 9–14)."""
        t, f, s, r, u, _parent, kind, _edge, _board = label
        n_i = self.n_i
        may_ride = not self.track_rides or r < self.max_rides  # type: ignore[operator]
        if u < n_i and may_ride:
            self._rides(index, label)
        # flights leave only from a stage start or a ride's end: flying on from a
        # point reached by flight is never faster than flying straight (triangle)
        if kind == _FLY and u < n_i:
            return
        space = self.space
        row = space.fly_ii[u] if u < n_i else space.fly_pi[self.points_l[u - n_i]]
        if n_i and may_ride:  # to another interchange, to ride on from there
            # only where a ride leaves and within the flight limit (push tests it exactly;
            # the cut keeps a margin far above rounding), in interchange order as before
            key = u if u < n_i else -1 - self.points_l[u - n_i]
            near, fly = _flights_on(space, key, self.reverse)
            cut = int(np.searchsorted(fly, (self.limit - f) + self.cut_margin, side="right"))
            if cut:
                to = np.sort(near[:cut])
                self.push(s, r, to, t + row[to], f + row[to], index, _FLY, None, math.nan)
        # to this stage's targets: the label moves on to the next stage
        tg = self.targets[s]
        frow = space.fly_pi[tg, u] if u < n_i else space.fly_points(self.points_l[u - n_i], tg)
        self.push(s + 1, 0, self.target_nodes[s], t + frow, f + frow, index, _FLY, None, math.nan)

    def _rides(self, index: int, label: _Label) -> None:
        """Board a vehicle at interchange ``label.node``: every route, every later stop.

        Alg. 4, lines 11–12: a ride edge costs the response time ``W̄_u`` (or, on a
        scheduled route, the timetable's wait) after the first boarding time that the
        occupancy constraints ``I_c`` (the reservation table, and CBS's forbidden
        intervals) allow; it uses no flight.
        """
        t, f, s, r, u = label.time, label.flight, label.stage, label.rides, label.node
        space = self.space
        rides = r + 1 if self.track_rides else 0
        if self.reverse:  # the reversed static graph: rides into u, no occupancy, no path
            sl = space.rides_into(u)
            if sl.stop > sl.start:
                dest = space.rev_to[sl]
                times = t + space.rev_cost[sl]
                self.push(s, rides, dest, times, f, index, _RIDE, None, math.nan)
            return
        a, z = self.ride_slices[u]
        if z <= a:
            return
        if not self.track_rides and self.uniform_l[u]:
            wait = self.wait_l[u]
            board = self.table.earliest_start(u, t, wait, forbidden=self.forbidden.get(u, ()))
            self._push_rides0(s, a, z, board, wait, f, index)
            return
        sl = slice(a, z)
        # one boarding time per distinct wait: W_u, or a timetable's wait (GTFS routes)
        edge_ids = self.edge_ids
        groups = (
            ((self.wait_l[u], sl),)
            if self.uniform_l[u]
            else tuple(
                (float(w), edge_ids[sl][space.ride_wait[sl] == w])
                for w in np.unique(space.ride_wait[sl])
            )
        )
        forbidden = self.forbidden.get(u, ())
        for wait, sel in groups:
            board = self.table.earliest_start(u, t, wait, forbidden=forbidden)
            dest = space.ride_to[sel]
            times = board + wait + space.ride_dt[sel]
            self.push(s, rides, dest, times, f, index, _RIDE, edge_ids[sel], board)

    # ------------------------------------------------------------------- run

    def run(self, arrivals: dict[int, float] | None, n_goal: int) -> int:
        """Pop labels until the goal (Alg. 4, lines 4–8); return its label index or -1.

        With ``arrivals``, record the first arrival at each of ``n_goal`` goal points
        instead, and stop when all are in.
        """
        heap, labels = self.heap, self.labels
        popped_flight = self.popped_flight
        n_i, n_stages = self.n_i, self.n_stages
        heappop = heapq.heappop
        far = self.far is not None
        while heap:  # Alg. 4, line 4
            _, t, index = heappop(heap)  # Alg. 4, line 5
            label: _Label = _as_label(labels[index])
            s, r, u = label.stage, label.rides, label.node
            if s == n_stages:  # Alg. 4, line 6: c == e, the goal
                if arrivals is None:
                    return index  # Alg. 4, line 7
                q = self.points_l[u - n_i]
                if q not in arrivals:
                    arrivals[q] = t
                    if len(arrivals) >= n_goal:
                        break
                continue
            f = label.flight
            if far and s == 0:
                if self._popped_at(u, t, f):
                    continue  # dominated by a label expanded here before
            elif f >= (popped_flight[s, : r + 1, u].min() if r else popped_flight[s, 0, u]):
                continue  # dominated by a label expanded here before
            else:
                popped_flight[s, r, u] = f
            self.expanded += 1
            self.expand(index, label)
        return -1  # Alg. 4, line 18: no path

    def _popped_at(self, u: int, t: float, f: float) -> bool:
        """Whether a label popped at node ``u`` before has no later time and no more
        flight than ``(t, f)``; if none has, ``(t, f)`` joins them (far legs only).

        With a heuristic that grows with the flight, labels at a node leave the queue in
        order of ``time + h(flight)``, not of time, so the least flight popped there is
        no test: the popped labels are kept as a staircase (times ascending, flights
        descending) and searched by time."""
        stair = self.stairs.get(u)
        if stair is None:
            self.stairs[u] = ([t], [f])
            return False
        times, flights = stair
        k = bisect.bisect_right(times, t)
        if k and flights[k - 1] <= f:
            return True
        end = k
        while end < len(times) and flights[end] >= f:
            end += 1
        times[k:end] = [t]
        flights[k:end] = [f]
        return False

    def path(self, goal: int) -> PathResult:
        """The path that ends in label ``goal``, as legs (Alg. 4, line 7)."""
        labels = self.labels
        chain = []
        index = goal
        while index >= 0:
            chain.append(index)
            index = _as_label(labels[index]).parent
        chain.reverse()
        wait = self.space.ride_wait  # per ride edge: W_i, or a timetable's wait
        legs: list[PathLeg] = []
        stage_ends: list[tuple[int, float, float]] = []
        occupancy: list[tuple[int, float, float]] = []
        for prev_index, cur_index in itertools.pairwise(chain):
            prev, cur = _as_label(labels[prev_index]), _as_label(labels[cur_index])
            a, b = self.node_id(prev.node), self.node_id(cur.node)
            if cur.kind == _FLY:
                legs.append(PathLeg("fly", a, b, prev.time, cur.time))
            else:
                tb = cur.board
                if tb > prev.time:
                    legs.append(PathLeg("hold", a, a, prev.time, tb))
                dep = tb + float(wait[cur.edge])
                route = int(self.space.ride_route[cur.edge])
                legs.append(PathLeg("ride", a, b, tb, cur.time, route=route, board=tb, depart=dep))
                if dep > tb:
                    occupancy.append((a, tb, dep))
            if cur.stage != prev.stage:
                stage_ends.append((b - self.n_i, cur.time, cur.flight))
        end = _as_label(labels[goal])
        return PathResult(
            arrival=end.time,
            flight=end.flight,
            legs=tuple(legs),
            stage_ends=tuple(stage_ends),
            occupancy=tuple(occupancy),
        )

    def node_id(self, node: int) -> int:
        """A node of this search as :class:`PathLeg` numbers it (interchange, or I + point)."""
        return node if node < self.n_i else self.n_i + self.points_l[node - self.n_i]

    def count(self, counters: SearchCounters | None) -> None:
        """Add this search's work to ``counters``."""
        if counters is not None:
            counters.searches += 1
            counters.labels_pushed += self.pushed
            counters.labels_expanded += self.expanded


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
    """Run one search: the path (``collect=False``) or the earliest arrivals (``True``)."""
    targets = _check_query(space, start, stages, t0, budget, max_rides)
    if table is None:
        table = ReservationTable(space.n_interchanges, space.capacity)
    limit = budget_limit(budget)  # Alg. 4, line 1: the flight limit T̄
    search = _MultimodalSearch(
        space,
        start,
        targets,
        t0,
        limit,
        table,
        max_rides=max_rides,
        forbidden=forbidden or {},
        reverse=reverse,
    )
    arrivals: dict[int, float] | None = {} if collect else None
    if not search.reachable(start):
        return {} if arrivals is not None else None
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
    goal = search.run(arrivals, n_goal)
    search.count(counters)
    if arrivals is not None:
        return arrivals
    if goal < 0:
        return None  # Alg. 4, line 18: the subtask fails
    return search.path(goal)
