"""The ride subtasks' joint schedule: a large-neighbourhood search on dedicated UAVs.

At city scale only a few packages need a ride (at 10,000 packages on the full
Coquimbo network, 46 of 9,910 in ``per_leg`` mode), and only their subtasks occupy
interchanges: flight-only subtasks never interact with anything. The makespan of a
congested plan is then the makespan of the ride subtasks' schedule, and the greedy
prioritized schedule of Algorithm 1 (rounds; priority = start time, then UAV) is its
bottleneck: planned alone, one package per UAV from its nearest depots, the 46 ride
subtasks already end at 2,520 s, against Layer 1's lower bound of 1,401 s for the
whole plan.

:func:`schedule_rides` optimises that schedule. Each ride package gets its own UAV,
starting at ``t = 0`` (a UAV's first depot is free); its subtask is planned by the
plan's own planner against the reservations of the others. The schedule is a set of
paths, one per package, that are conflict-free together; a deterministic search
(MAPF-LNS: Li et al., IJCAI 2021) improves it:

* **construct** three prioritized schedules (package index order, longest estimated
  round trip first, shortest first; each package from its nearest-time depots) and
  keep the best;
* **destroy** the package that ends last (or, one time in four, one of the five
  latest) and one to three others, most often among those that share an interchange
  with it;
* **repair** by re-planning them one at a time, in a random order, against the paths
  of all the others, optionally with one of them changed: another pair of depots (out
  of its ``depot_choices`` nearest-time depots each way), one interchange of its
  current path barred (the search then finds its best way around it, which the
  greedy search never tries because the interchange was free when it was planned),
  or its barred interchanges released; a repair is dropped as soon as one package
  ends after the current latest end;
* **accept** a repair when it lowers, lexicographically, (the latest end, the sum of
  squared ends).

The search stops after ``iterations``, or after ``stall`` iterations in a row without an
accepted repair, or at a ``deadline``.

Barring works through the reservation table only (``capacity`` reservations over the
whole horizon), so any planner of the one signature can be used. Every step draws
from ``numpy.random.default_rng(seed)``, so the same inputs and ``iterations`` give
the same schedule; a ``deadline`` makes it depend on the machine's speed.

:func:`uavhitch.feedback.improve_plan` runs this stage before its own search and
builds a whole plan around it (the flight-only packages re-allocated by Layer 1 to
the other UAVs, the ride UAVs' time after their ride filled with flight-only
packages); the plan is kept only when it is better than the first one.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uavhitch.passage import PassageTimes
from uavhitch.planning import (
    PlannerOptions,
    PlannerSpec,
    SearchCounters,
    SearchSpace,
    SubtaskFailure,
    SubtaskPath,
    SubtaskRequest,
)
from uavhitch.planning.reservations import ReservationTable

__all__ = ["RideSchedule", "RideStageReport", "schedule_rides"]

_BARRED = 1e8
"""End of the reservations that bar an interchange (s); a path that boards there after
it is treated as no path."""
_DESTROY = (1, 4)
"""Packages destroyed besides the latest one: ``rng.integers(*_DESTROY)``."""
_MAX_BARRED = 3
"""Interchanges one package may have barred at once."""


@dataclass(frozen=True)
class RideSchedule:
    """The ride subtasks' schedule found by :func:`schedule_rides`.

    Attributes
    ----------
    packages
        The ride packages (indices ``0..M-1``), in the order given.
    paths
        One path per package: its subtask alone on a dedicated UAV from ``t = 0``
        (``request.uav`` is the package's position in ``packages``), conflict-free
        together.
    construction
        The construction the search started from (``"index"``, ``"longest"``,
        ``"shortest"``).
    first_makespan
        The latest end of that construction, seconds.
    iterations
        Destroy-and-repair iterations run.
    accepted
        Iterations whose repair was accepted.
    stopped
        ``"iterations"`` (all run), ``"stalled"`` (``stall`` iterations in a row without
        an accepted repair) or ``"seconds"`` (the deadline).
    """

    packages: tuple[int, ...]
    paths: tuple[SubtaskPath, ...]
    construction: str
    first_makespan: float
    iterations: int
    accepted: int
    stopped: str = "iterations"

    @property
    def makespan(self) -> float:
        """The latest end of the schedule, seconds."""
        return max((p.end for p in self.paths), default=0.0)


@dataclass(frozen=True)
class RideStageReport:
    """What the ride stage of :func:`uavhitch.feedback.improve_plan` did.

    Attributes
    ----------
    status
        ``"applied"`` (its plan was better than the first and the search went on from
        it), ``"not better"`` (its plan was not, and was dropped), ``"skipped"`` (it
        did not run: see ``reason``).
    reason
        Why it was skipped or dropped (``""`` when applied).
    ride_packages
        Packages whose subtask rides a vehicle in the first plan (each got a UAV).
    iterations, accepted, stopped
        Of the ride schedule's search (:class:`RideSchedule`; ``stopped`` is ``""``
        when it did not run).
    ride_makespan_first, ride_makespan
        The latest end of the ride subtasks alone, at the best construction and after
        the search, seconds.
    makespan_before, makespan_after
        The whole plan's makespan before the stage and of the stage's plan (``nan``
        when no plan was built), seconds.
    filled
        Flight-only packages moved onto the ride UAVs after their ride.
    seconds
        Wall-clock seconds spent.
    cp
        What the exact-model search did after the LNS
        (:class:`uavhitch.rides_cp.RideCpReport` as a dict; ``None`` when it did not
        run: ``ride_cp = 0``).
    """

    status: str
    reason: str
    ride_packages: int
    iterations: int = 0
    accepted: int = 0
    stopped: str = ""
    ride_makespan_first: float = math.nan
    ride_makespan: float = math.nan
    makespan_before: float = math.nan
    makespan_after: float = math.nan
    filled: int = 0
    seconds: float = 0.0
    cp: dict[str, float | int | str | None] | None = None

    def to_dict(self) -> dict[str, object]:
        """The report as a JSON-ready dict (``None`` for numbers not computed)."""

        def num(x: float) -> float | None:
            return None if math.isnan(x) else x

        return {
            "status": self.status,
            "reason": self.reason,
            "ride_packages": self.ride_packages,
            "iterations": self.iterations,
            "accepted": self.accepted,
            "stopped": self.stopped,
            "ride_makespan_first_s": num(self.ride_makespan_first),
            "ride_makespan_s": num(self.ride_makespan),
            "makespan_before_s": num(self.makespan_before),
            "makespan_after_s": num(self.makespan_after),
            "filled": self.filled,
            "seconds": self.seconds,
            "cp": self.cp,
        }


class _Rides:
    """The search state: every ride package's depots, barred interchanges and path."""

    def __init__(
        self,
        space: SearchSpace,
        packages: Sequence[int],
        times: PassageTimes,
        planner: PlannerSpec,
        options: PlannerOptions,
        counters: SearchCounters,
        depot_choices: int,
    ) -> None:
        self.space, self.planner = space, planner
        self.options, self.counters = options, counters
        self.packages = list(packages)
        dg, gd = np.asarray(times.dg), np.asarray(times.gd)
        self.outs: list[list[int]] = []
        self.backs: list[list[int]] = []
        for g in self.packages:
            col, row = dg[:, g], gd[g, :]
            out = [int(d) for d in np.argsort(col, kind="stable") if math.isfinite(col[d])]
            back = [int(d) for d in np.argsort(row, kind="stable") if math.isfinite(row[d])]
            # no finite estimate: the nearest depot by index order, the planner decides
            self.outs.append(out[:depot_choices] or [0])
            self.backs.append(back[:depot_choices] or [0])
        self.estimate = np.asarray(
            [dg[self.outs[a][0], g] + gd[g, self.backs[a][0]] for a, g in enumerate(packages)],
            dtype=float,
        )

    def plan(
        self, a: int, choice: tuple[int, int], barred: frozenset[int], table: ReservationTable
    ) -> SubtaskPath | None:
        """Plan package ``a`` against ``table`` and reserve its path there (``None``: none)."""
        req = SubtaskRequest(
            a, self.outs[a][choice[0]], self.packages[a], self.backs[a][choice[1]], 0.0, 0
        )
        work = table
        if barred:
            work = table.copy()
            for i in sorted(barred):
                for _ in range(table.capacity):
                    work.add(i, 0.0, _BARRED, strict=False)
        (out,) = self.planner(self.space, [req], work, options=self.options, counters=self.counters)
        if isinstance(out, SubtaskFailure) or not out.end < _BARRED:
            return None
        if barred:
            table.add_all(out.occupancy)
        return out

    def table(self, paths: Sequence[SubtaskPath | None], skip: set[int]) -> ReservationTable:
        table = ReservationTable(self.space.n_interchanges, self.space.capacity)
        for a, p in enumerate(paths):
            if a not in skip and p is not None:
                for i, s, e in p.occupancy:
                    table.add(i, s, e, strict=False)  # conflict-free together
        return table


def _key(paths: Sequence[SubtaskPath]) -> tuple[float, float]:
    ends = np.asarray([p.end for p in paths], dtype=float)
    return float(ends.max(initial=0.0)), float(np.square(ends).sum())


def _better(a: tuple[float, float], b: tuple[float, float]) -> bool:
    if a[0] < b[0] - 1e-9 * max(1.0, b[0]):
        return True
    if a[0] > b[0] + 1e-9 * max(1.0, b[0]):
        return False
    return a[1] < b[1] - 1e-9 * max(1.0, b[1])


def schedule_rides(
    space: SearchSpace,
    packages: Sequence[int],
    times: PassageTimes,
    *,
    planner: PlannerSpec,
    options: PlannerOptions | None = None,
    counters: SearchCounters | None = None,
    iterations: int = 1000,
    stall: int | None = None,
    deadline: float = math.inf,
    depot_choices: int = 5,
    seed: int = 0,
) -> RideSchedule | None:
    """The joint schedule of ``packages``' subtasks, each on its own UAV from ``t = 0``.

    Parameters
    ----------
    space
        The search space.
    packages
        Package indices ``0..M-1`` (distinct).
    times
        Layer 1's passage times (they choose and rank each package's depots).
    planner
        The planner that plans every subtask (the plan's own).
    options, counters
        Planner options; search counters to add to.
    iterations
        Destroy-and-repair iterations (deterministic for a given number).
    stall
        Stop after this many iterations in a row without an accepted repair (``None``:
        never).
    deadline
        Optional :func:`time.perf_counter` instant after which no iteration starts.
    depot_choices
        Depots each way a package may use (its nearest by estimated time).
    seed
        Seed of the search's random choices.

    Returns
    -------
    RideSchedule or None
        ``None`` when some package has no path in any construction (the caller keeps
        its plan).
    """
    options = options or PlannerOptions()
    counters = counters if counters is not None else SearchCounters()
    state = _Rides(space, packages, times, planner, options, counters, depot_choices)
    n = len(state.packages)
    choice = [(0, 0)] * n
    barred = [frozenset[int]()] * n
    best: tuple[tuple[float, float], list[SubtaskPath], str] | None = None
    constructions = {
        "index": list(range(n)),
        "longest": sorted(range(n), key=lambda a: (-state.estimate[a], a)),
        "shortest": sorted(range(n), key=lambda a: (state.estimate[a], a)),
    }
    for name, order in constructions.items():
        table = ReservationTable(space.n_interchanges, space.capacity)
        got: list[SubtaskPath | None] = [None] * n
        for a in order:
            got[a] = state.plan(a, choice[a], barred[a], table)
            if got[a] is None:
                break
        if any(p is None for p in got):
            continue
        placed = [p for p in got if p is not None]
        key = _key(placed)
        if best is None or _better(key, best[0]):
            best = (key, placed, name)
    if best is None:
        return None
    cur, paths, construction = best
    first_makespan = cur[0]
    rng = np.random.default_rng(seed)
    accepted = it = last = 0
    stopped = "iterations"
    while it < iterations and n > 0:
        if time.perf_counter() >= deadline:
            stopped = "seconds"
            break
        if stall is not None and it - last >= stall:
            stopped = "stalled"
            break
        it += 1
        ends = np.asarray([p.end for p in paths], dtype=float)
        latest = np.lexsort((np.arange(n), -ends))
        worst = int(latest[0]) if rng.random() < 0.75 else int(rng.choice(latest[:5]))
        mine = {i for i, _, _ in paths[worst].occupancy}
        sharing = [
            a for a in range(n) if a != worst and any(i in mine for i, _, _ in paths[a].occupancy)
        ]
        pool = sharing if sharing and rng.random() < 0.8 else [a for a in range(n) if a != worst]
        k = min(int(rng.integers(*_DESTROY)), len(pool))
        chosen = [worst]
        if k:
            chosen += [int(x) for x in rng.choice(pool, size=k, replace=False)]
        new_choice, new_barred = list(choice), list(barred)
        r = rng.random()
        a = int(rng.choice(chosen))
        if r < 0.3:
            new_choice[a] = (
                int(rng.integers(len(state.outs[a]))),
                int(rng.integers(len(state.backs[a]))),
            )
        elif r < 0.5:
            used = sorted({i for i, _, _ in paths[a].occupancy})
            if used and len(barred[a]) < _MAX_BARRED:
                new_barred[a] = barred[a] | {int(rng.choice(used))}
        elif r < 0.6:
            new_barred[a] = frozenset()
        table = state.table(paths, set(chosen))
        new = list(paths)
        ok = True
        for b in rng.permutation(chosen).tolist():
            p = state.plan(int(b), new_choice[b], new_barred[b], table)
            if p is None or p.end > cur[0] * (1 + 1e-9) + 1e-9:
                ok = False  # no path, or a later end than the latest: no better
                break
            new[b] = p
        if not ok:
            continue
        key = _key(new)
        if _better(key, cur):
            cur, paths, choice, barred = key, new, new_choice, new_barred
            accepted += 1
            last = it
    return RideSchedule(
        packages=tuple(state.packages),
        paths=tuple(paths),
        construction=construction,
        first_makespan=first_makespan,
        iterations=it,
        accepted=accepted,
        stopped=stopped,
    )
