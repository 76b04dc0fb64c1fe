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
flight)`` with Pareto dominance on (time, flight), exactly as
:func:`uavhitch.planning.search.earliest_arrivals` but without the packages. It yields,
per interchange, the Pareto set of ride arrivals; the last hop to every package is then
one numpy operation over (labels × packages): ``min_l t_l + fly(u_l, g)`` subject to
``f_l + fly(u_l, g) <= budget``. Packages to depots use the same search on the
reversed graph. The numbers equal those of the former per-depot searches over the
whole point set (``tests/planning/test_planning_estimate.py`` checks it to 1e-9 on
random instances); the work is ``K`` label searches over interchanges plus
``O(K · labels · M)`` array operations, instead of ``3K`` searches over every package.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Sequence

import numpy as np

from uavhitch.errors import InvalidInputError
from uavhitch.passage import PassageTimes
from uavhitch.planning.search import SearchCounters, budget_limit, earliest_arrivals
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
    hop = _HopIndex(space, _limit(max(legs))) if m else None
    for d in range(k):
        # repositions (T̄, the same for every leg budget): few targets, the A* search
        others = [e for e in range(k) if e != d]
        if others:
            for e, t in earliest_arrivals(
                space, d, others, 0.0, whole, max_rides=max_rides, counters=counters
            ).items():
                dd[:, d, e] = t
        if hop is None:
            continue
        limits = [_limit(b) for b in legs]
        fwd = _label_search(space, d, limits, max_rides, False, hop, counters)
        back = _label_search(space, d, limits, max_rides, True, hop, counters)
        for j in range(len(legs)):
            dg[j, d, :] = fwd[j]
            gd[j, :, d] = back[j]
        if progress is not None:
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


def _limit(budget: float) -> float:
    return budget_limit(budget)


def _label_search(
    space: SearchSpace,
    start: int,
    limits: Sequence[float],
    max_rides: int | None,
    reverse: bool,
    hop: _HopIndex,
    counters: SearchCounters | None,
) -> list[np.ndarray]:
    """Earliest arrival at every package from point ``start``, one array per flight limit.

    A label search over interchanges only (module docstring) with the labels, moves
    and dominance rules of :func:`uavhitch.planning.search.earliest_arrivals` (one
    state per ride count and interchange, whatever the way of arrival; a flight leaves
    only from the start or a ride arrival), minus the package nodes: each ride arrival
    that leaves the queue undominated makes its last hop to the packages in range at
    once (:meth:`_HopIndex.hop`). Labels leave the queue in time order, so the search
    stops, exactly, once every package that the static flight bound does not rule out
    has an arrival no later than the label's time. ``reverse``: the reversed graph
    (packages to ``start``), as ``earliest_arrivals(..., reverse=True)``.
    """
    n_i = space.n_interchanges
    limit = max(limits)
    direct = 0.0 + space.fly_points(start, np.arange(space.n_depots, space.n_points))
    best = [np.where(direct <= lim, direct, math.inf) for lim in limits]
    track = max_rides is not None
    if n_i == 0 or space.ride_to.size == 0 or max_rides == 0:
        if counters is not None:
            counters.searches += 1
        return best
    hfl = hop.hfl_rev if reverse else hop.hfl
    row0 = space.fly_pi[start]
    # packages the static flight bound leaves reachable: the search waits for them
    lbf = space.lb_flight_ii.T if reverse else space.lb_flight_ii
    reach_at = (row0[:, None] + lbf).min(axis=0)  # least flight to ride from each u
    wanted = [np.isfinite(b) for b in best]
    for lim, want in zip(limits, wanted, strict=True):
        for u in np.flatnonzero(reach_at <= lim).tolist():
            q, _x = hop.in_range(u, lim - reach_at[u])
            want[q] = True
    n_r = 1 if max_rides is None else max_rides + 1
    minf = np.full((n_r, n_i), math.inf)  # least flight popped per state
    qt = np.full((n_r, n_i), math.inf)  # fastest label queued per state ...
    qf = np.full((n_r, n_i), math.inf)  # ... and its flight
    lt = np.full((n_r, n_i), math.inf)  # leanest label queued per state: its time ...
    lf = np.full((n_r, n_i), math.inf)  # ... and its flight
    lab_f: list[float] = []
    lab_r: list[int] = []
    lab_u: list[int] = []
    lab_ride: list[bool] = []
    heap: list[tuple[float, int]] = []
    push = heapq.heappush
    pushed = expanded = 0
    fly_ii = space.fly_ii

    def push_many(
        r: int, nodes: np.ndarray | None, ts: np.ndarray, fs: np.ndarray, ride: bool
    ) -> None:
        """Queue the labels that no popped or queued label dominates (``nodes`` None:
        one label per interchange, ``ts``/``fs`` full rows)."""
        nonlocal pushed
        if nodes is None:
            best_f = minf[: r + 1].min(axis=0) if r else minf[0]
            ok = (fs + hfl <= limit) & (fs < best_f)
            ok &= ~((qt[r] <= ts) & (qf[r] <= fs))
            ok &= ~((lt[r] <= ts) & (lf[r] <= fs))
            nd = np.flatnonzero(ok)
            if nd.size == 0:
                return
            tt, ff = ts[nd], fs[nd]
        else:
            best_f = minf[: r + 1, nodes].min(axis=0) if r else minf[0, nodes]
            ok = (fs + hfl[nodes] <= limit) & (fs < best_f)
            ok &= ~((qt[r, nodes] <= ts) & (qf[r, nodes] <= fs))
            ok &= ~((lt[r, nodes] <= ts) & (lf[r, nodes] <= fs))
            idx = np.flatnonzero(ok)
            if idx.size == 0:
                return
            nd, tt, ff = nodes[idx], ts[idx], fs[idx]
        qr, lr = qt[r], lf[r]
        faster = tt < qr[nd]
        qt[r, nd[faster]] = tt[faster]
        qf[r, nd[faster]] = ff[faster]
        leaner = ff < lr[nd]
        lt[r, nd[leaner]] = tt[leaner]
        lf[r, nd[leaner]] = ff[leaner]
        base = len(lab_f)
        n = nd.size
        lab_f.extend(ff.tolist())
        lab_r.extend([r] * n)
        lab_u.extend(nd.tolist())
        lab_ride.extend([ride] * n)
        for j, tj in enumerate(tt.tolist()):
            push(heap, (tj, base + j))
        pushed += n

    if n_i and (not track or max_rides > 0):  # type: ignore[operator]
        push_many(0, None, 0.0 + row0, 0.0 + row0, False)
    hop_f = np.full(n_i, math.inf)  # least flight of a ride arrival popped at u
    horizon = math.inf  # every wanted package has an arrival <= horizon (may be stale)
    pops = 0
    while heap:
        t, lab = heapq.heappop(heap)
        if t >= horizon:  # best only decreases: a stale horizon is still an upper bound
            break
        pops += 1
        if pops % 128 == 0:
            horizon = max(
                (float(b[w].max()) if w.any() else -math.inf)
                for b, w in zip(best, wanted, strict=True)
            )
            if t >= horizon:
                break
        f, r, u = lab_f[lab], lab_r[lab], lab_u[lab]
        if f >= (minf[: r + 1, u].min() if r else minf[0, u]):
            continue
        minf[r, u] = f
        expanded += 1
        ride_arrival = lab_ride[lab]
        if ride_arrival and f < hop_f[u]:
            # only packages beyond the reach of the earlier (faster) ride arrivals at u
            # can gain: within it those arrive no later
            for lim, b in zip(limits, best, strict=True):
                if f <= lim:
                    q, x = hop.in_range(u, lim - f, lim - hop_f[u])
                    arr = t + x
                    ok = f + x <= lim
                    qq = q[ok]
                    b[qq] = np.minimum(b[qq], arr[ok])
            hop_f[u] = f
        may_ride = not track or r < max_rides  # type: ignore[operator]
        if not may_ride:
            continue
        nr = r + 1 if track else 0
        if reverse:
            sl = space.rides_into(u)
            if sl.stop > sl.start:
                dest = space.rev_to[sl]
                push_many(nr, dest, t + space.rev_cost[sl], np.full(dest.size, f), True)
        else:
            sl = space.rides_from(u)
            if sl.stop > sl.start:
                dest = space.ride_to[sl]
                ts = t + space.ride_wait[sl] + space.ride_dt[sl]
                push_many(nr, dest, ts, np.full(dest.size, f), True)
        if ride_arrival:
            row = fly_ii[u]
            ts, fs = t + row, f + row
            ts[u] = fs[u] = math.inf  # not to itself
            push_many(r, None, ts, fs, False)
    if counters is not None:
        counters.searches += 1
        counters.labels_pushed += pushed
        counters.labels_expanded += expanded
    return best


class _HopIndex:
    """Packages near each interchange, for the last hop of every label search.

    For each interchange ``u``: the packages whose flight from ``u`` fits ``limit``
    (a :class:`scipy.spatial.cKDTree` ball query, then the exact flight times of the
    space), sorted by flight time; ``hfl[u]`` (``hfl_rev[u]``) the least flight from
    ``u`` to any package with rides free in the graph (the reversed graph): the pruning
    bound of the label searches. Arrays sized
    interchanges × packages within range: never packages × packages.
    """

    def __init__(self, space: SearchSpace, limit: float) -> None:
        from scipy.spatial import cKDTree

        self.space = space
        k, m, n_i = space.n_depots, space.n_packages, space.n_interchanges
        self.start = np.zeros(n_i + 1, dtype=np.int64)
        self.pkg = np.zeros(0, dtype=np.int64)
        self.fly = np.zeros(0)
        self.hfl = np.full(n_i, math.inf)
        self.hfl_rev = np.full(n_i, math.inf)
        if n_i == 0 or m == 0:
            return
        v = space.uav_speed
        tree = cKDTree(space.package_xy)
        radius = limit * v * (1.0 + 1e-9) + 1e-6
        near = tree.query_ball_point(space.interchange_xy, r=radius)
        pkgs, flys, counts = [], [], np.zeros(n_i, dtype=np.int64)
        for u, lst in enumerate(near):
            idx = np.asarray(sorted(lst), dtype=np.int64)
            fl = space.fly_pi[k + idx, u] if idx.size else np.zeros(0)
            keep = fl <= limit
            idx, fl = idx[keep], fl[keep]
            order = np.argsort(fl, kind="stable")
            pkgs.append(idx[order])
            flys.append(fl[order])
            counts[u] = idx.size
        self.start[1:] = np.cumsum(counts)
        self.pkg = np.concatenate(pkgs)
        self.fly = np.concatenate(flys)
        # least flight from each interchange to any package: its nearest package
        nearest, _ = tree.query(space.interchange_xy)
        near_fly = np.asarray(nearest, dtype=float) / v
        self.hfl = (space.lb_flight_ii + near_fly[None, :]).min(axis=1)
        self.hfl_rev = (space.lb_flight_ii.T + near_fly[None, :]).min(axis=1)

    def in_range(
        self, u: int, reach: float, beyond: float = -math.inf
    ) -> tuple[np.ndarray, np.ndarray]:
        """Packages at flight in ``(beyond, reach]`` from interchange ``u``, with their
        flights (one more on each side, for rounding at the edges: callers test the
        budget exactly)."""
        lo, hi = int(self.start[u]), int(self.start[u + 1])
        fly = self.fly[lo:hi]
        cut = min(int(np.searchsorted(fly, reach, side="right")) + 1, hi - lo)
        first = 0 if beyond == -math.inf else int(np.searchsorted(fly, beyond, side="left"))
        first = max(first - 1, 0)
        return self.pkg[lo + first : lo + cut], fly[first:cut]
