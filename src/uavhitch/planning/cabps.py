"""CABPS: Conflict Avoidance Based Path Search (Algorithm 4, Section V-C).

Algorithm 1 calls CABPS once per subtask, in priority order. Step 1 (lines 1–2) is
the search graph G_S of the Definition (:class:`~uavhitch.planning.space.SearchSpace`);
Step 2 (lines 3–17) the A* search with the flight limit (line 10) and the response
times W̄ and occupancy constraints I_c at interchanges (lines 11–12), done exactly by
:func:`~uavhitch.planning.search.multimodal_search` (the paper's A*_MCSP, multi-hop);
Step 3 (line 18): no path → the subtask fails. A placed path is never replanned: its
occupancy goes into the reservation table (line 4 of Algorithm 1) and later UAVs hold
until a slot is free.
"""

from __future__ import annotations

from collections.abc import Sequence

from uavhitch.planning._subtask import (
    Outcome,
    PlannerOptions,
    SubtaskRequest,
    plan_each,
    search_subtask,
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
    """The ``cabps`` planner: prioritized exact multi-hop search with reservations."""
    # priority order given by Algorithm 1; each placed path updates I_c, never replanned
    return plan_each(
        space,
        requests,
        table,
        lambda req: search_subtask(space, req, table, max_rides=None, counters=counters),
    )
