"""Problem P1 as a minimum-cost circulation (paper, Sec. IV, eqs. P1:1-P1:5; Algorithm 2, line 2).

Every package ``g`` is split into an entry node (demand 1) and an exit node (supply 1):
the arcs ``d -> g_in`` (cost ``w[d, g]``, capacity 1) and ``g_out -> d`` (cost
``w[g, d]``, capacity 1) make constraints P1:2 and P1:4; depots conserve flow (P1:3,
read as "in = out", which is what the paper's circulation argument needs); the depot
arcs ``d -> d'`` are uncapacitated with cost ``D[d, d']``, the shortest chain of empty
moves (P1:5). The network matrix is totally unimodular, so the LP relaxation the paper
speaks of has an integral optimum, found here by OR-Tools ``SimpleMinCostFlow``.

With ``hub_capacity=N`` a hub node ``S`` joins: arcs ``S -> d`` and ``d -> S`` of cost
0 through one arc of capacity ``N``. That is the relaxation of ``N`` *open* walks (each
UAV starts and ends at any depot): closing each walk through the hub turns the union of
the walks of any solution into a feasible flow, so its optimum is ``<=`` the sum of the
``N`` walk costs of every solution (:mod:`uavhitch.allocation.bounds`).

Integer costs
-------------
Times are multiplied by ``scale`` and rounded (to nearest for the heuristic, *down* for
the lower bound, so that the integer optimum divided by ``scale`` can never exceed the
real optimum). ``scale`` is 10**6 per time unit (microseconds when times are seconds)
unless that risks overflow in OR-Tools' cost scaling, in which case it shrinks so that
``max_cost * scale * (n_nodes + 1) * (total_flow_bound + 1) <= 2**62``. The reported
``cost`` is recomputed from the real times of the arcs used.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from ortools.graph.python import min_cost_flow

from uavhitch.allocation._validate import Instance
from uavhitch.errors import InfeasibleError

__all__ = ["Circulation", "cost_scale", "min_cost_circulation", "to_integer_costs"]

logger = logging.getLogger(__name__)

SCALE = 1e6
_LIMIT = 2**62


@dataclass(frozen=True, eq=False)
class Circulation:
    """An optimal integral solution of P1 (or of its hub relaxation).

    Attributes
    ----------
    source, sink
        ``(M,)`` local depot each package is flown from / returned to.
    empty
        ``(K, K)`` number of empty moves (each along the closure ``D``) ``d -> d'``.
    starts, ends
        ``(K,)`` hub flow ``S -> d`` / ``d -> S`` (walk starts / ends); zeros without hub.
    cost
        Real cost ``sum w x`` of the arcs used (hub arcs cost 0).
    integer_cost
        The optimum of the integer (scaled) problem solved.
    scale
        Multiplier applied before rounding.
    """

    source: np.ndarray
    sink: np.ndarray
    empty: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    cost: float
    integer_cost: int
    scale: float

    def __post_init__(self) -> None:
        if self.source.shape != self.sink.shape:
            raise ValueError("source and sink must have the same shape")


def cost_scale(max_cost: float, n_nodes: int, flow_bound: int) -> float:
    """The scale factor of the integer-cost rule stated in the module docstring."""
    if not np.isfinite(max_cost) or max_cost <= 0:
        return SCALE
    allowed = _LIMIT / ((n_nodes + 1) * (flow_bound + 1))
    return float(min(SCALE, allowed / max_cost))


def to_integer_costs(
    values: np.ndarray, scale: float, rounding: Literal["nearest", "floor"]
) -> np.ndarray:
    """Scale and round ``values`` to int64 (``nearest`` or ``floor``)."""
    x = np.asarray(values, dtype=np.float64) * scale
    return (np.rint(x) if rounding == "nearest" else np.floor(x)).astype(np.int64)


def min_cost_circulation(
    inst: Instance,
    dist: np.ndarray,
    *,
    hub_capacity: int | None = None,
    rounding: Literal["nearest", "floor"] = "nearest",
) -> Circulation:
    """Solve P1 (or its hub relaxation) exactly with OR-Tools ``SimpleMinCostFlow``.

    Parameters
    ----------
    inst
        The validated instance.
    dist
        ``(K, K)`` shortest empty-move times (:func:`uavhitch.allocation.model.depot_closure`).
    hub_capacity
        ``None`` for the closed circulation P1; ``N`` for the open-walk relaxation.
    rounding
        Integer rounding of the scaled costs: ``"nearest"`` or ``"floor"``.

    Returns
    -------
    Circulation

    Raises
    ------
    InfeasibleError
        If no circulation exists (some package's only return depots cannot reach its
        only start depots by empty moves).
    """
    k, m = inst.t_dg.shape
    n_nodes = k + 2 * m + (2 if hub_capacity is not None else 0)
    # packages with the same times (parcels at one address) share one entry and one
    # exit node carrying all their units: the same optimum with fewer arcs
    group, first, count = _same_times(inst.t_dg, inst.t_gd)
    n_g = first.size
    g_dg, g_gd = inst.t_dg[:, first], inst.t_gd[first, :]
    n_arc_nodes = k + 2 * n_g + (2 if hub_capacity is not None else 0)
    dd_t, dd_h = np.nonzero(np.isfinite(dist) & ~np.eye(k, dtype=bool))
    dg_d, dg_g = np.nonzero(np.isfinite(g_dg))
    gd_g, gd_d = np.nonzero(np.isfinite(g_gd))
    c_dg = g_dg[dg_d, dg_g]
    c_gd = g_gd[gd_g, gd_d]
    c_dd = dist[dd_t, dd_h]
    max_cost = max(float(c.max()) if c.size else 0.0 for c in (c_dg, c_gd, c_dd))
    hub_n = 0 if hub_capacity is None else int(hub_capacity)
    scale = cost_scale(max_cost, n_nodes, 3 * m + 2 * hub_n)

    tails = [dg_d, k + n_g + gd_g, dd_t]
    heads = [k + dg_g, gd_d, dd_h]
    caps = [count[dg_g], count[gd_g], np.full(dd_t.size, m)]
    costs = [to_integer_costs(c, scale, rounding) for c in (c_dg, c_gd, c_dd)]
    if hub_capacity is not None:
        s_in, s_out = k + 2 * n_g, k + 2 * n_g + 1
        dep = np.arange(k)
        tails += [np.array([s_in]), np.full(k, s_out), dep]
        heads += [np.array([s_out]), dep, np.full(k, s_in)]
        caps += [np.array([hub_n]), np.full(k, hub_n), np.full(k, hub_n)]
        costs += [np.zeros(1, np.int64), np.zeros(k, np.int64), np.zeros(k, np.int64)]
    tail = np.concatenate(tails).astype(np.int32)
    head = np.concatenate(heads).astype(np.int32)
    cap = np.concatenate(caps).astype(np.int64)
    cost = np.concatenate(costs).astype(np.int64)

    supplies = np.zeros(n_arc_nodes, dtype=np.int64)
    supplies[k : k + n_g] = -count
    supplies[k + n_g : k + 2 * n_g] = count
    arcs = _Arcs(k, n_g, tail, head, cap, cost, dg_d.size, gd_g.size, dd_t.size)
    flows, status = _solve_priced(
        arcs, supplies, lambda: (_ranks(g_dg, 0)[dg_d, dg_g], _ranks(g_gd, 1)[gd_g, gd_d])
    )
    if status != _OPTIMAL:
        what = "circulation P1" if hub_capacity is None else "open-walk relaxation"
        raise InfeasibleError(
            f"the {what} has no solution (OR-Tools status {status}): some package's "
            "return depots cannot reach its start depots by empty moves"
        )
    optimal_cost = int((flows * cost).sum())
    n_dg, n_gd, n_dd = dg_d.size, gd_g.size, dd_t.size
    f_dg = flows[:n_dg]
    f_gd = flows[n_dg : n_dg + n_gd]
    f_dd = flows[n_dg + n_gd : n_dg + n_gd + n_dd]
    source = _spread(group, n_g, dg_g, dg_d, f_dg)
    sink = _spread(group, n_g, gd_g, gd_d, f_gd)
    empty = np.zeros((k, k), dtype=np.int64)
    np.add.at(empty, (dd_t, dd_h), f_dd)
    starts = np.zeros(k, dtype=np.int64)
    ends = np.zeros(k, dtype=np.int64)
    if hub_capacity is not None:
        off = n_dg + n_gd + n_dd + 1
        starts = flows[off : off + k].astype(np.int64)
        ends = flows[off + k : off + 2 * k].astype(np.int64)
    real = float(
        inst.t_dg[source, np.arange(m)].sum()
        + inst.t_gd[np.arange(m), sink].sum()
        + (empty * np.where(empty > 0, dist, 0.0)).sum()
    )
    logger.debug(
        "min-cost %s: cost %.6g (integer %d at scale %g)",
        "circulation" if hub_capacity is None else "hub relaxation",
        real,
        optimal_cost,
        scale,
    )
    for x in (source, sink, empty, starts, ends):
        x.setflags(write=False)
    return Circulation(
        source=source,
        sink=sink,
        empty=empty,
        starts=starts,
        ends=ends,
        cost=real,
        integer_cost=optimal_cost,
        scale=scale,
    )


_OPTIMAL = min_cost_flow.SimpleMinCostFlow.OPTIMAL
#: Candidate arcs per package and direction in the first priced solve; doubled until
#: the pricing proves the restricted optimum optimal for all arcs.
_CANDIDATES = 4
#: Below this many package arcs the whole problem is solved at once.
_PRICE_MIN_ARCS = 20_000
#: Above this many depots the pricing (a Floyd-Warshall over the depots) is skipped.
_PRICE_MAX_DEPOTS = 400
_BIG = np.int64(2**61)  # "no residual arc" in the depot graph; path costs stay far below


@dataclass(frozen=True)
class _Arcs:
    """The arcs of :func:`min_cost_circulation`, in its order: ``n_dg`` depot → package
    entry arcs, ``n_gd`` package exit → depot arcs, ``n_dd`` depot → depot arcs, then
    any hub arcs (``s_in -> s_out``, ``s_out -> d`` and ``d -> s_in`` for every d)."""

    k: int
    n_g: int
    tail: np.ndarray
    head: np.ndarray
    cap: np.ndarray
    cost: np.ndarray
    n_dg: int
    n_gd: int
    n_dd: int

    @property
    def hub(self) -> bool:
        return self.tail.size > self.n_dg + self.n_gd + self.n_dd


def _solve(arcs: _Arcs, keep: np.ndarray | None, supplies: np.ndarray) -> tuple[np.ndarray, int]:
    """OR-Tools on the arcs ``keep`` selects (all for ``None``); flows on every arc."""
    sel = slice(None) if keep is None else keep
    smcf = min_cost_flow.SimpleMinCostFlow()
    smcf.add_arcs_with_capacity_and_unit_cost(
        arcs.tail[sel], arcs.head[sel], arcs.cap[sel], arcs.cost[sel]
    )
    smcf.set_nodes_supplies(np.arange(supplies.size, dtype=np.int32), supplies)
    status = smcf.solve()
    flows = np.zeros(arcs.tail.size, dtype=np.int64)
    if status == _OPTIMAL:
        n = smcf.num_arcs()
        flows[sel] = np.asarray(smcf.flows(np.arange(n, dtype=np.int32)), dtype=np.int64)
    return flows, int(status)


def _solve_priced(
    arcs: _Arcs, supplies: np.ndarray, ranks: Callable[[], tuple[np.ndarray, np.ndarray]]
) -> tuple[np.ndarray, int]:
    """An optimal flow of all the arcs, solving on a few candidate arcs per package.

    Each package group keeps only its ``L`` cheapest entry and exit arcs (every depot
    and hub arc stays); the restricted optimum is then *priced*: it is optimal for the
    whole problem exactly when the residual network of all the arcs has no cycle of
    negative cost (:func:`_has_negative_cycle`). If it has one, ``L`` doubles, up to
    the whole problem, which is also solved directly when it is small, when there are
    too many depots to price, and when a restricted problem has no solution.
    ``ranks()`` gives each entry and exit arc's rank by time among its package's.
    The optimum's cost is that of the whole problem; where several flows reach it the
    one returned may differ from what the whole problem's solve would return.
    """
    k = arcs.k
    if arcs.n_dg + arcs.n_gd < _PRICE_MIN_ARCS or k > _PRICE_MAX_DEPOTS:
        return _solve(arcs, None, supplies)
    rank_dg, rank_gd = ranks()  # of each entry / exit arc among its package's
    rest = np.ones(arcs.tail.size - arcs.n_dg - arcs.n_gd, dtype=bool)
    size = _CANDIDATES
    while size < k:
        keep = np.concatenate([rank_dg < size, rank_gd < size, rest])
        flows, status = _solve(arcs, keep, supplies)
        if status == _OPTIMAL and not _has_negative_cycle(arcs, flows):
            logger.debug("min-cost flow: %d candidate arcs per package priced optimal", size)
            return flows, status
        size *= 2
    return _solve(arcs, None, supplies)


def _ranks(times: np.ndarray, axis: int) -> np.ndarray:
    """Each entry's rank along ``axis`` by time (ties by position, ``inf`` last)."""
    order = np.argsort(times, axis=axis, kind="stable")
    rank = np.empty(times.shape, dtype=np.int64)
    positions = np.arange(times.shape[axis])
    np.put_along_axis(
        rank,
        order,
        np.expand_dims(positions, 1 - axis).repeat(times.shape[1 - axis], 1 - axis),
        axis,
    )
    return rank


def _has_negative_cycle(arcs: _Arcs, flows: np.ndarray) -> bool:
    """Whether the residual network of ``flows`` over all the arcs has a negative cycle.

    Every residual cycle passes through depots: a package's entry node is reached
    from depots only and left, backwards, only to the depots that enter it, its exit
    node likewise. So each pass through a package becomes one arc between depots, and
    the residual network shrinks to the depots (and the hub's two nodes) with, for
    each ordered pair, its cheapest such arc: ``d -> d'`` costs ``w[d, g] - w[d', g]``
    when ``d'`` enters ``g`` and ``d -> g`` has room, and ``w[g, d'] - w[g, d]`` when
    ``g`` returns to ``d`` and ``g -> d'`` has room. A Floyd-Warshall over those
    (integer costs, exact) finds a negative cycle if and only if one exists.
    """
    k, n_g = arcs.k, arcs.n_g
    nh = k + (2 if arcs.hub else 0)
    w = np.full((nh, nh), _BIG, dtype=np.int64)
    big = np.int64(_BIG)
    dg = slice(0, arcs.n_dg)
    gd = slice(arcs.n_dg, arcs.n_dg + arcs.n_gd)
    # a pass through a package entry d -> g -> d' (d' enters g), or through a package
    # exit d' -> g -> d (g returns to d'): the same table, transposed for the exits
    entry = _swaps(arcs.tail[dg], arcs.head[dg] - k, arcs.cost[dg], flows[dg], arcs.cap[dg], k, n_g)
    exit_ = _swaps(
        arcs.head[gd], arcs.tail[gd] - k - n_g, arcs.cost[gd], flows[gd], arcs.cap[gd], k, n_g
    )
    w[:k, :k] = np.minimum(np.minimum(w[:k, :k], entry), exit_.T)
    # depot and hub arcs: forward where there is room, backward where there is flow
    rest = slice(arcs.n_dg + arcs.n_gd, None)
    t, h = arcs.tail[rest], arcs.head[rest]
    t = np.where(t >= k, t - 2 * n_g, t)  # hub nodes become k and k + 1
    h = np.where(h >= k, h - 2 * n_g, h)
    c, f, u = arcs.cost[rest], flows[rest], arcs.cap[rest]
    fw = f < u
    np.minimum.at(w, (t[fw], h[fw]), c[fw])
    bw = f > 0
    np.minimum.at(w, (h[bw], t[bw]), -c[bw])
    # Floyd-Warshall; a negative diagonal is a negative cycle
    np.fill_diagonal(w, np.minimum(np.diagonal(w), 0))
    limit = np.int64(2**60)
    for via in range(nh):
        w = np.minimum(w, w[:, via : via + 1] + w[via : via + 1, :])
        w[w >= limit] = big
        if (np.diagonal(w) < 0).any():
            return True
    return False


def _swaps(
    depot: np.ndarray,
    group: np.ndarray,
    cost: np.ndarray,
    flow: np.ndarray,
    cap: np.ndarray,
    k: int,
    n_g: int,
) -> np.ndarray:
    """``s[a, b]``: the least ``cost(a, g) - cost(b, g)`` over the package groups ``g``
    that depot ``b`` serves (flow > 0) while the arc between ``a`` and ``g`` has room;
    ``_BIG`` where there is none. The arcs are given as ``(depot, group)`` pairs."""
    big = _BIG
    c = np.full((k, n_g), big, dtype=np.int64)
    room = flow < cap
    c[depot[room], group[room]] = cost[room]
    s = np.full((k, k), big, dtype=np.int64)
    used = flow > 0
    for b in np.unique(depot[used]).tolist():
        sel = used & (depot == b)
        sub = c[:, group[sel]]
        s[:, b] = np.where(sub < big, sub - cost[sel], big).min(axis=1)
    return s


def _same_times(t_dg: np.ndarray, t_gd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Packages with identical times to and from every depot, as groups.

    Returns ``(group, first, count)``: the group of each package, each group's first
    package and its size; groups are numbered in the order of their first package, so
    that without repeated times every package is its own group, in order.
    """
    m = t_dg.shape[1]
    if m == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64)
    group, first = row_groups(np.concatenate([t_dg.T, t_gd], axis=1))
    if first.size == m:
        return np.arange(m, dtype=np.int64), np.arange(m, dtype=np.int64), np.ones(m, np.int64)
    return group, first, np.bincount(group, minlength=first.size)


def row_groups(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows with the same bytes, as groups numbered in the order of their first row.

    Returns ``(group, first)``: the group of each row and each group's first row. A
    hash of each row's bytes (linear time; ``numpy.unique(axis=0)`` sorts the rows and
    took seconds at 100,000 rows of 100 numbers).
    """
    data = np.ascontiguousarray(rows)
    seen: dict[bytes, int] = {}
    group = np.fromiter(
        (seen.setdefault(r.tobytes(), len(seen)) for r in data), dtype=np.int64, count=len(data)
    )
    first = np.full(len(seen), len(data), dtype=np.int64)
    np.minimum.at(first, group, np.arange(len(data), dtype=np.int64))
    return group, first


def _spread(
    group: np.ndarray, n_g: int, arc_g: np.ndarray, arc_d: np.ndarray, flow: np.ndarray
) -> np.ndarray:
    """Each package's depot from the flow on its group's arcs: the group's packages in
    index order take the depots in arc order, one per unit of flow."""
    m = group.size
    out = np.full(m, -1, dtype=np.int64)
    used = flow > 0
    g, d, f = arc_g[used], arc_d[used], flow[used].astype(np.int64)
    order = np.argsort(g, kind="stable")  # per group, in arc order
    depots = np.repeat(d[order], f[order])
    pkgs = np.argsort(group, kind="stable")  # per group, in index order
    given = np.bincount(g, weights=f, minlength=n_g).astype(np.int64)
    if np.array_equal(given, np.bincount(group, minlength=n_g)):
        out[pkgs] = depots
    return out
