"""Layer 2 of Stage II: multi-agent path finding for hitching UAVs (Section V).

``planning`` turns Layer 1's tours into a :class:`uavhitch.plan.Plan`; it never imports
:mod:`uavhitch.allocation` or :mod:`uavhitch.pricing` (:func:`uavhitch.solve` composes
Stage I, Layer 1 and this layer).

Public API
----------
- :class:`SearchSpace` (and :class:`SpaceRoute`): the multimodal search graph G_S,
  from arrays or :meth:`SearchSpace.from_scenario`.
- :func:`constrained_shortest_path`: exact resource-constrained shortest path on a
  networkx graph (A*_MCSP); :func:`multimodal_search`: the time-dependent version.
- :class:`ReservationTable`: interchange occupancy (I_c).
- Planners, one signature (see :class:`Planner`), registered as a :class:`PlannerSpec`
  (function, ride limit, name) in :data:`PLANNERS`: ``direct``, ``single_hop``
  (Algorithm 3), ``cabps`` (Algorithm 4), ``cbs``; :func:`get_planner`,
  :func:`resolve_planner`. A planner of your own can build on :func:`search_subtask`
  (one subtask's exact search) and :func:`plan_each` (the prioritized loop).
- :func:`plan_tours`: Algorithm 1's rounds, giving a :class:`PlanningResult` whose
  ``plan`` is a :class:`uavhitch.plan.Plan`.
- :func:`passage_times`: Layer 1's passage times in depot/package blocks
  (:class:`uavhitch.passage.PassageTimes`); :func:`estimate_passage_times`: the same
  as a dense matrix.
"""

from __future__ import annotations

from uavhitch.planning._subtask import plan_each, search_subtask
from uavhitch.planning.cabps import plan_cabps
from uavhitch.planning.cbs import plan_cbs
from uavhitch.planning.direct import plan_direct
from uavhitch.planning.estimate import PassageTimes, estimate_passage_times, passage_times
from uavhitch.planning.pipeline import PlanningResult, SubtaskTiming, plan_tours
from uavhitch.planning.planner import (
    Outcome,
    Planner,
    PlannerOptions,
    PlannerSpec,
    SubtaskFailure,
    SubtaskPath,
    SubtaskRequest,
)
from uavhitch.planning.registry import PLANNERS, get_planner, resolve_planner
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
    "PassageTimes",
    "PathLeg",
    "PathResult",
    "Planner",
    "PlannerOptions",
    "PlannerSpec",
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
    "passage_times",
    "plan_cabps",
    "plan_cbs",
    "plan_direct",
    "plan_each",
    "plan_single_hop",
    "plan_tours",
    "read_orlib_rcsp",
    "resolve_planner",
    "search_subtask",
]
