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
operations, instead of ``3K`` searches over every package. With unlimited rides the
searches go a time bucket at a time (:func:`_bucket_search`); on small transit networks
(at most :data:`_DEFER_INTERCHANGES` interchanges, e.g. a city's 134) the depots of a
block are searched together and the last hop is made once at the end, one array per
interchange over (addresses in range × depots).
"""

from __future__ import annotations

import itertools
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
    # unlimited rides that all take time: whole time buckets at a time, which stops at
    # the last target's arrival (dense transit); otherwise rounds of rides
    search = _bucket_search if max_rides is None and space.min_ride > 0 else _label_search
    size = _DEFER_BLOCK if search is _bucket_search and _defers(space) else _BLOCK
    for lo in range(0, k, size):
        block = np.arange(lo, min(k, lo + size))
        # repositions (T̄, the same for every leg budget)
        if depots is not None:
            (to,) = search(space, block, [_limit(whole)], max_rides, False, depots, counters)
            to[np.arange(block.size), block] = math.inf  # the diagonal is read as 0
            dd[:, block, :] = to
        if targets is None:
            continue
        fwd = search(space, block, limits, max_rides, False, targets, counters)
        back = search(space, block, limits, max_rides, True, targets, counters)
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
#: Depots searched at once by :func:`_bucket_search` when it defers the last hop (small
#: transit: arrays of about ``_DEFER_BLOCK x`` interchanges x boarders numbers).
_DEFER_BLOCK = 64
#: (interchange, target) flights :class:`_Targets` reads at once.
_TARGET_CELLS = 1 << 20
#: Candidate flight labels built at once (memory: a few arrays of this many numbers).
_FLIGHT_CHUNK = 1 << 20


def _limit(budget: float) -> float:
    return budget_limit(budget)


class _Targets:
    """Target points of the label searches and, per interchange, those within range.

    ``points``: the space's point indices of the targets (for packages one per distinct
    position: parcels at one address share every number, so the searches run over
    addresses and :func:`passage_times_for` copies the result to each parcel). For each
    interchange ``u``: the targets whose flight from ``u`` fits ``limit`` (the flight
    times of the space, a few interchanges at a time), sorted by flight time, in
    ``pkg``/``fly`` from ``start[u]``; ``hfl[u]`` (``hfl_rev[u]``) the least flight
    from ``u`` to any target with rides free in the graph (the reversed graph): the
    pruning bound of the searches. Arrays sized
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
        self.space, self.limit = space, limit
        self._boarders: dict[tuple[str, bool], _Boarders] = {}
        self._cache: dict[tuple[str, bool], np.ndarray | None] = {}
        self._key: np.ndarray | None = None
        if n_i == 0 or n_t == 0:
            return
        v = space.uav_speed
        tree = cKDTree(space.points_xy[self.points])
        pkgs, flys, counts = [], [], np.zeros(n_i, dtype=np.int64)
        step = max(1, _TARGET_CELLS // n_t)
        for u0 in range(0, n_i, step):
            block = np.ascontiguousarray(space.fly_pi[self.points, u0 : u0 + step].T)
            for u, fl in enumerate(block, start=u0):
                idx = np.flatnonzero(fl <= limit)
                fl = fl[idx]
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
        self.hfl = space.flight_bound(near_fly)
        self.hfl_rev = space.flight_bound(near_fly, reverse=True)

    def time_bounds(self, reverse: bool) -> np.ndarray | None:
        """``(I, targets)`` static shortest times from each interchange to each target
        (``reverse``: in the reversed graph), or ``None`` where they would cost too
        much (:meth:`SearchSpace.time_bounds_to_points`). Cached."""
        key = ("lbt", reverse)
        if key not in self._cache:
            self._cache[key] = self.space.time_bounds_to_points(self.points, reverse=reverse)
        return self._cache[key]

    @property
    def offset(self) -> float:
        """More than any flight kept (``<= limit``): ``fly + u * offset`` sorts every
        interchange's list after the one before (rounding is monotone)."""
        return 2.0 * self.limit + 16.0

    def key(self) -> np.ndarray:
        """``fly + u * offset`` over the lists of all interchanges: one sorted array."""
        if self._key is None:
            owner = np.repeat(np.arange(self.start.size - 1), np.diff(self.start))
            self._key = self.fly + owner * self.offset
        return self._key

    def boarders(self, reverse: bool) -> _Boarders:
        """The interchanges where a ride leaves (arrives, ``reverse``) and the flights to
        them (:class:`_Boarders`). Cached."""
        key = ("board", reverse)
        if key not in self._boarders:
            e_start = self.space.rev_start if reverse else self.space.ride_start
            self._boarders[key] = _Boarders(self.space, np.flatnonzero(e_start[1:] > e_start[:-1]))
        return self._boarders[key]


class _Stairs:
    """Labels of one bucket as Pareto staircases per node: sorted by node, then time,
    and kept only where the flight is below that of every faster label at the node (so
    within a node the time rises and the flight falls strictly). Group ``g`` holds the
    labels ``first[g]:end[g]`` at ``node[g]``."""

    def __init__(self, nodes: np.ndarray, times: np.ndarray, flights: np.ndarray) -> None:
        if nodes.size < _FEW:  # by node, time, flight; fewer numpy calls
            order = np.lexsort((flights, times, nodes))
            nodes, times, flights = nodes[order], times[order], flights[order]
            before, rank = _group_min_before(nodes, flights)
            keep = rank < before
        else:
            # by time, then stably by node (a radix sort on small integers); labels of
            # one node at the same time may come in any order: one that another of
            # them dominates may then stay, which is harmless (it is a real label)
            order = np.argsort(times)
            small = np.int16 if int(nodes.max()) < 2**15 else np.int64
            order = order[np.argsort(nodes[order].astype(small), kind="stable")]
            nodes, times, flights = nodes[order], times[order], flights[order]
            keep = flights < _least_before(nodes, flights)
        self.nodes, self.times, self.flights = nodes[keep], times[keep], flights[keep]
        self.first, self.end = _groups(self.nodes)
        self.node = self.nodes[self.first]
        # one sorted key per order (time rising, flight falling along a group), the
        # groups kept apart by more than their spans
        n = self.nodes.size
        g = np.repeat(np.arange(self.first.size), self.end - self.first)
        self._t = (float(self.times.min()), float(self.times.max())) if n else (0.0, 0.0)
        self._f = (float(self.flights.min()), float(self.flights.max())) if n else (0.0, 0.0)
        self._ot = (self._t[1] - self._t[0]) + 4.0
        self._of = (self._f[1] - self._f[0]) + 4.0
        self._kt = self.times + g * self._ot
        self._kf = g * self._of - self.flights

    def within(
        self, group: np.ndarray, t_below: np.ndarray, f_below: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per ``(group, t_below, f_below)``, the range ``lo:hi`` of the group's labels
        with time ``< t_below`` and flight ``< f_below``, widened by :data:`_MARGIN` on
        both sides (a superset: the caller tests the labels exactly). A contiguous
        range, as the time rises and the flight falls along a group."""
        (t0, t1), (f0, f1), ot, of = self._t, self._f, self._ot, self._of
        qt = np.minimum(np.maximum(t_below + _MARGIN, t0 - 1.0), t1 + 1.0) + group * ot
        qf = group * of - np.minimum(np.maximum(f_below + _MARGIN, f0 - 1.0), f1 + 1.0)
        hi = np.searchsorted(self._kt, qt, side="right")
        lo = np.searchsorted(self._kf, qf, side="left")
        # the searches stay within the group's keys (the gaps between groups are wider
        # than the clipped queries stray): no clip to the group needed
        return lo, np.maximum(hi, lo)


def _least_of(
    n: int, at: np.ndarray, key: np.ndarray, then: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per slot ``0..n-1``, the least ``key`` of the items ``at`` it and, of the items
    with that key, the least ``then`` (``inf`` where there is none)."""
    least = np.full(n, math.inf)
    np.minimum.at(least, at, key)
    tie = key == least[at]
    second = np.full(n, math.inf)
    np.minimum.at(second, at[tie], then[tie])
    return least, second


def _undominated(t: np.ndarray, f: np.ndarray, dt: np.ndarray, df: np.ndarray) -> np.ndarray:
    """Where ``(t, f)`` is not strictly dominated by ``(dt, df)`` (no later time, no more
    flight, and less of one)."""
    return ~((dt <= t) & (df <= f) & ((dt < t) | (df < f)))


class _Boarders:
    """The interchanges where a ride leaves (``nodes``; arrives, in the reversed graph)
    and the flight from every interchange to each (``fly``, interchanges × boarders,
    ``inf`` from a boarder to itself): where a ride arrival flies on to
    (:meth:`fly_on`)."""

    def __init__(self, space: SearchSpace, nodes: np.ndarray) -> None:
        self.nodes = nodes
        self.fly = space.fly_ii[:, nodes]  # a copy
        self.fly[nodes, np.arange(nodes.size)] = math.inf

    def fly_on(
        self,
        st: _Stairs,
        limit: float,
        minf: np.ndarray,
        hfl: np.ndarray,
        need: np.ndarray,
        n_i: int | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The flights from the ride arrivals ``st`` to every boarder ``w`` that pass the
        search's tests (``flight < minf[w]``, ``flight + hfl[w] <= limit``, ``time <
        need[w]``), less some that another of these flights dominates.

        A flight adds the same ``x`` to a label's time and flight, so the flights from
        one node to ``w`` are that node's staircase shifted. One array over (nodes ×
        boarders) tests the staircases whole: the leanest label (the last) against the
        flight tests, the fastest (the first) against the time test. It also gives, per
        boarder, the leanest and the fastest flight of all (``L``, ``Q``): a flight
        that either dominates is dropped (it would fail the dominance test where it
        lands; where ``L`` or ``Q`` fails a test, so does every flight it dominates).
        Against ``Q`` a node's flights that survive are those with less flight than
        ``Q``'s, against ``L`` those earlier than ``L``: with the tests, one range of
        the staircase (:meth:`_Stairs.within`), then tested exactly with the sums
        ``time + x`` and ``flight + x`` of the other searches.

        ``n_i``: the labels of several starts at once, node ``j * n_i + u`` being
        interchange ``u`` of start ``j`` (``minf``, ``hfl`` and ``need`` then per such
        node; the starts never meet: ``L`` and ``Q`` are per start and boarder).
        """
        b = self.nodes
        n_b = b.size
        n_i = minf.size if n_i is None else n_i
        n_s = minf.size // n_i
        first, last = st.first, st.end - 1
        t_q, f_q = st.times[first], st.flights[first]  # the fastest label of each node
        t_l, f_l = st.times[last], st.flights[last]  # the leanest
        if n_s == 1:
            gj, gu = None, st.node
        else:
            gj, gu = np.divmod(st.node, n_i)
        hb = hfl[b]
        mb = minf.reshape(n_s, n_i)[:, b]  # (starts, boarders)
        nb = need.reshape(n_s, n_i)[:, b]
        cap = np.minimum(mb, limit - hb)
        lean = self.fly[gu]  # the flights (a copy), then the leanest label's after them
        np.add(lean, f_l[:, None], out=lean)
        # (node, boarder) pairs to look at
        flat = np.flatnonzero(lean < (cap if gj is None else cap[gj]) + _MARGIN)
        gi = flat // n_b
        wj = flat - gi * n_b
        x = self.fly[gu[gi], wj]
        slot = wj if gj is None else gj[gi] * n_b + wj  # (start, boarder)
        # per boarder the leanest flight L (the earliest of equals) and the fastest Q
        lean_f, lean_t = lean.ravel()[flat], t_l[gi] + x
        fast_t, fast_f = t_q[gi] + x, f_q[gi] + x
        lf, lt = _least_of(n_s * n_b, slot, lean_f, lean_t)
        qt, qf = _least_of(n_s * n_b, slot, fast_t, fast_f)
        mb, nb, cap = mb.reshape(-1), nb.reshape(-1), cap.reshape(-1)
        # a pair whose leanest flight is not below Q's, or whose fastest is not before
        # L's, is dominated whole (a margin: these only narrow what is tested exactly)
        t_cap, f_cap = np.minimum(nb, lt)[slot], np.minimum(cap, qf)[slot]
        alive = np.flatnonzero((lean_f <= f_cap + _MARGIN) & (fast_t <= t_cap + _MARGIN))
        gi, slot, x = gi[alive], slot[alive], x[alive]
        lo, hi = st.within(gi, t_cap[alive] - x, f_cap[alive] - x)
        idx, owner = _ranges(lo, hi - lo)
        w, x = slot[owner], x[owner]
        ff = st.flights[idx] + x
        ft = st.times[idx] + x
        hw = hb[w] if gj is None else hb[w % n_b]
        ok = (ff < mb[w]) & (ff + hw <= limit) & (ft < nb[w])
        ok &= _undominated(ft, ff, lt[w], lf[w]) & _undominated(ft, ff, qt[w], qf[w])
        w = w[ok]
        dest = b[w] if gj is None else (w // n_b) * n_i + b[w % n_b]
        return dest, ft[ok], ff[ok]


def _ranges(first: np.ndarray, length: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``concatenate([arange(a, a + n) for a, n in zip(first, length)])`` and, per
    element, the index of its range (vectorised)."""
    total = int(length.sum())
    owner = np.repeat(np.arange(length.size), length)
    ends = np.cumsum(length)
    offs = np.arange(total) - np.repeat(ends - length, length)
    return first[owner] + offs, owner


#: Below this many labels :class:`_Stairs` sorts with one lexsort and ranks (fewer numpy
#: calls); from it on with a radix sort and :func:`_least_before` (less work per label).
_FEW = 1024


def _groups(nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where each run of equal ``nodes`` starts and ends (``first``, ``end``)."""
    n = nodes.size
    if n == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    starts = np.empty(n, dtype=bool)
    starts[0] = True
    np.not_equal(nodes[1:], nodes[:-1], out=starts[1:])
    first = np.flatnonzero(starts)
    end = np.empty_like(first)
    end[:-1] = first[1:]
    end[-1] = n
    return first, end


def _least_before(nodes: np.ndarray, values: np.ndarray) -> np.ndarray:
    """For ``values`` in runs of equal ``nodes``, the least value before each one in its
    run (``inf`` for the first): a scan by doubling, exact (only minima of the values)."""
    n = nodes.size
    out = np.full(n, math.inf)
    if n == 0:
        return out
    first, end = _groups(nodes)
    pos = np.arange(n) - np.repeat(first, end - first)  # place in the run
    m = values.astype(float, copy=True)  # least of the run up to here, inclusive
    longest = int((end - first).max())
    shift = np.empty(n)
    s = 1
    while s < longest:
        shift[:s] = math.inf
        shift[s:] = m[:-s]
        shift[pos < s] = math.inf
        np.minimum(m, shift, out=m)
        s *= 2
    out[1:] = m[:-1]
    out[pos == 0] = math.inf
    return out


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


def _ride_on(
    st: _Stairs,
    edges: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None],
    limit: float,
    minf: np.ndarray,
    hfl: np.ndarray,
    need: np.ndarray,
    n_i: int | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every ride from the labels ``st`` (``edges``: CSR start, destination, cost and,
    forward, vehicle time) that passes the search's tests (``flight + hfl[v] <=
    limit``, ``time < need[v]``, ``flight < minf[v]`` at the destination ``v``), less
    some that another of these rides dominates.

    As :meth:`_Boarders.fly_on`, by staircases: a ride adds the same time to every
    label of a node, so per (node, edge) the leanest label decides the flight tests,
    the fastest the time test, and per destination the leanest and the fastest ride
    of all (``L``, ``Q``) drop what they dominate; what is left of a staircase is one
    range, tested exactly with the sums of :func:`_label_search`: ``(t + wait) + dt``
    forward, ``t + cost`` reversed. ``n_i``: several starts at once, as in
    :meth:`_Boarders.fly_on` (``minf``, ``hfl``, ``need`` per node ``j * n_i + u``).
    """
    e_start, e_dest, e_cost, e_dt = edges

    def arrive(t: np.ndarray, e: np.ndarray) -> np.ndarray:
        ts = t + e_cost[e]
        return ts if e_dt is None else ts + e_dt[e]

    if n_i is None or n_i == minf.size:
        src, node = None, st.node
    else:
        src, node = np.divmod(st.node, n_i)
    lo_e = e_start[node]
    edge, g = _ranges(lo_e, e_start[node + 1] - lo_e)
    dest = e_dest[edge] if src is None else src[g] * n_i + e_dest[edge]
    first, last = st.first[g], st.end[g] - 1
    t_q, f_q = arrive(st.times[first], edge), st.flights[first]  # the fastest's ride
    t_l, f_l = arrive(st.times[last], edge), st.flights[last]  # the leanest's
    cap = np.minimum(minf, limit - hfl)
    live = f_l < cap[dest] + _MARGIN
    edge, g, dest = edge[live], g[live], dest[live]
    t_q, f_q, t_l, f_l = t_q[live], f_q[live], t_l[live], f_l[live]
    n_nodes = minf.size
    lf, lt = _least_of(n_nodes, dest, f_l, t_l)
    qt, qf = _least_of(n_nodes, dest, t_q, f_q)
    cost = t_l - st.times[last[live]]  # about the ride's time (the margin covers it)
    f_cap = np.minimum(cap, qf)[dest]
    t_cap = np.minimum(need, lt)[dest] - cost
    alive = np.flatnonzero((f_l <= f_cap + _MARGIN) & (t_q <= t_cap + cost + _MARGIN))
    edge, g, dest = edge[alive], g[alive], dest[alive]
    lo, hi = st.within(g, t_cap[alive], f_cap[alive])
    idx, owner = _ranges(lo, hi - lo)
    edge, v = edge[owner], dest[owner]
    ts = arrive(st.times[idx], edge)
    fs = st.flights[idx]
    ok = (fs + hfl[v] <= limit) & (ts < need[v]) & (fs < minf[v])
    ok &= _undominated(ts, fs, lt[v], lf[v]) & _undominated(ts, fs, qt[v], qf[v])
    return v[ok], ts[ok], fs[ok]


def _bucket_search(
    space: SearchSpace,
    starts: np.ndarray,
    limits: Sequence[float],
    max_rides: int | None,
    reverse: bool,
    tg: _Targets,
    counters: SearchCounters | None,
    defer: bool | None = None,
) -> list[np.ndarray]:
    """:func:`_label_search` with unlimited rides, a whole time bucket at a time (exact).

    Every ride costs at least ``Δ = min(W + vehicle time) > 0``, so the labels of the
    time bucket ``[kΔ, (k+1)Δ)`` have no ride arrival among their descendants in that
    bucket. Per start, buckets are taken in time order; in each:

    1. the ride arrivals of the bucket that no label of an earlier bucket at their node
       with no more flight, nor one of the bucket with no later time and no more
       flight, dominates (a Pareto staircase per node, :class:`_Stairs`) make their
       last hop to the targets in range and fly to every interchange within the flight
       limit where a ride leaves (:meth:`_Boarders.fly_on`);
    2. with the flight arrivals of the bucket (those just made included) that no
       earlier label dominates, they make one staircase per node again, and
    3. every ride from it (:func:`_ride_on`) lands in a later bucket.

    The flights and the rides leave whole staircases at a time and drop on the way
    what a flight (ride) of the same bucket to the same interchange dominates (only
    dominated labels: the minima are unchanged). Labels of an earlier bucket are no
    later than those of a later one, so the test against the least flight at the
    node in earlier buckets is exact, as is the prefix minimum within a bucket sorted
    by time. Buckets after every wanted target's
    arrival cannot improve it: the search stops there (where the rounds of
    :func:`_label_search` go on until no label is left, which on dense transit is most
    of the work). What is kept contains every Pareto-optimal label, and the sums are
    the same as in :func:`_label_search`, so the numbers are too
    (``tests/planning/test_planning_estimate.py``, bit for bit).

    The starts are searched together (a label's node is ``j * I + u`` for interchange
    ``u`` of the ``j``-th start; the starts never meet), one bucket of all of them at a
    time, so the numpy calls are shared. ``defer`` (default: at most
    :data:`_DEFER_INTERCHANGES` interchanges) leaves the last hop to the end: the search
    then runs until no label is left, without the horizon and the pruning times, and
    the ride arrivals it kept hop to the targets in one array operation. On small
    transit networks (a city's 134 interchanges, thousands of targets) the labels are
    few and the wanted targets and the pruning times cost more than they save; a label
    that they would have pruned cannot lower an arrival (nor can a later one it
    dominates, which they prune too), so the numbers are the same.
    """
    if max_rides is not None or not space.min_ride > 0:
        raise InvalidInputError("the bucketed search needs unlimited rides that take time")
    if defer is None:
        defer = _defers(space)
    if defer:
        return _bucket_many(space, starts, limits, reverse, tg, counters, True)
    # with the horizon and pruning times, one start at a time (dense transit: the
    # arrays of one start's bucket are large already)
    out = [np.zeros((starts.size, tg.points.size)) for _ in limits]
    for j, s in enumerate(starts.tolist()):
        rows = _bucket_many(space, np.array([s]), limits, reverse, tg, counters, False)
        for lim_out, row in zip(out, rows, strict=True):
            lim_out[j] = row[0]
    return out


#: At most this many interchanges: :func:`_bucket_search` searches every start of a block
#: together and leaves the last hop to the end (``defer``).
_DEFER_INTERCHANGES = 256


def _defers(space: SearchSpace) -> bool:
    """Whether :func:`_bucket_search` defers the last hop on ``space`` by default."""
    return space.n_interchanges <= _DEFER_INTERCHANGES


def _bucket_many(
    space: SearchSpace,
    starts: np.ndarray,
    limits: Sequence[float],
    reverse: bool,
    tg: _Targets,
    counters: SearchCounters | None,
    defer: bool,
) -> list[np.ndarray]:
    """The starts of :func:`_bucket_search` together: one ``(starts, targets)`` array of
    arrivals per flight limit."""
    n_i = space.n_interchanges
    n_s, n_t = int(starts.size), int(tg.points.size)
    limit = max(limits)
    direct = np.zeros((n_s, n_t))
    for j, s in enumerate(starts.tolist()):
        direct[j] = 0.0 + space.fly_points(s, tg.points)
    best = [np.where(direct <= lim, direct, math.inf) for lim in limits]
    if counters is not None:
        counters.searches += n_s
    if n_i == 0 or space.ride_to.size == 0 or n_t == 0 or n_s == 0:
        return best
    n_c = n_s * n_i  # the nodes: start j's interchange u is j * n_i + u
    hfl = np.tile(tg.hfl_rev if reverse else tg.hfl, n_s)
    row0 = (0.0 + space.fly_pi[starts]).reshape(-1)
    edges: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]
    if reverse:
        edges = (space.rev_start, space.rev_to, space.rev_cost, None)
    else:
        edges = (space.ride_start, space.ride_to, space.ride_wait, space.ride_dt)
    e_start = edges[0]
    degree = np.tile(e_start[1:] - e_start[:-1], n_s)
    board = tg.boarders(reverse)
    width = space.min_ride * (1.0 - 1e-9)  # a ride always ends in a later bucket
    minf = np.full(n_c, math.inf)  # least flight of a label at the node, earlier buckets
    hop_f = np.full(n_c, math.inf)  # least flight of a ride arrival at the node
    pool_r: dict[int, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
    pool_f: dict[int, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
    hops: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    pushed = expanded = 0

    def add(pool: dict, nodes: np.ndarray, ts: np.ndarray, fs: np.ndarray, floor: int) -> None:
        nonlocal pushed
        if nodes.size == 0:
            return
        pushed += nodes.size
        keys = np.maximum((ts / width).astype(np.int64), floor)
        if keys.min() == keys.max():
            pool.setdefault(int(keys[0]), []).append((nodes, ts, fs))
            return
        span = keys - floor
        if int(span.max()) < 2**15:  # a radix sort on small integers (the same order)
            span = span.astype(np.int16)
        order = np.argsort(span, kind="stable")
        keys, nodes, ts, fs = keys[order], nodes[order], ts[order], fs[order]
        cuts = np.flatnonzero(keys[1:] != keys[:-1]) + 1
        for a, z in zip(np.r_[0, cuts].tolist(), np.r_[cuts, keys.size].tolist(), strict=True):
            pool.setdefault(int(keys[a]), []).append((nodes[a:z], ts[a:z], fs[a:z]))

    def take(pool: dict, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        parts = pool.pop(k, [])
        if not parts:
            return np.zeros(0, np.int64), np.zeros(0), np.zeros(0)
        if len(parts) == 1:
            return parts[0]
        return tuple(np.concatenate(c) for c in zip(*parts, strict=True))  # type: ignore[return-value]

    if defer:
        wanted: list[np.ndarray] = []
        horizon = np.full(n_s, math.inf)
        need = np.full(n_c, math.inf)
        period = 0
    else:
        # the targets that the static least flight (rides free) leaves in reach: waited
        # for
        key, offset = tg.key(), tg.offset
        wanted = [np.isfinite(b) for b in best]
        for j in range(n_s):
            reach_at = space.flight_bound(row0[j * n_i : (j + 1) * n_i], reverse=not reverse)
            for lim, want in zip(limits, wanted, strict=True):
                u = np.flatnonzero(reach_at <= lim)
                lo = tg.start[u]
                hi = np.searchsorted(key, (lim - reach_at[u]) + u * offset, side="right") + 1
                idx, _ = _ranges(lo, np.clip(hi, lo, tg.start[u + 1]) - lo)
                want[j, tg.pkg[idx]] = True
        lbt = tg.time_bounds(reverse)
        lbt_finite = lbt is not None and bool(np.isfinite(lbt).all())

        def horizon_now() -> np.ndarray:
            out = np.full(n_s, -math.inf)
            for b, w in zip(best, wanted, strict=True):
                for j in range(n_s):
                    if w[j].any():
                        out[j] = max(out[j], float(b[j][w[j]].max()))
            return out

        def need_now() -> np.ndarray:
            # per interchange, the time before which a label there may still improve a
            # wanted target: max_q best[q] - lbt[:, q] (a label at or after it cannot)
            if lbt is None:
                return np.repeat(horizon, n_i)
            out = np.full((n_s, n_i), -math.inf)
            for j in range(n_s):
                for b, w in zip(best, wanted, strict=True):
                    if w[j].any():
                        bw = b[j][w[j]]
                        if lbt_finite and not np.isfinite(bw).all():
                            out[j] = math.inf  # what the sum below gives (no inf - inf)
                            break
                        tol = 1e-7 * np.maximum(1.0, np.abs(bw))  # for the bounds' rounding
                        np.maximum(out[j], (bw + tol - lbt[:, w[j]]).max(axis=1), out=out[j])
            return out.reshape(-1)

        horizon = horizon_now()
        need = need_now()
        # need only falls as ``best`` does, so a stale one prunes less, never wrongly: it
        # is recomputed every ``period`` buckets, so that its (I, wanted targets) pass
        # costs about as much as a few buckets of labels (at 10,000 addresses it did 3 ms
        # per bucket, eight times the rest of the search)
        n_want = max((int(w[j].sum()) for w in wanted for j in range(n_s)), default=0)
        period = max(1, (n_i * n_want) >> _NEED_SHIFT)
    since = 0
    nd0 = np.flatnonzero((row0 + hfl <= limit) & (row0 < need) & (degree > 0))
    add(pool_f, nd0, 0.0 + row0[nd0], 0.0 + row0[nd0], 0)
    flat_best = [b.reshape(-1) for b in best]
    while pool_r or pool_f:
        k = min(min(pool_r, default=2**62), min(pool_f, default=2**62))
        if k * width > float(horizon.max()) + 1.0:  # every label of the bucket is later
            break
        # 1. the ride arrivals of the bucket: last hop, then flights on
        rn, rt, rf = take(pool_r, k)
        keep = (rt < need[rn]) & (rf < minf[rn])
        on = None
        if n_s > 1 and not defer:  # the starts whose horizon the bucket is beyond stop
            on = k * width <= horizon + 1.0
            keep &= on[rn // n_i]
        rn, rt, rf = rn[keep], rt[keep], rf[keep]
        if rn.size:
            st = _Stairs(rn, rt, rf)
            rn, rt, rf = st.nodes, st.times, st.flights
            expanded += rn.size
            # the flight of the previous (faster) ride arrival at the node
            prev = hop_f[rn]
            same = rn[1:] == rn[:-1]
            prev[1:][same] = rf[:-1][same]
            if defer:
                hops.append((rn, rt, rf, prev))
            else:
                for lim, b in zip(limits, flat_best, strict=True):
                    _hop_beyond(tg, rn, rt, rf, prev, lim, b, n_i)
            np.minimum.at(hop_f, rn, rf)
            fw, ft_, ff_ = board.fly_on(st, limit, minf, hfl, need, n_i)
            add(pool_f, fw, ft_, ff_, k)
        # 2. the flight arrivals of the bucket, with its ride arrivals: one staircase per
        # node (what either dominates drops out: its rides would be dominated)
        fn, ft, ff = take(pool_f, k)
        keep = (ft < need[fn]) & (ff < minf[fn])
        if on is not None:
            keep &= on[fn // n_i]
        fn, ft, ff = fn[keep], ft[keep], ff[keep]
        if rn.size + fn.size:
            st = _Stairs(
                np.concatenate([rn, fn]), np.concatenate([rt, ft]), np.concatenate([rf, ff])
            )
            expanded += st.nodes.size
            np.minimum.at(minf, st.nodes, st.flights)
            # 3. every ride from them
            dn, dt, df = _ride_on(st, edges, limit, minf, hfl, need, n_i)
            add(pool_r, dn, dt, df, k + 1)
        if not defer:
            horizon = horizon_now()
            since += 1
            if since >= period:
                need, since = need_now(), 0
    if hops:
        hn, ht, hf, _ = (np.concatenate(c) for c in zip(*hops, strict=True))
        for lim, b in zip(limits, best, strict=True):
            _hop_all(tg, hn, ht, hf, lim, b, n_i)
    if counters is not None:
        counters.labels_pushed += pushed
        counters.labels_expanded += expanded
    return best


#: :func:`_bucket_many` recomputes its per-interchange pruning times every
#: ``(interchanges x wanted targets) >> _NEED_SHIFT`` buckets (at least every bucket).
_NEED_SHIFT = 14

#: Margin (s) of the tests that only narrow what is then tested exactly
#: (:meth:`_Stairs.within`, the (node, boarder) and (node, ride) pairs): far more than the
#: rounding of any sum of flight times here.
_MARGIN = 1e-6


def _hop_beyond(
    tg: _Targets,
    nodes: np.ndarray,
    times: np.ndarray,
    flights: np.ndarray,
    prev: np.ndarray,
    lim: float,
    best: np.ndarray,
    n_i: int,
) -> None:
    """The last hop of ride arrivals ``(nodes, times, flights)`` to the targets at
    flight in ``(lim - prev, lim - flight]`` (the nearer ones an earlier arrival with
    flight ``prev`` serves no later; one more on each side, for rounding: the budget is
    then tested exactly), lowering ``best``: the flat ``(starts, targets)`` arrivals,
    node ``j * n_i + u`` being interchange ``u`` of start ``j``. In pieces of about
    :data:`_HOP_CHUNK` (arrival, target) pairs."""
    use = flights <= lim
    if not use.any():
        return
    nodes, times, flights, prev = nodes[use], times[use], flights[use], prev[use]
    src, u = np.divmod(nodes, n_i)
    lo_seg, hi_seg = tg.start[u], tg.start[u + 1]
    key, off = tg.key(), u * tg.offset
    hi = np.minimum(np.searchsorted(key, (lim - flights) + off, side="right") + 1, hi_seg)
    lo = np.searchsorted(key, (lim - prev) + off, side="left") - 1
    lo = np.clip(np.where(np.isfinite(prev), lo, lo_seg), lo_seg, hi_seg)
    length = np.maximum(hi - lo, 0)
    base = src * tg.points.size
    cuts = [0, length.size]
    total = int(length.sum())
    if total > _HOP_CHUNK:
        at = np.searchsorted(np.cumsum(length), np.arange(_HOP_CHUNK, total, _HOP_CHUNK))
        cuts = np.unique(np.r_[0, at, length.size]).tolist()
    for a, z in itertools.pairwise(cuts):
        idx, owner = _ranges(lo[a:z], length[a:z])
        owner += a
        x = tg.fly[idx]
        ok = flights[owner] + x <= lim
        owner, idx, x = owner[ok], idx[ok], x[ok]
        np.minimum.at(best, base[owner] + tg.pkg[idx], times[owner] + x)


def _hop_all(
    tg: _Targets,
    nodes: np.ndarray,
    times: np.ndarray,
    flights: np.ndarray,
    lim: float,
    best: np.ndarray,
    n_i: int,
) -> None:
    """The last hop of every ride arrival ``(nodes, times, flights)`` of a search to the
    targets in range, lowering ``best`` (``(starts, targets)``; node ``j * n_i + u`` is
    interchange ``u`` of start ``j``). The arrivals at each node come in the order the
    search kept them: time rising, flight falling (one staircase).

    Per node the arrival that serves a target at flight ``x`` is the first whose flight
    ``f`` has ``f + x <= lim`` (the fastest that reaches it): arrival ``i`` serves
    the targets of the interchange's list (sorted by flight) from the count the one
    before reaches to its own, both counted exactly. Then per interchange one array
    over (starts with an arrival there × its targets up to the farthest any reaches):
    ``time + x`` against the arrivals so far, a target once per start, so no
    scatter-minimum is needed. The same sums and the same minima as :func:`_hop_beyond`.
    """
    use = flights <= lim
    if not use.any():
        return
    nodes, times, flights = nodes[use], times[use], flights[use]
    n_s = best.shape[0]
    src, u = np.divmod(nodes, n_i)
    # by interchange, then start; the order within a node is kept
    order = np.argsort(u * n_s + src, kind="stable")
    nodes, times, flights, src, u = (a[order] for a in (nodes, times, flights, src, u))
    a_seg, z_seg = tg.start[u], tg.start[u + 1]
    fly = tg.fly
    q = np.searchsorted(tg.key(), (lim - flights) + u * tg.offset, side="right")
    q = np.minimum(np.maximum(q, a_seg), z_seg)
    while True:  # exactly: the targets with flights + x <= lim are a prefix of the list
        up = np.flatnonzero(q < z_seg)
        up = up[flights[up] + fly[q[up]] <= lim]
        if not up.size:
            break
        q[up] += 1
    while True:
        down = np.flatnonzero(q > a_seg)
        down = down[flights[down] + fly[q[down] - 1] > lim]
        if not down.size:
            break
        q[down] -= 1
    q -= a_seg  # the count within the interchange's list
    first, end = _groups(nodes)
    # per arrival the targets it serves: from what the one before reaches to its own
    count = np.diff(q, prepend=0)
    count[first] = q[first]
    # one row per node: its arrivals' times, then inf up to the interchange's longest
    gu = u[first]
    reach = q[end - 1]
    u_first, u_end = _groups(gu)
    longest = np.maximum.reduceat(reach, u_first)
    row_len = np.repeat(longest, u_end - u_first)
    n_a, n_g = nodes.size, first.size
    where_arrival = np.arange(n_a) + np.repeat(np.arange(n_g), end - first)
    seg_t = np.full(n_a + n_g, math.inf)
    seg_n = np.zeros(n_a + n_g, dtype=np.int64)
    seg_t[where_arrival] = times
    seg_n[where_arrival] = count
    seg_n[end + np.arange(n_g)] = row_len - reach  # the padding after each node's row
    segs = np.r_[0, end + np.arange(1, n_g + 1)]  # each node's segments end after its pad
    every = np.arange(n_s)
    by_target = np.ascontiguousarray(best.T)  # rows of starts: one gather per target
    for k, (g0, g1) in enumerate(zip(u_first.tolist(), u_end.tolist(), strict=True)):
        width = int(longest[k])
        if width == 0:
            continue
        at = int(tg.start[gu[g0]])
        x, pkg = fly[at : at + width], tg.pkg[at : at + width]
        s0, s1 = int(segs[g0]), int(segs[g1])
        served = np.repeat(seg_t[s0:s1], seg_n[s0:s1]).reshape(g1 - g0, width)
        cand = x[:, None] + served.T  # (targets, starts here)
        rows = src[first[g0:g1]]
        cur = by_target[pkg]
        if rows.size == n_s and (rows == every).all():
            np.minimum(cur, cand, out=cur)
        else:
            cur[:, rows] = np.minimum(cur[:, rows], cand)
        by_target[pkg] = cur
    best[...] = by_target.T


#: (arrival, target) pairs of one piece of :func:`_hop_beyond` (memory: a few arrays of
#: this many numbers).
_HOP_CHUNK = 1 << 21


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
