"""Layer 2 of Stage II: multi-agent path finding for hitching UAVs (Section V).

Public API
----------
- :class:`SearchSpace` (and :class:`SpaceRoute`): the multimodal search graph G_S,
  from arrays or :meth:`SearchSpace.from_scenario`.
- :func:`constrained_shortest_path`: exact resource-constrained shortest path on a
  networkx graph (A*_MCSP); :func:`multimodal_search`: the time-dependent version.
- :class:`ReservationTable`: interchange occupancy (I_c).
- Planners, one signature (see :class:`Planner`), by name from :data:`PLANNERS`:
  ``direct``, ``single_hop`` (Algorithm 3), ``cabps`` (Algorithm 4), ``cbs``.
- :func:`plan_tours` / :func:`plan_scenario`: Algorithm 1, giving a
  :class:`PlanningResult` whose ``plan`` is a :class:`uavhitch.plan.Plan`.
- :func:`estimate_passage_times`: Layer 1's passage-time matrix.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from uavhitch.errors import InvalidInputError
from uavhitch.planning._subtask import (
    Outcome,
    Planner,
    PlannerOptions,
    SubtaskFailure,
    SubtaskPath,
    SubtaskRequest,
)
from uavhitch.planning.cabps import plan_cabps
from uavhitch.planning.cbs import plan_cbs
from uavhitch.planning.direct import plan_direct
from uavhitch.planning.estimate import estimate_passage_times
from uavhitch.planning.pipeline import PlanningResult, SubtaskTiming, plan_scenario, plan_tours
from uavhitch.planning.reservations import ReservationTable
from uavhitch.planning.search import (
    PathLeg,
    PathResult,
    SearchCounters,
    constrained_shortest_path,
    earliest_arrivals,
    multimodal_search,
    read_orlib_rcsp,
)
from uavhitch.planning.single_hop import plan_single_hop
from uavhitch.planning.space import SearchSpace, SpaceRoute

__all__ = [
    "PLANNERS",
    "Outcome",
    "PathLeg",
    "PathResult",
    "Planner",
    "PlannerOptions",
    "PlanningResult",
    "ReservationTable",
    "SearchCounters",
    "SearchSpace",
    "SpaceRoute",
    "SubtaskFailure",
    "SubtaskPath",
    "SubtaskRequest",
    "SubtaskTiming",
    "constrained_shortest_path",
    "earliest_arrivals",
    "estimate_passage_times",
    "get_planner",
    "multimodal_search",
    "plan_scenario",
    "plan_tours",
    "read_orlib_rcsp",
]

PLANNERS: Mapping[str, Planner] = MappingProxyType(
    {
        "direct": plan_direct,
        "single_hop": plan_single_hop,
        "cabps": plan_cabps,
        "cbs": plan_cbs,
    }
)
"""The planners by name (read-only)."""


def get_planner(name: str) -> Planner:
    """The planner registered under ``name``; :class:`InvalidInputError` lists the known ones."""
    try:
        return PLANNERS[name]
    except (KeyError, TypeError):
        known = ", ".join(sorted(PLANNERS))
        raise InvalidInputError(f"unknown planner {name!r}; known planners: {known}") from None
