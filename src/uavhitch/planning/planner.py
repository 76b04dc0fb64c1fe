"""The planner interface: subtask requests, outcomes, options and the one signature.

A planner is a callable ``planner(space, requests, table, *, options, counters)`` that
plans the subtasks of one round of Algorithm 1 and returns one outcome per request, in
the order of ``requests``. It commits the occupancy of every placed path to ``table``.
A :class:`PlannerSpec` names a planner and says how many rides per leg it can use
(what Layer 1 needs to know to allocate for it, ``estimate="planner"`` in
:func:`uavhitch.solve`); the bundled planners are registered as specs in
:data:`uavhitch.planning.PLANNERS`, and a custom planner joins by passing its own spec.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from uavhitch.errors import InvalidInputError
from uavhitch.planning.reservations import ReservationTable
from uavhitch.planning.search import PathLeg, SearchCounters
from uavhitch.planning.space import SearchSpace

__all__ = [
    "Outcome",
    "Planner",
    "PlannerOptions",
    "PlannerSpec",
    "SubtaskFailure",
    "SubtaskPath",
    "SubtaskRequest",
]


@dataclass(frozen=True)
class PlannerOptions:
    """Options of the planners (only CBS reads them today).

    The four ``cbs_*`` switches turn off one improvement of the CBS high level each
    (:mod:`uavhitch.planning.cbs`); CBS stays optimal with any of them off, only
    slower. They exist for ablations (``benchmarks/bench_cbs.py``).
    """

    cbs_time_limit: float = 10.0
    """Seconds per round before CBS gives up (the round's subtasks then fail)."""
    cbs_max_nodes: int = 100_000
    """Conflict-tree nodes per round before CBS gives up."""
    cbs_heuristic: bool = True
    """A* on g + the clique bound h (off: h = 0, best-first on g)."""
    cbs_cardinal: bool = True
    """Branch on a cardinal conflict first (off: the earliest clique, lowest agents)."""
    cbs_bypass: bool = True
    """Adopt a child's path without branching when it costs no more and has fewer
    conflicts."""
    cbs_dedupe: bool = True
    """Drop a child whose constraint set is already in the tree."""

    def __post_init__(self) -> None:
        if not (isinstance(self.cbs_time_limit, (int, float)) and self.cbs_time_limit > 0):
            raise InvalidInputError(f"cbs_time_limit must be > 0 s, got {self.cbs_time_limit!r}")
        if not (isinstance(self.cbs_max_nodes, int) and self.cbs_max_nodes >= 1):
            raise InvalidInputError(
                f"cbs_max_nodes must be an integer >= 1, got {self.cbs_max_nodes!r}"
            )
        for name in ("cbs_heuristic", "cbs_cardinal", "cbs_bypass", "cbs_dedupe"):
            if not isinstance(getattr(self, name), bool):
                raise InvalidInputError(
                    f"{name} must be True or False, got {getattr(self, name)!r}"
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

    def timed(self, seconds: float) -> SubtaskPath:
        """This path with ``seconds`` spent on it (``replace(self, seconds=...)``, which
        costs more than the planning of a straight subtask)."""
        return SubtaskPath(
            self.request,
            self.depot_to,
            self.end,
            self.arrive_package,
            self.legs,
            self.occupancy,
            self.flight,
            seconds,
        )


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


@dataclass(frozen=True)
class PlannerSpec:
    """A planner, its name and its ride limit: how a planner joins :func:`uavhitch.solve`.

    A spec is itself a :class:`Planner` (calling it calls ``plan``).

    Attributes
    ----------
    name
        The name written into the plan (``Plan.planner``) and used on the command line.
    plan
        The planner function (the :class:`Planner` signature).
    max_rides
        Rides per leg the planner can use: ``0`` flies only, ``1`` at most one ride per
        leg, ``None`` unlimited. Layer 1 estimates the passage times with this limit
        when asked to allocate for the planner's own network (``estimate="planner"``).

    Examples
    --------
    >>> from uavhitch.planning import PlannerSpec, plan_cabps
    >>> spec = PlannerSpec("my_cabps", plan_cabps)
    >>> spec.name, spec.max_rides
    ('my_cabps', None)
    """

    name: str
    plan: Planner
    max_rides: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InvalidInputError(f"planner name must be a non-empty string, got {self.name!r}")
        if not callable(self.plan):
            raise InvalidInputError(f"planner {self.name!r}: plan must be callable")
        if self.max_rides is not None and (
            isinstance(self.max_rides, bool)
            or not isinstance(self.max_rides, int)
            or self.max_rides < 0
        ):
            raise InvalidInputError(
                f"planner {self.name!r}: max_rides must be None or an integer >= 0, "
                f"got {self.max_rides!r}"
            )

    def __call__(
        self,
        space: SearchSpace,
        requests: Sequence[SubtaskRequest],
        table: ReservationTable,
        *,
        options: PlannerOptions,
        counters: SearchCounters,
    ) -> list[Outcome]:
        """Plan one round with :attr:`plan`."""
        return self.plan(space, requests, table, options=options, counters=counters)
