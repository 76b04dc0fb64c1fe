"""Subtask requests and outcomes shared by every planner (one signature for all).

A planner is a callable ``planner(space, requests, table, *, options, counters)`` that
plans the subtasks of one round of Algorithm 1 and returns one outcome per request, in
the order of ``requests``. It commits the occupancy of every placed path to ``table``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Protocol

from uavhitch.errors import InvalidInputError, NoPathError
from uavhitch.planning.reservations import ReservationTable
from uavhitch.planning.search import PathLeg, PathResult, SearchCounters, multimodal_search
from uavhitch.planning.space import SearchSpace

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
]


@dataclass(frozen=True)
class PlannerOptions:
    """Options of the planners (only CBS reads them today)."""

    cbs_time_limit: float = 10.0
    """Seconds per round before CBS gives up (the round's subtasks then fail)."""
    cbs_max_nodes: int = 100_000
    """Conflict-tree nodes per round before CBS gives up."""

    def __post_init__(self) -> None:
        if not (isinstance(self.cbs_time_limit, (int, float)) and self.cbs_time_limit > 0):
            raise InvalidInputError(f"cbs_time_limit must be > 0 s, got {self.cbs_time_limit!r}")
        if not (isinstance(self.cbs_max_nodes, int) and self.cbs_max_nodes >= 1):
            raise InvalidInputError(
                f"cbs_max_nodes must be an integer >= 1, got {self.cbs_max_nodes!r}"
            )


@dataclass(frozen=True)
class SubtaskRequest:
    """Subtask ``depot_from`` → ``package`` → ``depot_to`` of UAV ``uav``, from ``start``.

    ``depot_from``/``depot_to`` are depot indices, ``package`` a package index
    (``None``: a reposition). In round-trip mode ``depot_to`` is the allocation's
    suggestion; the planners return to the best depot.
    """

    uav: int
    depot_from: int
    package: int | None
    depot_to: int
    start: float
    round: int = 0


@dataclass(frozen=True)
class SubtaskPath:
    """A placed path for a request."""

    request: SubtaskRequest
    depot_to: int
    end: float
    arrive_package: float
    legs: tuple[PathLeg, ...]
    occupancy: tuple[tuple[int, float, float], ...]
    flight: float
    seconds: float = 0.0


@dataclass(frozen=True)
class SubtaskFailure:
    """A request that could not be served, and why."""

    request: SubtaskRequest
    reason: str
    seconds: float = 0.0


Outcome = SubtaskPath | SubtaskFailure


class Planner(Protocol):
    """The one signature of every planner (see module docstring)."""

    def __call__(
        self,
        space: SearchSpace,
        requests: Sequence[SubtaskRequest],
        table: ReservationTable,
        *,
        options: PlannerOptions,
        counters: SearchCounters,
    ) -> list[Outcome]: ...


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

    d = space.depot_point(request.depot_from)
    depots = list(range(space.n_depots))
    if request.package is None:
        if request.depot_to == request.depot_from:
            return SubtaskPath(request, request.depot_to, request.start, math.nan, (), (), 0.0)
        res = search(d, [[request.depot_to]], request.start, space.flight_budget)
        return _path(request, [res], request.depot_to, math.nan)
    g = space.package_point(request.package)
    if space.budget_mode == "round_trip":
        res = search(d, [[g], depots], request.start, space.flight_budget)
        back = res.stage_ends[-1][0]
        return _path(request, [res], space.depot_point(back), res.stage_ends[0][1])
    out_b, back_b = space.leg_budgets()
    first = search(d, [[g]], request.start, out_b)
    second = search(g, [[request.depot_to]], first.arrival, back_b)
    return _path(request, [first, second], request.depot_to, first.arrival)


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
) -> list[Outcome]:
    """Plan ``requests`` one at a time, in the given (priority) order.

    The per-request loop of the prioritized planners (direct, single-hop, CABPS).
    ``plan_one`` returns the request's path, or returns ``None`` / raises
    :class:`NoPathError` when none fits; the failure's reason is the exception's
    message, or :func:`budget_reason` for ``None``. Each placed path reserves its
    occupancy in ``table`` (line 4 of Algorithm 1) before the next request is planned
    and is never replanned; each outcome carries the wall-clock seconds spent on it.
    """
    out: list[Outcome] = []
    for req in requests:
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
        out.append(replace(path, seconds=time.perf_counter() - t))
    return out
