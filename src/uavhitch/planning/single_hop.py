"""Single-hop hitch network: Algorithm 3 (Single-Hop Path Finding), Section V-B.

Each leg d→e (d→g and g→d') may use at most one ride: fly d→i, ride the transit
section r = (i, j), fly j→e, with ``t'_di + t'_je <= T̄/2`` (Algorithm 3, line 4)
and the least passage time ``t'_di + t_ij + t'_je`` (Algorithm 3, lines 5–7); flying
straight d→e is kept as the zero-ride candidate. "Not exceeding the capacity of the interchange
point i" is taken as in the rest of the planner: a UAV arriving at a full interchange
holds until a slot is free for its whole wait, and that hold counts in its passage time.

The loop of Algorithm 3 over the transit sections is vectorised: candidates are
sorted by their passage time without holds (a lower bound), and the loop stops as soon
as that bound reaches the best time found with holds, which keeps it exact.

In round-trip mode the budget is shared by both legs and the return depot is free,
so the choice of one leg's ride depends on the other's; there the planner runs the exact
label search of :func:`uavhitch.planning.search.multimodal_search` limited to one ride
per leg.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from uavhitch.errors import NoPathError
from uavhitch.planning._subtask import (
    Outcome,
    PlannerOptions,
    SubtaskPath,
    SubtaskRequest,
    budget_reason,
    make_path,
    plan_each,
    search_subtask,
)
from uavhitch.planning.reservations import ReservationTable
from uavhitch.planning.search import PathLeg, SearchCounters, budget_limit
from uavhitch.planning.space import SearchSpace

__all__ = ["plan_single_hop", "single_hop_leg", "single_hop_subtask"]


def single_hop_leg(
    space: SearchSpace,
    d: int,
    e: int,
    t0: float,
    budget: float,
    table: ReservationTable,
) -> tuple[float, float, tuple[PathLeg, ...]] | None:
    """Algorithm 3 for one leg from point ``d`` (at ``t0``) to point ``e``.

    Returns
    -------
    tuple or None
        ``(arrival, flight, legs)``, or ``None`` when no path with at most one ride
        fits ``budget``.
    """
    n_i = space.n_interchanges
    limit = budget_limit(budget)
    t_min = math.inf  # Alg. 3, line 1
    best: tuple[float, float, tuple[PathLeg, ...]] | None = None
    direct = space.fly_point(d, e)
    if direct <= limit:
        t_min = t0 + direct
        best = (t_min, direct, (PathLeg("fly", n_i + d, n_i + e, t0, t_min),))
    if space.ride_from.size == 0:
        return best
    i, j = space.ride_from, space.ride_to  # Alg. 3, lines 2–3: r = (i, j) for r in P_r
    f_di = space.fly_pi[d, i]
    f_je = space.fly_pi[e, j]
    flight = f_di + f_je
    ok = np.flatnonzero(flight <= limit)  # Alg. 3, line 4, flight part
    if ok.size == 0:
        return best
    bound = t0 + f_di[ok] + space.ride_wait[ok] + space.ride_dt[ok] + f_je[ok]
    order = ok[np.argsort(bound, kind="stable")]
    bound_sorted = np.sort(bound, kind="stable")
    boards: dict[tuple[int, float], float] = {}
    for k, r in enumerate(order.tolist()):
        if bound_sorted[k] >= t_min:
            break
        u = int(i[r])
        arrive_u = t0 + float(f_di[r])
        w = float(space.ride_wait[r])  # W_i, or the timetable's wait of a scheduled route
        if (u, w) not in boards:  # Alg. 3, line 4, capacity: hold until a slot is free
            boards[(u, w)] = table.earliest_start(u, arrive_u, w)
        tb = boards[(u, w)]
        depart = tb + w
        at_j = depart + float(space.ride_dt[r])
        total = at_j + float(f_je[r])
        if total < t_min:  # Alg. 3, lines 5–7
            t_min = total
            v = int(j[r])
            legs = [PathLeg("fly", n_i + d, u, t0, arrive_u)]
            if tb > arrive_u:
                legs.append(PathLeg("hold", u, u, arrive_u, tb))
            legs.append(
                PathLeg(
                    "ride", u, v, tb, at_j, route=int(space.ride_route[r]), board=tb, depart=depart
                )
            )
            legs.append(PathLeg("fly", v, n_i + e, at_j, total))
            best = (total, float(flight[r]), tuple(legs))
    return best


def single_hop_subtask(
    space: SearchSpace,
    request: SubtaskRequest,
    table: ReservationTable,
    counters: SearchCounters | None = None,
) -> SubtaskPath:
    """Plan one request with at most one ride per leg (raise :class:`NoPathError`)."""
    if space.budget_mode == "round_trip" or request.package is None:
        return search_subtask(space, request, table, max_rides=1, counters=counters)
    d = space.depot_point(request.depot_from)
    g = space.package_point(request.package)
    out_b, back_b = space.leg_budgets()
    first = single_hop_leg(space, d, g, request.start, out_b, table)
    if first is None:
        raise NoPathError(budget_reason(space, request))
    second = single_hop_leg(space, g, request.depot_to, first[0], back_b, table)
    if second is None:
        raise NoPathError(budget_reason(space, request))
    if counters is not None:
        counters.searches += 2
    return make_path(
        request, first[2] + second[2], request.depot_to, first[0], first[1] + second[1]
    )


def plan_single_hop(
    space: SearchSpace,
    requests: Sequence[SubtaskRequest],
    table: ReservationTable,
    *,
    options: PlannerOptions,
    counters: SearchCounters,
) -> list[Outcome]:
    """The ``single_hop`` planner: Algorithm 3 per leg, placed paths reserve their waits."""
    return plan_each(
        space, requests, table, lambda req: single_hop_subtask(space, req, table, counters)
    )
