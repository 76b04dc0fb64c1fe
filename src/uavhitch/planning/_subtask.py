"""Helpers the planners share: one subtask's exact search, the prioritized loop.

The public types of the planner interface (:class:`SubtaskRequest`, the outcomes,
:class:`PlannerOptions`, :class:`Planner`) live in :mod:`uavhitch.planning.planner`;
they are imported here too so that the planners can take everything from one place.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from uavhitch.errors import NoPathError
from uavhitch.planning.planner import (
    Outcome,
    Planner,
    PlannerOptions,
    SubtaskFailure,
    SubtaskPath,
    SubtaskRequest,
)
from uavhitch.planning.reservations import ReservationTable
from uavhitch.planning.search import (
    PathLeg,
    PathResult,
    SearchCounters,
    budget_limit,
    multimodal_search,
)
from uavhitch.planning.space import SearchSpace

#: Relative margin by which a straight flight must beat every way with a ride before
#: the search is skipped (far above the rounding of a few float sums).
_MARGIN = 1e-9

__all__ = [
    "Outcome",
    "Planner",
    "PlannerOptions",
    "SubtaskFailure",
    "SubtaskPath",
    "SubtaskRequest",
    "budget_reason",
    "plan_each",
    "search_subtask",
    "straight_subtasks",
]


def budget_reason(space: SearchSpace, request: SubtaskRequest) -> str:
    """The failure reason of a request that no path within the budget serves."""
    b = space.flight_budget
    if request.package is None:
        return f"no path within the flight budget (reposition: {b:g} s)"
    if space.budget_mode == "per_leg":
        return f"no path within the flight budget (per_leg: {b / 2:g} s each way)"
    return f"no path within the flight budget (round_trip: {b:g} s in all)"


def search_subtask(
    space: SearchSpace,
    request: SubtaskRequest,
    table: ReservationTable,
    *,
    max_rides: int | None,
    forbidden: Mapping[int, Sequence[tuple[float, float]]] | None = None,
    counters: SearchCounters | None = None,
) -> SubtaskPath:
    """Exact earliest-end path of one subtask (raise :class:`NoPathError` with the reason).

    ``per_leg``: two searches d→g and g→d', T̄/2 each; the second starts when the
    first arrives, which is optimal for the whole subtask because the earliest arrival
    of a search is non-decreasing in its start time (FIFO). ``round_trip``: one
    two-stage search d→g→(any depot) under T̄. A reposition: d→d' under T̄.

    A leg (or round trip) that the straight flight serves within budget faster than
    any way with a ride could is answered in O(1) without a search (the same path,
    bit for bit: ``_straight_leg``); ``counters.direct`` counts them.
    """

    def search(start: int, stages: Sequence[Sequence[int]], t0: float, budget: float) -> PathResult:
        res = multimodal_search(
            space,
            start,
            stages,
            t0,
            budget,
            table,
            max_rides=max_rides,
            forbidden=forbidden,
            counters=counters,
        )
        if res is None:
            raise NoPathError(budget_reason(space, request))
        return res

    def leg(start: int, target: int, t0: float, budget: float) -> PathResult:
        fast = _straight_leg(space, start, target, t0, budget)
        if fast is not None:
            if counters is not None:
                counters.direct += 1
            return fast
        return search(start, [[target]], t0, budget)

    d = space.depot_point(request.depot_from)
    depots = list(range(space.n_depots))
    if request.package is None:
        if request.depot_to == request.depot_from:
            return SubtaskPath(request, request.depot_to, request.start, math.nan, (), (), 0.0)
        res = leg(d, request.depot_to, request.start, space.flight_budget)
        return _path(request, [res], request.depot_to, math.nan)
    g = space.package_point(request.package)
    if space.budget_mode == "round_trip":
        straight = _straight_round_trip(space, d, g, request.start)
        if straight is not None:
            if counters is not None:
                counters.direct += 1
            res = straight
        else:
            res = search(d, [[g], depots], request.start, space.flight_budget)
        back = res.stage_ends[-1][0]
        return _path(request, [res], space.depot_point(back), res.stage_ends[0][1])
    out_b, back_b = space.leg_budgets()
    first = leg(d, g, request.start, out_b)
    second = leg(g, request.depot_to, first.arrival, back_b)
    return _path(request, [first, second], request.depot_to, first.arrival)


def _beats_rides(space: SearchSpace, straight: float, p: int, q: int) -> bool:
    """Whether flying ``p`` → ``q`` straight (``straight`` s) is faster than any way with a
    ride, with a margin that no rounding of the search's sums can cross: first by the
    O(1) bound :meth:`SearchSpace.ride_lower_bound`, else by the tighter
    :meth:`SearchSpace.ride_way_bound` (one pass over the ride edges, far less than a
    search; with dense transit it answers most legs that fly straight)."""
    lb = space.ride_lower_bound(p, q)
    if straight < lb - _MARGIN * max(1.0, lb):
        return True
    lb = space.ride_way_bound(p, q)
    return straight < lb - _MARGIN * max(1.0, lb)


def _straight_leg(
    space: SearchSpace, p: int, q: int, t0: float, budget: float
) -> PathResult | None:
    """The exact search's answer in O(1) when the straight flight is it.

    The search (:func:`uavhitch.planning.search.multimodal_search`) returns the
    earliest arrival; when the straight flight fits the budget and is faster than the
    lower bound of every way with a ride (:meth:`SearchSpace.ride_lower_bound`), its
    goal label leaves the queue first, so the answer is that one flight leg, with the
    same numbers. Such a leg touches no interchange, so the reservations and the rest
    of the round cannot change it. ``None``: the search must decide.
    """
    if p == q:
        return None
    f = space.fly_point(p, q)
    if not (0.0 + f <= budget_limit(budget)) or not _beats_rides(space, f, p, q):
        return None
    n_i = space.n_interchanges
    t1 = t0 + f
    return PathResult(
        arrival=t1,
        flight=0.0 + f,
        legs=(PathLeg("fly", n_i + p, n_i + q, t0, t1),),
        stage_ends=((q, t1, 0.0 + f),),
        occupancy=(),
    )


def _straight_round_trip(space: SearchSpace, d: int, g: int, t0: float) -> PathResult | None:
    """Round-trip mode: d → g → nearest depot straight, when that is the search's answer.

    Straight flights d → g and g → the nearest depot (lowest index among equals, as the
    search's queue order) within T̄ in all, each faster than the lower bound of any way
    with a ride of its stage: then no way with a ride ends earlier, and no straight
    return to another depot does. ``None``: the search must decide.
    """
    n_i, k = space.n_interchanges, space.n_depots
    out = space.fly_point(d, g)
    backs = space.fly_points(g, np.arange(k, dtype=np.int64))
    j = int(np.argmin(backs))
    back = float(backs[j])
    budget = space.flight_budget
    flight = (0.0 + out) + back
    if not flight <= budget_limit(budget):
        return None
    if not _beats_rides(space, out, d, g):
        return None
    # a ride on the way back: from g to any depot's nearest interchange
    lb_back = float(space.near_fly[g] + space.min_ride + space.near_fly[:k].min())
    if not back < lb_back - _MARGIN * max(1.0, lb_back):
        return None
    t1 = t0 + out
    t2 = t1 + back
    return PathResult(
        arrival=t2,
        flight=flight,
        legs=(PathLeg("fly", n_i + d, n_i + g, t0, t1), PathLeg("fly", n_i + g, n_i + j, t1, t2)),
        stage_ends=((g, t1, 0.0 + out), (j, t2, flight)),
        occupancy=(),
    )


def straight_subtasks(
    space: SearchSpace, requests: Sequence[SubtaskRequest]
) -> list[SubtaskPath | None]:
    """Per request, its path when straight flights are the exact search's answer, else ``None``.

    Per-leg mode, deliveries (``d → g → d'``): both legs fly straight within T̄/2 and
    each is faster than the lower bound of any way with a ride
    (:func:`_straight_leg`'s test), so :func:`search_subtask` would return exactly
    these two flights, whatever the reservations hold, and the path occupies no
    interchange (it changes nothing for the rest of the round). The tests and times
    are computed for all requests at once on arrays, with the float operations of
    :meth:`SearchSpace.fly_point` and :func:`_straight_leg` (the same bits); only the
    paths found are built one by one. This is how a subtask that direct flight serves
    costs O(1) (issue 12, item 3). Repositions, round-trip mode and requests that may
    need a ride get ``None`` (:func:`search_subtask` decides them, straight legs there
    in O(1) too). Each path's ``seconds`` is an equal share of the time the tests took.
    """
    t_start = time.perf_counter()
    out: list[SubtaskPath | None] = [None] * len(requests)
    if space.budget_mode != "per_leg" or not math.isfinite(space.min_ride):
        return out  # no ride at all: _beats_rides never holds (its bound is inf)
    which = [j for j, r in enumerate(requests) if r.package is not None]
    if not which:
        return out
    n, k = len(which), space.n_depots
    d = np.fromiter((requests[j].depot_from for j in which), np.int64, n)
    g = np.fromiter((requests[j].package for j in which), np.int64, n) + k
    d2 = np.fromiter((requests[j].depot_to for j in which), np.int64, n)
    t0 = np.fromiter((requests[j].start for j in which), np.float64, n)
    xy, speed, near = space.points_xy, space.uav_speed, space.near_fly
    out_b, back_b = space.leg_budgets()

    def straight(p: np.ndarray, q: np.ndarray, budget: float) -> tuple[np.ndarray, np.ndarray]:
        # fly_point's operations; _straight_leg's tests (with ride_lower_bound's sum)
        dx, dy = xy[p, 0] - xy[q, 0], xy[p, 1] - xy[q, 1]
        f = np.sqrt(dx * dx + dy * dy) / speed
        lb = near[p] + space.min_ride + near[q]
        ok = (0.0 + f <= budget_limit(budget)) & (f < lb - _MARGIN * np.maximum(1.0, lb))
        return f, ok

    f1, ok1 = straight(d, g, out_b)
    f2, ok2 = straight(g, d2, back_b)
    sel = np.flatnonzero(ok1 & ok2)
    if sel.size == 0:
        return out
    t1 = t0[sel] + f1[sel]
    t2 = t1 + f2[sel]
    flight = (0.0 + f1[sel]) + (0.0 + f2[sel])  # _path: the sum of the two legs' flights
    n_i = space.n_interchanges
    seconds = (time.perf_counter() - t_start) / sel.size  # each path's share of the tests
    for j, a, b, c, s0, s1, s2, fl in zip(
        sel.tolist(),
        (d[sel] + n_i).tolist(),
        (g[sel] + n_i).tolist(),
        (d2[sel] + n_i).tolist(),
        t0[sel].tolist(),
        t1.tolist(),
        t2.tolist(),
        flight.tolist(),
        strict=True,
    ):
        req = requests[which[j]]
        legs = (PathLeg("fly", a, b, s0, s1), PathLeg("fly", b, c, s1, s2))
        out[which[j]] = SubtaskPath(req, req.depot_to, s2, s1, legs, (), fl, seconds)
    return out


def _path(
    request: SubtaskRequest, parts: Sequence[PathResult], depot_to: int, arrive_package: float
) -> SubtaskPath:
    legs = tuple(leg for p in parts for leg in p.legs)
    occ = tuple(o for p in parts for o in p.occupancy)
    return SubtaskPath(
        request=request,
        depot_to=depot_to,
        end=parts[-1].arrival,
        arrive_package=arrive_package,
        legs=legs,
        occupancy=occ,
        flight=sum(p.flight for p in parts),
    )


def make_path(
    request: SubtaskRequest,
    legs: Sequence[PathLeg],
    depot_to: int,
    arrive_package: float,
    flight: float,
) -> SubtaskPath:
    """A :class:`SubtaskPath` from explicit legs (direct and single-hop planners)."""
    occ = tuple(
        (leg.a, leg.board, leg.depart)
        for leg in legs
        if leg.kind == "ride" and leg.depart > leg.board
    )
    end = legs[-1].end if legs else request.start
    return SubtaskPath(request, depot_to, end, arrive_package, tuple(legs), occ, flight)


def plan_each(
    space: SearchSpace,
    requests: Sequence[SubtaskRequest],
    table: ReservationTable,
    plan_one: Callable[[SubtaskRequest], SubtaskPath | None],
    *,
    known: Sequence[SubtaskPath | None] | None = None,
) -> list[Outcome]:
    """Plan ``requests`` one at a time, in the given (priority) order.

    The per-request loop of the prioritized planners (direct, single-hop, CABPS).
    ``plan_one`` returns the request's path, or returns ``None`` / raises
    :class:`NoPathError` when none fits; the failure's reason is the exception's
    message, or :func:`budget_reason` for ``None``. Each placed path reserves its
    occupancy in ``table`` (Algorithm 1, line 5) before the next request is planned
    and is never replanned; each outcome carries the wall-clock seconds spent on it.

    ``known``: per request, a path found beforehand that occupies no interchange and
    that ``plan_one`` would return whatever the table holds (:func:`straight_subtasks`),
    or ``None``; such paths are taken as they are (with their own ``seconds``).
    """
    out: list[Outcome] = []
    for j, req in enumerate(requests):
        if known is not None:
            hit = known[j]
            if hit is not None:
                out.append(hit)
                continue
        t = time.perf_counter()
        try:
            path = plan_one(req)
        except NoPathError as exc:
            out.append(SubtaskFailure(req, str(exc), time.perf_counter() - t))
            continue
        if path is None:
            out.append(SubtaskFailure(req, budget_reason(space, req), time.perf_counter() - t))
            continue
        table.add_all(path.occupancy)
        out.append(path.timed(time.perf_counter() - t))
    return out
