"""CABPS: Conflict Avoidance Based Path Search (Algorithm 4, Section V-C).

Algorithm 1 calls CABPS once per subtask, in priority order (lines 3–4: the UAVs of a
round by start time, then index), and after each placed path updates the occupancy
constraints I_c (line 5): the path's waits go into the reservation table, and the path
is never replanned; later UAVs hold until a slot is free. Where each line of
Algorithm 4 lives:

====== ========================================== =============================================
line   Algorithm 4                                here
====== ========================================== =============================================
1      flight limit T̄, empty priority queue Q     :func:`~uavhitch.planning.search.budget_limit`;
                                                  ``_MultimodalSearch.__init__``
2      search graph G_S = SubGraph(G_T, d, e)     :class:`~uavhitch.planning.space.SearchSpace`
                                                  (the Definition; built once, all points)
3      push d into Q                              ``_MultimodalSearch.__init__`` (start label)
4–5    while Q: c ← pop(Q)                        ``_MultimodalSearch.run``
6–7    c = e: return the path                     ``_MultimodalSearch.run`` / ``.path``
9      for each neighbour i of c                  ``_MultimodalSearch.expand``
10     flight so far + w_ci within T̄/2            ``_MultimodalSearch.push`` (with the least
                                                  flight still needed, an exact pruning)
11–12  on a ride edge: response time W̄ and        ``_MultimodalSearch._rides``:
       occupancy conflicts I_c                    ``ReservationTable.earliest_start`` + ``W_i``
14     push i into Q                              ``_MultimodalSearch.push`` (Pareto labels)
18     no path: the subtask fails                 ``_search`` returns ``None``;
                                                  :func:`~uavhitch.planning._subtask.search_subtask`
                                                  raises :class:`~uavhitch.errors.NoPathError`
====== ========================================== =============================================

The search (in :mod:`uavhitch.planning.search`, the paper's A*_MCSP) is exact where
the paper's pseudocode is not: a node may be reached by several Pareto-optimal labels
(time, flight), so a faster path that uses more flight does not hide a slower one that
fits the budget; the per-leg limit T̄/2 of line 10 is the ``per_leg`` budget mode, and
``round_trip`` shares one T̄ over d→g→d'.
"""

from __future__ import annotations

from collections.abc import Sequence

from uavhitch.planning._subtask import (
    Outcome,
    PlannerOptions,
    SubtaskRequest,
    plan_each,
    search_subtask,
    straight_subtasks,
)
from uavhitch.planning.reservations import ReservationTable
from uavhitch.planning.search import SearchCounters
from uavhitch.planning.space import SearchSpace

__all__ = ["plan_cabps"]


def plan_cabps(
    space: SearchSpace,
    requests: Sequence[SubtaskRequest],
    table: ReservationTable,
    *,
    options: PlannerOptions,
    counters: SearchCounters,
) -> list[Outcome]:
    """The ``cabps`` planner: prioritized exact multi-hop search with reservations.

    The subtasks that straight flights serve best (:func:`straight_subtasks`: the
    search's own answer, occupying no interchange) are found for the whole round at
    once; only the others are searched, in priority order.
    """
    known = straight_subtasks(space, requests)
    counters.direct += 2 * sum(p is not None for p in known)  # two straight legs each
    # Alg. 1, lines 3–5: in priority order; each placed path updates I_c, never replanned
    return plan_each(
        space,
        requests,
        table,
        lambda req: search_subtask(space, req, table, max_rides=None, counters=counters),
        known=known,
    )
