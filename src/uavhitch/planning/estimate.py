"""Layer 1's predicted passage times (Section IV: the weights w_uv of G_A).

The estimate is the shortest multimodal time (flights and rides, each ride costing W_i
plus the vehicle time) from each depot to each package, from each package to each
depot and between depots (repositions), within the flight budget and ignoring
occupancy. :func:`passage_times` returns it in blocks (:class:`PassageTimes`: depots ×
depots, depots × packages, packages × depots), never as a packages × packages array;
:func:`estimate_passage_times` gives the same numbers as one dense ``(K+M, K+M)``
matrix for small instances (package-to-package entries ``inf``, diagonal 0).

How it is computed (exact). A way from a depot to a package is either the straight
flight or flights and rides through interchanges ending with one flight from the
interchange where the last ride ends (flying on from a point reached by flight is never
better than flying straight there: triangle inequality). So per depot one label search
runs over the small graph of interchanges and routes only: labels ``(rides, node, time,
flight)`` with Pareto dominance on (time, flight), the moves of
:func:`uavhitch.planning.search.earliest_arrivals` but without the packages, run in
rounds of rides with every label of a round handled by one array operation. It yields,
per interchange, the Pareto set of ride arrivals; the last hop to every package is then
one numpy operation over (labels × packages in range): ``min_l t_l + fly(u_l, g)``
subject to ``f_l + fly(u_l, g) <= budget``. Packages to depots use the same search on
the reversed graph, depots to depots (with the whole battery) the same search with the
depots as targets. Parcels at one address share their numbers: the searches run over
distinct package positions. The numbers equal those of the former per-depot searches
over the whole point set (``tests/planning/test_planning_estimate.py`` checks it to
1e-9 on random instances and bit for bit on the bundled city); the work is ``3K``
label searches over interchanges plus ``O(K · I · addresses in range)`` array
operations, instead of ``3K`` searches over every package.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from uavhitch.errors import InvalidInputError
from uavhitch.passage import PassageTimes
from uavhitch.planning.search import SearchCounters, budget_limit
from uavhitch.planning.space import SearchSpace

__all__ = ["PassageTimes", "estimate_passage_times", "passage_times"]


def _default_leg(space: SearchSpace) -> float:
    return space.flight_budget / 2.0 if space.budget_mode == "per_leg" else space.flight_budget


def _check_leg(leg_budget: object) -> float:
    if not (
        isinstance(leg_budget, (int, float))
        and not isinstance(leg_budget, bool)
        and math.isfinite(leg_budget)
        and leg_budget > 0
    ):
        raise InvalidInputError(f"leg_budget must be a finite number > 0, got {leg_budget!r}")
    return float(leg_budget)


def passage_times(
    space: SearchSpace,
    *,
    leg_budget: float | None = None,
    max_rides: int | None = None,
    counters: SearchCounters | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> PassageTimes:
    """Layer 1's passage times in blocks (depots first, then packages).

    Parameters
    ----------
    space
        The search space.
    leg_budget
        Flight allowed for one depot↔package leg. Default: T̄/2 in ``per_leg`` mode
        (the paper's predicted passage time), T̄ in ``round_trip`` mode (a leg may use
        the whole battery there, so the estimate is a lower bound on what a round
        trip can achieve). Depot-to-depot moves always get T̄ (plan rule 7).
    max_rides
        Rides per leg (``None``: unlimited, as CABPS; 1: single hop; 0: direct).
    counters
        Accumulates search work (one search per depot and direction).
    progress
        Called as ``progress("estimate", depots done, K)`` after each depot.

    Returns
    -------
    PassageTimes
        ``inf`` where unreachable.
    """
    leg = _default_leg(space) if leg_budget is None else _check_leg(leg_budget)
    return passage_times_for(
        space, [leg], max_rides=max_rides, counters=counters, progress=progress
    )[0]


def passage_times_for(
    space: SearchSpace,
    leg_budgets: Sequence[float],
    *,
    max_rides: int | None = None,
    counters: SearchCounters | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> list[PassageTimes]:
    """:func:`passage_times` for several leg budgets at once (one label search per depot).

    The Pareto labels of a search with budget ``B`` restricted to flight ``<= b`` are
    exactly those of the search with budget ``b <= B``, so the largest budget serves
    every smaller one. ``progress("estimate", depots done, K)`` is called per depot.
    """
    legs = [_check_leg(b) for b in leg_budgets]
    if not legs:
        raise InvalidInputError("at least one leg budget is needed")
    if max_rides is not None and (
        isinstance(max_rides, bool) or not isinstance(max_rides, int) or max_rides < 0
    ):
        raise InvalidInputError(f"max_rides must be None or an integer >= 0, got {max_rides!r}")
    k, m = space.n_depots, space.n_packages
    whole = space.flight_budget
    dd = np.full((len(legs), k, k), math.inf)
    dg = np.full((len(legs), k, m), math.inf)
    gd = np.full((len(legs), m, k), math.inf)
    limits = [_limit(b) for b in legs]
    targets = None
    if m:
        # one target per distinct package position (many parcels may share an address)
        _, rep, inverse = np.unique(
            space.package_xy, axis=0, return_index=True, return_inverse=True
        )
        inverse = inverse.reshape(-1)
        targets = _Targets(space, k + rep, max(limits))
    depots = _Targets(space, np.arange(k), _limit(whole)) if k > 1 else None
    for lo in range(0, k, _BLOCK):
        block = np.arange(lo, min(k, lo + _BLOCK))
        # repositions (T̄, the same for every leg budget)
        if depots is not None:
            (to,) = _label_search(space, block, [_limit(whole)], max_rides, False, depots, counters)
            to[np.arange(block.size), block] = math.inf  # the diagonal is read as 0
            dd[:, block, :] = to
        if targets is None:
            continue
        fwd = _label_search(space, block, limits, max_rides, False, targets, counters)
        back = _label_search(space, block, limits, max_rides, True, targets, counters)
        for j in range(len(legs)):
            dg[j, block, :] = fwd[j][:, inverse]
            gd[j][:, block] = back[j][:, inverse].T
        if progress is not None:  # per depot, as the searches of the block end together
            for d in block.tolist():
                progress("estimate", d + 1, k)
    return [PassageTimes(dd[j], dg[j], gd[j]) for j in range(len(legs))]


def estimate_passage_times(
    space: SearchSpace,
    *,
    leg_budget: float | None = None,
    max_rides: int | None = None,
    counters: SearchCounters | None = None,
) -> np.ndarray:
    """The ``(K+M, K+M)`` predicted passage-time matrix (s), depots first.

    The dense form of :func:`passage_times` (same parameters) for small instances:
    package-to-package entries are ``inf`` (Layer 1 never uses them), the diagonal 0.
    The planning pipeline uses the blocks; this matrix needs ``8 (K+M)^2`` bytes.

    Returns
    -------
    numpy.ndarray
        ``times[u, v]``: ``inf`` where unreachable.
    """
    return passage_times(
        space, leg_budget=leg_budget, max_rides=max_rides, counters=counters
    ).dense()


#: Depots searched at once (one label search over all their labels: the numpy calls
#: are shared, the arrays stay small).
_BLOCK = 16
#: Candidate flight labels built at once (memory: a few arrays of this many numbers).
_FLIGHT_CHUNK = 1 << 20


def _limit(budget: float) -> float:
    return budget_limit(budget)


class _Targets:
    """Target points of the label searches and, per interchange, those within range.

    ``points``: the space's point indices of the targets (for packages one per distinct
    position: parcels at one address share every number, so the searches run over
    addresses and :func:`passage_times_for` copies the result to each parcel). For each
    interchange ``u``: the targets whose flight from ``u`` fits ``limit`` (a
    :class:`scipy.spatial.cKDTree` ball query, then the exact flight times of the
    space), sorted by flight time, in ``pkg``/``fly`` from ``start[u]``; ``hfl[u]``
    (``hfl_rev[u]``) the least flight from ``u`` to any target with rides free in the
    graph (the reversed graph): the pruning bound of the searches. Arrays sized
    interchanges × targets within range: never packages × packages.
    """

    def __init__(self, space: SearchSpace, points: np.ndarray, limit: float) -> None:
        from scipy.spatial import cKDTree

        self.points = np.asarray(points, dtype=np.int64)
        n_i, n_t = space.n_interchanges, self.points.size
        self.start = np.zeros(n_i + 1, dtype=np.int64)
        self.pkg = np.zeros(0, dtype=np.int64)
        self.fly = np.zeros(0)
        self.hfl = np.full(n_i, math.inf)
        self.hfl_rev = np.full(n_i, math.inf)
        if n_i == 0 or n_t == 0:
            return
        v = space.uav_speed
        xy = space.points_xy[self.points]
        tree = cKDTree(xy)
        radius = limit * v * (1.0 + 1e-9) + 1e-6
        near = tree.query_ball_point(space.interchange_xy, r=radius)
        pkgs, flys, counts = [], [], np.zeros(n_i, dtype=np.int64)
        for u, lst in enumerate(near):
            idx = np.asarray(sorted(lst), dtype=np.int64)
            fl = space.fly_pi[self.points[idx], u] if idx.size else np.zeros(0)
            keep = fl <= limit
            idx, fl = idx[keep], fl[keep]
            order = np.argsort(fl, kind="stable")
            pkgs.append(idx[order])
            flys.append(fl[order])
            counts[u] = idx.size
        self.start[1:] = np.cumsum(counts)
        self.pkg = np.concatenate(pkgs)
        self.fly = np.concatenate(flys)
        # least flight from each interchange to any target: its nearest target
        nearest, _ = tree.query(space.interchange_xy)
        near_fly = np.asarray(nearest, dtype=float) / v
        self.hfl = (space.lb_flight_ii + near_fly[None, :]).min(axis=1)
        self.hfl_rev = (space.lb_flight_ii.T + near_fly[None, :]).min(axis=1)


def _ranges(first: np.ndarray, length: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``concatenate([arange(a, a + n) for a, n in zip(first, length)])`` and, per
    element, the index of its range (vectorised)."""
    total = int(length.sum())
    owner = np.repeat(np.arange(length.size), length)
    ends = np.cumsum(length)
    offs = np.arange(total) - np.repeat(ends - length, length)
    return first[owner] + offs, owner


def _group_min_before(node: np.ndarray, key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Integer ranks of ``key`` and, for labels sorted by ``node`` (groups contiguous,
    ascending), the least rank among the labels before each one in its group (``n``,
    more than any rank, where there is none). Exact: integer arithmetic on the ranks."""
    n = key.size
    rank = np.unique(key, return_inverse=True)[1].astype(np.int64).reshape(-1)
    if n == 0:
        return rank, rank
    # bases that fall from group to group: a running minimum never leaves its group
    base = (int(node[-1]) + 1 - node.astype(np.int64)) * (n + 1)
    run = np.minimum.accumulate(base + rank) - base
    before = np.empty(n, dtype=np.int64)
    before[0] = n
    before[1:] = run[:-1]
    before[1:][node[1:] != node[:-1]] = n
    return before, rank


class _Front:
    """The labels a search keeps, as arrays (node, time, flight), for dominance tests.

    Per interchange also the fastest kept label (``qt``, ``qf``) and the leanest one
    (``lt``, ``lf``): most dominated labels fail against one of these two, elementwise,
    before the exact test against every kept label at their node.
    """

    def __init__(self, n_i: int) -> None:
        self.node = np.zeros(0, dtype=np.int64)
        self.t = np.zeros(0)
        self.f = np.zeros(0)
        self.qt = np.full(n_i, math.inf)
        self.qf = np.full(n_i, math.inf)
        self.lt = np.full(n_i, math.inf)
        self.lf = np.full(n_i, math.inf)

    def admit(
        self, node: np.ndarray, t: np.ndarray, f: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The labels of ``(node, t, f)`` that no kept label and no other new label
        dominates (no later time and no more flight; of equal ones the kept, then the
        first, wins); they join the kept labels."""
        ok = ~((self.qt[node] <= t) & (self.qf[node] <= f))
        ok &= ~((self.lt[node] <= t) & (self.lf[node] <= f))
        if not ok.all():
            node, t, f = node[ok], t[ok], f[ok]
        if node.size == 0:
            return node, t, f
        # only the kept labels at these nodes can dominate
        if self.node.size:
            mark = np.zeros(self.qt.size, dtype=bool)
            mark[node] = True
            at = mark[self.node]
            on, ot, of = self.node[at], self.t[at], self.f[at]
        else:
            on, ot, of = self.node, self.t, self.f
        allnode = np.concatenate([on, node])
        allt = np.concatenate([ot, t])
        allf = np.concatenate([of, f])
        new = np.concatenate([np.zeros(on.size, bool), np.ones(node.size, bool)])
        order = np.lexsort((new, allf, allt, allnode))  # kept before new on ties
        before, rank = _group_min_before(allnode[order], allf[order])
        keep = new[order] & (rank < before)
        sel = order[keep] - on.size
        sel.sort()
        nn, nt, nf = node[sel], t[sel], f[sel]
        self.node = np.concatenate([self.node, nn])
        self.t = np.concatenate([self.t, nt])
        self.f = np.concatenate([self.f, nf])
        # fastest / leanest per node (several new labels at one node: the first such)
        o = np.lexsort((nf, nt))
        u, i = np.unique(nn[o], return_index=True)
        j = o[i]
        better = nt[j] < self.qt[u]
        self.qt[u[better]], self.qf[u[better]] = nt[j[better]], nf[j[better]]
        o = np.lexsort((nt, nf))
        u, i = np.unique(nn[o], return_index=True)
        j = o[i]
        better = nf[j] < self.lf[u]
        self.lt[u[better]], self.lf[u[better]] = nt[j[better]], nf[j[better]]
        return nn, nt, nf


def _label_search(
    space: SearchSpace,
    starts: np.ndarray,
    limits: Sequence[float],
    max_rides: int | None,
    reverse: bool,
    tg: _Targets,
    counters: SearchCounters | None,
) -> list[np.ndarray]:
    """Earliest arrival at every target of ``tg`` from each point of ``starts``: one
    ``(len(starts), targets)`` array per flight limit.

    A label search over interchanges only (module docstring) with the labels, moves
    and dominance of :func:`uavhitch.planning.search.earliest_arrivals` (a state per
    ride count and interchange whatever the way of arrival, a label dominated by one
    with no later time, no more flight and no more rides; a flight leaves only from
    the start or a ride arrival), minus the targets, and run in rounds, all labels of a
    round at once (of every start: a label's node is ``start * I + interchange``):
    round ``r`` takes every ride from the labels of round ``r - 1`` (ride arrivals
    after ``r`` rides), then every flight from those ride arrivals to the other
    interchanges. Labels are pruned by the static least flight to any target (``hfl``)
    and by dominance against every label kept so far; the search ends when a round
    keeps none. Then each undominated ride arrival makes its last hop to the targets in
    range (:func:`_hop`). The minimum over the ways found is the minimum over all ways
    (what is pruned is dominated), so the numbers are those of the former per-depot
    searches over every point. ``reverse``: the reversed graph (targets to the start),
    as ``earliest_arrivals(..., reverse=True)``.
    """
    n_i = space.n_interchanges
    n_s = int(starts.size)
    limit = max(limits)
    direct = np.stack([0.0 + space.fly_points(int(s), tg.points) for s in starts.tolist()])
    best = [np.where(direct <= lim, direct, math.inf) for lim in limits]
    if n_i == 0 or space.ride_to.size == 0 or max_rides == 0 or tg.points.size == 0:
        if counters is not None:
            counters.searches += n_s
        return best
    hfl = tg.hfl_rev if reverse else tg.hfl
    fly_ii = space.fly_ii
    if reverse:
        e_start, e_to = space.rev_start, space.rev_to
        e_cost = space.rev_cost
    else:
        e_start, e_to = space.ride_start, space.ride_to
        e_cost = None
    # a label reached by flight can only ride on: none where no ride leaves
    hfl_fly = np.where(e_start[1:] > e_start[:-1], hfl, math.inf)
    front = _Front(n_s * n_i)
    f0 = 0.0 + space.fly_pi[starts]
    si, ui = np.nonzero(f0 + hfl_fly[None, :] <= limit)
    ln, lt, lf = front.admit(si * n_i + ui, f0[si, ui], f0[si, ui])
    pushed = int(ln.size)
    hop_n: list[np.ndarray] = []
    hop_t: list[np.ndarray] = []
    hop_f: list[np.ndarray] = []
    rides = 0
    while ln.size and (max_rides is None or rides < max_rides):
        rides += 1
        # every ride from every label of the last round
        src, u = np.divmod(ln, n_i)
        lo = e_start[u]
        edge, owner = _ranges(lo, e_start[u + 1] - lo)
        t_own = lt[owner]
        if e_cost is None:
            rt = t_own + space.ride_wait[edge] + space.ride_dt[edge]
        else:
            rt = t_own + e_cost[edge]
        rv, rf = e_to[edge], lf[owner]
        ok = rf + hfl[rv] <= limit
        rn, rt, rf = front.admit((src[owner] * n_i + rv)[ok], rt[ok], rf[ok])
        pushed += int(ok.sum())
        hop_n.append(rn)
        hop_t.append(rt)
        hop_f.append(rf)
        if rn.size == 0 or (max_rides is not None and rides >= max_rides):
            break
        # every flight from a new ride arrival to another interchange (in chunks of
        # about a million candidate labels: dense transit has thousands of interchanges)
        nodes, times, flights = [rn], [rt], [rf]
        step = max(1, _FLIGHT_CHUNK // n_i)
        for c in range(0, rn.size, step):
            rs, ru = np.divmod(rn[c : c + step], n_i)
            row = fly_ii[ru]
            ft = rt[c : c + step, None] + row
            ff = rf[c : c + step, None] + row
            ok = ff + hfl_fly[None, :] <= limit
            ok[np.arange(ru.size), ru] = False  # not to itself
            li, lv = np.nonzero(ok)
            fn, ft, ff = front.admit(rs[li] * n_i + lv, ft[li, lv], ff[li, lv])
            pushed += int(li.size)
            nodes.append(fn)
            times.append(ft)
            flights.append(ff)
        ln = np.concatenate(nodes)
        lt = np.concatenate(times)
        lf = np.concatenate(flights)
    if hop_n:
        hn = np.concatenate(hop_n)
        ht = np.concatenate(hop_t)
        hf = np.concatenate(hop_f)
        order = np.argsort(hn, kind="stable")
        hn, ht, hf = hn[order], ht[order], hf[order]
        cut = np.searchsorted(hn, np.arange(n_s + 1) * n_i)
        for j in range(n_s):
            a, z = int(cut[j]), int(cut[j + 1])
            if z > a:
                _hop(tg, hn[a:z] - j * n_i, ht[a:z], hf[a:z], limits, [b[j] for b in best])
    if counters is not None:
        counters.searches += n_s
        counters.labels_pushed += pushed
        counters.labels_expanded += int(front.node.size)
    return best


def _hop(
    tg: _Targets,
    node: np.ndarray,
    t: np.ndarray,
    f: np.ndarray,
    limits: Sequence[float],
    best: list[np.ndarray],
) -> None:
    """The last hop from the ride arrivals ``(node, t, f)`` to the targets in range.

    Per interchange, in time order, each ride arrival with less flight than every
    faster one serves the targets at flight in ``(lim - f_faster, lim - f]`` (one more
    on each side, for rounding at the edges; the budget is then tested exactly): the
    nearer ones the faster arrival serves no later.
    """
    for lim, b in zip(limits, best, strict=True):
        use = f <= lim
        if not use.any():
            continue
        un, ut, uf = node[use], t[use], f[use]
        order = np.lexsort((uf, ut, un))
        un, ut, uf = un[order], ut[order], uf[order]
        before, rank = _group_min_before(un, uf)
        keep = rank < before
        un, ut, uf = un[keep], ut[keep], uf[keep]
        # the flight of the previous (faster) kept arrival at the same node
        prev = np.full(un.size, math.inf)
        same = np.zeros(un.size, dtype=bool)
        same[1:] = un[1:] == un[:-1]
        prev[1:][same[1:]] = uf[:-1][same[1:]]
        lo = tg.start[un]
        cut = np.empty(un.size, dtype=np.int64)
        first = np.zeros(un.size, dtype=np.int64)
        fly = tg.fly
        bounds = np.flatnonzero(np.r_[True, ~same[1:], True]) if un.size else np.zeros(1, int)
        for g0, g1 in zip(bounds[:-1].tolist(), bounds[1:].tolist(), strict=True):
            u = int(un[g0])
            a, z = int(tg.start[u]), int(tg.start[u + 1])
            seg = fly[a:z]
            c = np.searchsorted(seg, lim - uf[g0:g1], side="right") + 1
            cut[g0:g1] = np.minimum(c, z - a)
            if g1 - g0 > 1:
                fs = np.searchsorted(seg, lim - prev[g0 + 1 : g1], side="left") - 1
                first[g0 + 1 : g1] = np.maximum(fs, 0)
        length = np.maximum(cut - first, 0)
        idx, owner = _ranges(lo + first, length)
        x = fly[idx]
        ok = uf[owner] + x <= lim
        np.minimum.at(b, tg.pkg[idx[ok]], ut[owner[ok]] + x[ok])
