"""Direct flight network (Section V-A): the UAV flies straight, no rides.

The delivery time is the straight-line distance over the UAV speed; a subtask fails
when the flight exceeds the budget (per leg T̄/2 each way, or T̄ for the round trip,
returning to the nearest depot; a reposition may fly T̄). Flying through intermediate
points never helps (triangle inequality), so this equals the exact search with no rides;
the budget test is the search's own, :func:`~uavhitch.planning.search.budget_limit`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from uavhitch.planning._subtask import (
    Outcome,
    PlannerOptions,
    SubtaskPath,
    SubtaskRequest,
    make_path,
    plan_each,
)
from uavhitch.planning.reservations import ReservationTable
from uavhitch.planning.search import PathLeg, SearchCounters, budget_limit
from uavhitch.planning.space import SearchSpace

__all__ = ["direct_subtask", "plan_direct"]


def direct_subtask(space: SearchSpace, request: SubtaskRequest) -> SubtaskPath | None:
    """The straight-flight path of one request, or ``None`` when it breaks the budget."""
    n_i = space.n_interchanges
    b = space.flight_budget
    d = space.depot_point(request.depot_from)
    t0 = request.start
    if request.package is None:
        if request.depot_to == request.depot_from:
            return make_path(request, (), request.depot_to, float("nan"), 0.0)
        f = space.fly_point(d, request.depot_to)
        if f > budget_limit(b):
            return None
        leg = PathLeg("fly", n_i + d, n_i + request.depot_to, t0, t0 + f)
        return make_path(request, (leg,), request.depot_to, float("nan"), f)
    g = space.package_point(request.package)
    out = space.fly_point(d, g)
    if space.budget_mode == "per_leg":
        out_b, back_b = space.leg_budgets()
        back_to = request.depot_to
        back = space.fly_point(g, back_to)
        if out > budget_limit(out_b) or back > budget_limit(back_b):
            return None
    else:
        backs = space.fly_points(g, np.arange(space.n_depots))
        back_to = int(np.argmin(backs))
        back = float(backs[back_to])
        if out + back > budget_limit(b):
            return None
    t1 = t0 + out
    legs = (
        PathLeg("fly", n_i + d, n_i + g, t0, t1),
        PathLeg("fly", n_i + g, n_i + back_to, t1, t1 + back),
    )
    return make_path(request, legs, back_to, t1, out + back)


def plan_direct(
    space: SearchSpace,
    requests: Sequence[SubtaskRequest],
    table: ReservationTable,
    *,
    options: PlannerOptions,
    counters: SearchCounters,
) -> list[Outcome]:
    """The ``direct`` planner: straight flights only (uses no interchange)."""

    def plan_one(req: SubtaskRequest) -> SubtaskPath | None:
        counters.searches += 1
        return direct_subtask(space, req)

    return plan_each(space, requests, table, plan_one)
