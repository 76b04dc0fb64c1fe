"""The ride subtasks' joint schedule as a flexible job shop, optimised by CP-SAT.

:func:`uavhitch.rides.schedule_rides` finds a good schedule of the ride subtasks by a
large-neighbourhood search; :func:`optimise_rides` takes such a schedule and searches
an exact model of the same problem over a set of candidate ways per package.

What limits the schedule
------------------------
Each ride package has a UAV of its own from ``t = 0`` (a UAV's first depot is free).
Its subtask is a chain of *stages* (``per_leg``: the out leg depot → package and the
back leg package → depot, each within ``T̄/2`` of flight; ``round_trip``: one stage).
A stage follows one *way*: the legs the planner found, fixed in space and in flight
(the budget is the way's own: holds and rides use no flight). In time a way is a chain
of boardings: boarding ``k`` at interchange ``i_k`` occupies it for ``w_k`` (plan rule
6; at most C̄ at once, rule 8) and can start no sooner than ``lag_k`` after boarding
``k - 1`` (or after the stage starts), ``lag_k`` the way's own flights and vehicle times;
after the last boarding the way takes ``tail`` to its end. A UAV may hold before any
boarding for as long as it likes (rule 5: a hold occupies nothing), so every later start
is allowed. The makespan of the ride subtasks is the latest stage end.

That is a flexible job shop with alternative routings and minimum time lags; the model
(OR-Tools CP-SAT):

* per package and stage, one Boolean per candidate way, exactly one true;
* per boarding of a way, an optional interval (size ``w``, present with the way) on its
  interchange: ``NoOverlap`` per interchange (``add_cumulative`` with C̄ > 1);
* the lags as enforced linear constraints; the back leg starts when the out leg ends;
* minimise the latest end.

Times are integer seconds, every duration and lag rounded *up* (the rounding rule): an
integer schedule is then a schedule of the real problem, and the real times are
recomputed from its order (:func:`_replay`: each boarding, in the order of the integer
starts, at its earliest free slot after its lag), which ends no later.

The candidate ways of a package come from the plan's own planner on an empty
reservation table, from its ``depot_choices`` nearest-time depots each way, with no
interchange barred and then with each interchange of those ways barred in turn (the
search's best way around it), its way in the given schedule, and (``per_leg``,
``every_interchange``, the default) its fastest single-ride way through *every*
interchange on each leg (:func:`_single_ride_ways`: from or to the depot nearest that
interchange; the planner's ways only ever go through a few, and a queue at those is
what the schedule must get around); a way dominated by
another with the same boardings (no lag and no tail shorter) is dropped, and so is a
way that cannot end before the given schedule's makespan even with the other stage at
its fastest. CP-SAT is started from the given schedule (``add_hint``, its order replayed
on the integer times).

The search is deterministic: one thread (CP-SAT's large-neighbourhood subsolvers
interleaved, ``interleave_search``), a fixed ``random_seed`` and a limit on its
*deterministic* time (``effort``); only an explicit ``deadline`` makes it depend on the
machine. The schedule is returned only when its latest end is strictly earlier than the
given one's, and its paths are checked conflict-free on a strict reservation table.

A large-neighbourhood search around the exact model (``lns``, off by default)
---------------------------------------------------------------------------------
CP-SAT's own one-thread search spends most of its time on the whole model. With
``lns > 0``, :func:`_lns` then improves the integer schedule (CP-SAT's, or the given
one's replayed when ``effort`` is 0) step by step: a step frees a few packages (one
that ends last, drawn among the latest, and the others that board most often at an
interchange one of its candidate ways uses, with random ties), keeps every other
package on its way and in its order at each interchange (its times free, the lags
and the NoOverlap as before), and solves that sub-model with CP-SAT (one thread,
``_LNS_STEP`` units of deterministic time, started from the current schedule). Its
objective is lexicographic, the latest end first, then the sum of the packages'
ends (one packages' worth of horizon per second of makespan), so that a step may
also make room without lowering the makespan yet. A step is kept when it is no
worse in that order. The search stops when the steps' deterministic times add up
to ``lns``, after ``_LNS_STALL`` steps in a row without a strictly better schedule,
when a step that frees every package is solved to optimality, or at the
``deadline``; every draw comes from
``numpy.random.default_rng(seed)``, so it is deterministic too.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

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
from uavhitch.planning.search import PathLeg, budget_limit
from uavhitch.rides import _BARRED, RideSchedule

__all__ = ["RideCpReport", "optimise_rides"]

_EPS = 1e-9
_LNS_STEP = 0.3
"""CP-SAT's deterministic time per step of :func:`_lns`."""
_LNS_FREE = (4, 8)
"""Packages freed per step of :func:`_lns`: ``rng.integers(_LNS_FREE[0], _LNS_FREE[1] + 1)``."""
_LNS_CRITICAL = 0.7
"""Probability that a step's first package is one that ends last (otherwise one of the
eight latest)."""
_LNS_STALL = 100
"""Steps in a row without a strictly better schedule after which :func:`_lns` stops."""


def _up(x: float) -> int:
    """Seconds rounded up to an integer, strictly above ``x`` when ``x`` is one."""
    return math.ceil(x + 1e-6)


@dataclass(frozen=True)
class RideCpReport:
    """What :func:`optimise_rides` did.

    Attributes
    ----------
    status
        ``"improved"`` (a strictly earlier schedule), ``"no better"`` (CP-SAT found
        none), or ``"skipped"`` (nothing to schedule).
    ways
        Candidate ways in the model (all packages and stages).
    solver_status
        CP-SAT's status name (``"OPTIMAL"``: optimal over these candidate ways only).
    makespan_before, makespan_after
        The latest end of the given schedule and of the returned one, seconds.
    model_bound
        CP-SAT's bound on the model's optimum, seconds: a bound over the candidate ways
        only, not on every plan.
    deterministic_time
        CP-SAT's deterministic time spent (the whole model's solve and every step of
        the large-neighbourhood search).
    lns_steps, lns_kept
        Steps of the large-neighbourhood search around the model, and those kept
        (``lns``; 0 when off).
    lns_before
        The integer schedule's latest end when that search started, seconds (the
        rounded-up model's, NaN when off).
    seconds
        Wall-clock seconds spent (candidates, model, solve, rebuild).
    """

    status: str
    ways: int = 0
    solver_status: str = ""
    makespan_before: float = math.nan
    makespan_after: float = math.nan
    model_bound: float = math.nan
    deterministic_time: float = 0.0
    seconds: float = 0.0
    lns_steps: int = 0
    lns_kept: int = 0
    lns_before: float = math.nan

    def to_dict(self) -> dict[str, float | int | str | None]:
        """The report as a JSON-ready dict (``None`` for numbers not computed)."""

        def num(x: float) -> float | None:
            return None if math.isnan(x) else x

        return {
            "status": self.status,
            "ways": self.ways,
            "solver_status": self.solver_status,
            "makespan_before_s": num(self.makespan_before),
            "makespan_after_s": num(self.makespan_after),
            "model_bound_s": num(self.model_bound),
            "deterministic_time": self.deterministic_time,
            "seconds": self.seconds,
            **(
                {
                    "lns_steps": self.lns_steps,
                    "lns_kept": self.lns_kept,
                    "lns_before_s": num(self.lns_before),
                }
                if self.lns_steps
                else {}
            ),
        }


@dataclass(frozen=True)
class _Way:
    """One stage's way: the planner's legs without holds, as a chain of boardings."""

    legs: tuple[PathLeg, ...]  # as planned, from ``t0``, holds removed
    t0: float
    depot_from: int  # where the way starts (-1: the package)
    depot_to: int  # where it ends (-1: the package)
    boards: tuple[tuple[int, float, float], ...]  # (interchange, occupancy, lag)
    tail: float
    flight: float

    @property
    def key(self) -> tuple[object, ...]:
        return tuple((i, w) for i, w, _ in self.boards)

    @property
    def duration(self) -> float:
        return sum(lag for _, _, lag in self.boards) + self.tail


def _way(legs: Sequence[PathLeg], t0: float, depot_from: int, depot_to: int) -> _Way:
    """The way of ``legs`` (a stage starting at ``t0``), holds taken out."""
    t = ref = t0
    flat: list[PathLeg] = []
    boards: list[tuple[int, float, float]] = []
    flight = 0.0
    for leg in legs:
        if leg.kind == "hold":
            continue
        if leg.kind == "fly":
            d = leg.end - leg.begin
            flat.append(replace(leg, begin=t, end=t + d))
            t += d
            flight += d
            continue
        w = leg.depart - leg.board
        ride = leg.end - leg.depart
        flat.append(replace(leg, begin=t, end=t + w + ride, board=t, depart=t + w))
        boards.append((leg.a, w, t - ref))
        ref = t
        t += w + ride
    return _Way(tuple(flat), t0, depot_from, depot_to, tuple(boards), t - ref, flight)


def _stages(space: SearchSpace, path: SubtaskPath) -> list[_Way]:
    """The path's stages as ways: per leg (``per_leg``) or the whole round trip."""
    req = path.request
    if space.budget_mode != "per_leg" or req.package is None:
        return [_way(path.legs, req.start, req.depot_from, path.depot_to)]
    g = space.n_interchanges + space.package_point(req.package)
    cut = next(
        (k + 1 for k, leg in enumerate(path.legs) if leg.kind != "hold" and leg.b == g),
        len(path.legs),
    )
    return [
        _way(path.legs[:cut], req.start, req.depot_from, -1),
        _way(path.legs[cut:], path.arrive_package, -1, path.depot_to),
    ]


def _arrival(space: SearchSpace, path: SubtaskPath, legs: Sequence[PathLeg]) -> float:
    """When ``legs`` first reach the path's package."""
    assert path.request.package is not None
    g = space.n_interchanges + space.package_point(path.request.package)
    return next(leg.end for leg in legs if leg.kind != "hold" and leg.b == g)


class _Candidates:
    """Every package's candidate ways per stage (module docstring)."""

    def __init__(
        self,
        space: SearchSpace,
        schedule: RideSchedule,
        times: PassageTimes,
        planner: PlannerSpec,
        options: PlannerOptions,
        counters: SearchCounters,
        depot_choices: int,
        every_interchange: bool,
    ) -> None:
        self.space, self.planner, self.options, self.counters = space, planner, options, counters
        dg, gd = np.asarray(times.dg), np.asarray(times.gd)
        limit = schedule.makespan
        self.ways: list[list[list[_Way]]] = []
        for path in schedule.paths:
            g = path.request.package
            assert g is not None
            col, row = dg[:, g], gd[g, :]
            outs = [int(d) for d in np.argsort(col, kind="stable") if math.isfinite(col[d])]
            backs = [int(d) for d in np.argsort(row, kind="stable") if math.isfinite(row[d])]
            pairs = list(zip(outs[:depot_choices], backs[:depot_choices], strict=False))
            own = _stages(space, path)
            found: list[list[_Way]] = [[w] for w in own]
            used: set[int] = set()
            for bar in [frozenset[int](), None]:
                sets = [bar] if bar is not None else [frozenset({i}) for i in sorted(used)]
                for barred in sets:
                    for d, d2 in pairs:
                        p = self._plan(d, g, d2, barred)
                        if p is None:
                            continue
                        if not barred:
                            used |= {i for i, _, _ in p.occupancy}
                        for s, w in enumerate(_stages(space, p)):
                            found[s].append(w)
            if every_interchange and len(found) == 2:
                for s, ws in enumerate(_single_ride_ways(space, g)):
                    found[s].extend(ws)
            fastest = [min(w.duration for w in ws) for ws in found]
            rest = sum(fastest)
            kept: list[list[_Way]] = []
            for s, ws in enumerate(found):
                budget = limit - (rest - fastest[s]) + _EPS * max(1.0, limit)
                kept.append(_prune(ws, budget))
            self.ways.append(kept)

    def _plan(self, d: int, g: int, d2: int, barred: frozenset[int]) -> SubtaskPath | None:
        space = self.space
        table = ReservationTable(space.n_interchanges, space.capacity)
        for i in sorted(barred):
            for _ in range(space.capacity):
                table.add(i, 0.0, _BARRED, strict=False)
        req = SubtaskRequest(0, d, g, d2, 0.0, 0)
        (out,) = self.planner(space, [req], table, options=self.options, counters=self.counters)
        if isinstance(out, SubtaskFailure) or not out.end < _BARRED:
            return None
        return out


def _single_ride_ways(space: SearchSpace, g: int) -> tuple[list[_Way], list[_Way]]:
    """Package ``g``'s fastest single-ride way through every interchange, per leg
    (``per_leg`` mode; module docstring, ``every_interchange``).

    Out leg through ``i``: from the depot nearest to ``i`` in flight (the earliest at
    ``i`` and the most flight left), at ``i`` the ride edge (the space's fastest ride
    to each stop ``k``) after which the flight ``k -> g`` fits the leg's budget and
    that reaches ``g`` first. Back leg through ``i``: straight from ``g`` to ``i``,
    the ride edge whose stop ``k`` then reaches its nearest depot first within the
    budget. One way per interchange and wait (the fastest); every number is the
    search's own (flights from the space's matrices, the edge's wait and vehicle
    time), so the planner's exact search finds each of them, or a faster one, on an
    empty table.
    """
    n_i, n_k = space.n_interchanges, space.n_depots
    if not n_i or not n_k or not space.ride_from.size:
        return [], []
    limit = budget_limit(space.leg_budgets()[0])
    pg = space.package_point(g)
    fly_g = space.fly_pi[pg]
    near = space.fly_pi[:n_k].argmin(axis=0)  # per interchange, the nearest depot
    near_t = space.fly_pi[near, np.arange(n_i)]
    e_from, e_to = space.ride_from, space.ride_to
    e_wait, e_dt, e_route = space.ride_wait, space.ride_dt, space.ride_route
    node_g = n_i + pg

    def best(before: np.ndarray, after: np.ndarray) -> dict[tuple[int, float], int]:
        ok = before + after <= limit
        total = e_wait + e_dt + after
        pick: dict[tuple[int, float], int] = {}
        for e in np.flatnonzero(ok).tolist():
            key = (int(e_from[e]), float(e_wait[e]))
            if key not in pick or total[e] < total[pick[key]]:
                pick[key] = e
        return pick

    def legs(a: int, b: int, e: int, t: float) -> list[PathLeg]:
        i, k = int(e_from[e]), int(e_to[e])
        f1 = _flight(space, PathLeg("fly", a, i, 0.0, 0.0))
        f2 = _flight(space, PathLeg("fly", k, b, 0.0, 0.0))
        w, dt = float(e_wait[e]), float(e_dt[e])
        t1 = t + f1
        t2 = (t1 + w) + dt
        return [
            PathLeg("fly", a, i, t, t1),
            PathLeg("ride", i, k, t1, t2, route=int(e_route[e]), board=t1, depart=t1 + w),
            PathLeg("fly", k, b, t2, t2 + f2),
        ]

    outs, backs = [], []
    for key, e in sorted(best(near_t[e_from], fly_g[e_to]).items()):
        d = int(near[key[0]])
        outs.append(_way(legs(n_i + space.depot_point(d), node_g, e, 0.0), 0.0, d, -1))
    for _, e in sorted(best(fly_g[e_from], near_t[e_to]).items()):
        d = int(near[int(e_to[e])])
        backs.append(_way(legs(node_g, n_i + space.depot_point(d), e, 0.0), 0.0, -1, d))
    return outs, backs


def _prune(ways: Sequence[_Way], budget: float) -> list[_Way]:
    """The first way (the schedule's own) and every other one that no earlier-listed
    or better way dominates, within ``budget`` of duration."""
    kept: list[_Way] = []
    for n, w in enumerate(ways):
        if n and w.duration > budget:
            continue
        dominated = any(
            v.key == w.key
            and v.tail <= w.tail
            and all(b[2] <= a[2] for a, b in zip(w.boards, v.boards, strict=True))
            for v in kept
        )
        if n and dominated:
            continue
        kept.append(w)
    return kept


def _flight(space: SearchSpace, leg: PathLeg) -> float:
    """A flight leg's duration, from the matrices the search reads (interchanges
    ``0..I-1``, point ``p`` as ``I + p``)."""
    n_i = space.n_interchanges
    a, b = leg.a, leg.b
    if a < n_i and b < n_i:
        return float(space.fly_ii[a, b])
    if a >= n_i and b < n_i:
        return float(space.fly_pi[a - n_i, b])
    if a < n_i:
        return float(space.fly_pi[b - n_i, a])
    return float(space.fly_point(a - n_i, b - n_i))


def _order(boards: Sequence[Sequence[Sequence[float]]]) -> list[tuple[int, int, int]]:
    """Every boarding ``(package, stage, k)`` in the order of the times ``boards``."""
    return [
        (a, s, k)
        for _, a, s, k in sorted(
            (t, a, s, k)
            for a, per in enumerate(boards)
            for s, ts in enumerate(per)
            for k, t in enumerate(ts)
        )
    ]


def _replay_rounded(
    space: SearchSpace,
    ways: Sequence[Sequence[_Way]],
    boards: Sequence[Sequence[Sequence[float]]],
) -> tuple[list[list[list[float]]], list[list[float]]]:
    """Integer boarding times of ``ways`` (per package, per stage) in the order of
    ``boards``: each boarding, in that order, at the earliest time after its lag at which
    its interchange has a free slot, every duration and lag rounded up (the model's
    numbers: a point CP-SAT accepts as its hint). Returns those times and the stage ends."""
    new = [[[math.nan] * len(w.boards) for w in per] for per in ways]
    ends: list[list[float]] = [[math.nan] * len(per) for per in ways]
    table = ReservationTable(space.n_interchanges, space.capacity)

    def close(a: int, s: int) -> None:
        # the ends of stage s and of the boarding-less stages after it
        while s < len(ways[a]):
            w = ways[a][s]
            base = new[a][s][-1] if w.boards else (0.0 if s == 0 else ends[a][s - 1])
            ends[a][s] = base + _up(w.tail)
            s += 1
            if s < len(ways[a]) and ways[a][s].boards:
                return

    for a in range(len(ways)):
        if not ways[a][0].boards:
            close(a, 0)
    for a, s, k in _order(boards):
        i, occ, lag = ways[a][s].boards[k]
        prev = (0.0 if s == 0 else ends[a][s - 1]) if k == 0 else new[a][s][k - 1]
        t = prev + _up(lag)
        if occ > 0:
            t = table.earliest_start(i, t, _up(occ))
            table.add(i, t, t + _up(occ))
        new[a][s][k] = t
        if k == len(ways[a][s].boards) - 1:
            close(a, s)
    return new, ends


def _replay(
    space: SearchSpace,
    ways: Sequence[Sequence[_Way]],
    boards: Sequence[Sequence[Sequence[float]]],
) -> list[tuple[list[PathLeg], float]]:
    """Every package's legs and end: ``ways`` replayed in the order of ``boards`` (a
    schedule of them), each boarding at the earliest time after its arrival at which its
    interchange has a free slot; holds where a boarding comes after the arrival.

    Every number is computed as the planner's search computes it (flights from the
    space's flight matrices, a ride's wait and vehicle time from its ride edge), so that
    the planner, given the others' paths, finds these ways again bit for bit.

    When ``boards`` are the starts of a schedule of the rounded-up model, every boarding
    comes no later than there (by induction in that order: its arrival comes no later,
    and the occupancy placed before it, each interval no later, covers no more of its
    slot there), so every stage ends no later.
    """
    edges = {
        (int(r), int(i), int(k)): (float(w), float(dt))
        for r, i, k, w, dt in zip(
            space.ride_route,
            space.ride_from,
            space.ride_to,
            space.ride_wait,
            space.ride_dt,
            strict=True,
        )
    }
    legs: list[list[PathLeg]] = [[] for _ in ways]
    cursor = [[0, 0] for _ in ways]  # (stage, next leg) per package
    clock = [0.0] * len(ways)
    table = ReservationTable(space.n_interchanges, space.capacity)

    def advance(a: int) -> PathLeg | None:
        # fly on to the next ride (returned, not taken) or to the end of the last stage
        s, n = cursor[a]
        while s < len(ways[a]):
            w = ways[a][s]
            while n < len(w.legs):
                leg = w.legs[n]
                if leg.kind == "ride":
                    cursor[a] = [s, n]
                    return leg
                end = clock[a] + _flight(space, leg)
                legs[a].append(replace(leg, begin=clock[a], end=end))
                clock[a] = end
                n += 1
            s, n = s + 1, 0
        cursor[a] = [s, n]
        return None

    for a in range(len(ways)):
        advance(a)
    for a, _, _ in _order(boards):
        leg = advance(a)
        assert leg is not None  # the order has one entry per ride
        t = clock[a]
        w, ride = edges.get(
            (leg.route, leg.a, leg.b), (leg.depart - leg.board, leg.end - leg.depart)
        )
        tb = table.earliest_start(leg.a, t, w) if w > 0 else t
        if w > 0:
            table.add(leg.a, tb, tb + w)
        if tb > t:
            legs[a].append(PathLeg("hold", leg.a, leg.a, t, tb))
        end = tb + w + ride  # as the search adds them: (board + wait) + vehicle time
        legs[a].append(replace(leg, begin=tb, end=end, board=tb, depart=tb + w))
        clock[a] = end
        cursor[a][1] += 1
    for a in range(len(ways)):
        advance(a)
    return [(legs[a], clock[a]) for a in range(len(ways))]


_IntWay = tuple[tuple[tuple[int, int, int], ...], int]
"""A way on the model's integer seconds: ``((interchange, occupancy, lag), ...), tail``."""


def _integer_ways(ways: Sequence[Sequence[Sequence[_Way]]]) -> list[list[list[_IntWay]]]:
    """Every candidate way on the model's integer seconds (each number rounded up)."""
    return [
        [
            [(tuple((i, _up(occ), _up(lag)) for i, occ, lag in w.boards), _up(w.tail)) for w in ws]
            for ws in pk
        ]
        for pk in ways
    ]


def _int_stage_ends(
    data: Sequence[Sequence[Sequence[_IntWay]]],
    sel: Sequence[Sequence[int]],
    boards: Sequence[Sequence[Sequence[int]]],
) -> list[list[int]]:
    """Every stage's end in the integer schedule ``(sel, boards)``."""
    out = []
    for a, pk in enumerate(data):
        ends, e = [], 0
        for s, ws in enumerate(pk):
            bs, tail = ws[sel[a][s]]
            e = (boards[a][s][-1] if bs else e) + tail
            ends.append(e)
        out.append(ends)
    return out


def _int_ends(
    data: Sequence[Sequence[Sequence[_IntWay]]],
    sel: Sequence[Sequence[int]],
    boards: Sequence[Sequence[Sequence[int]]],
) -> list[int]:
    """Every package's end in the integer schedule ``(sel, boards)``."""
    return [e[-1] for e in _int_stage_ends(data, sel, boards)]


def _lns(
    data: Sequence[Sequence[Sequence[_IntWay]]],
    capacity: int,
    sel: list[list[int]],
    boards: list[list[list[int]]],
    *,
    effort: float,
    seed: int,
    deadline: float = math.inf,
    stall_limit: int = _LNS_STALL,
) -> tuple[list[list[int]], list[list[list[int]]], int, int, float]:
    """A large-neighbourhood search over the integer model from the schedule ``(sel,
    boards)`` (module docstring): the schedule it ends with (never worse in (latest
    end, sum of ends)), its steps, the steps kept, and CP-SAT's deterministic time.
    ``stall_limit``: steps in a row without a strictly better schedule before it stops."""
    from ortools.sat.python import cp_model

    rng = np.random.default_rng(seed)
    n = len(data)
    reach = [{i for ws in pk for bs, _ in ws for i, _, _ in bs} for pk in data]
    ends = _int_ends(data, sel, boards)
    key = (max(ends), sum(ends))
    spent = 0.0
    steps = kept = stall = 0
    while spent < effort - _EPS and stall < stall_limit and time.perf_counter() < deadline:
        steps += 1
        stall += 1
        order = sorted(range(n), key=lambda a: (-ends[a], a))
        latest = [a for a in order if ends[a] == key[0]]
        if rng.random() < _LNS_CRITICAL:
            c = latest[int(rng.integers(len(latest)))]
        else:
            c = order[int(rng.integers(min(8, n)))]
        size = int(rng.integers(_LNS_FREE[0], _LNS_FREE[1] + 1))
        near = []
        for b in range(n):
            if b == c:
                continue
            shared = sum(
                1 for s, ws in enumerate(data[b]) for i, _, _ in ws[sel[b][s]][0] if i in reach[c]
            )
            near.append((-(shared + 2 * rng.random()), b))
        near.sort()
        free = {c} | {b for _, b in near[: size - 1]}
        horizon = key[0]
        stage_ends = _int_stage_ends(data, sel, boards)
        m = cp_model.CpModel()
        makespan = m.new_int_var(0, horizon, "makespan")
        m.add_hint(makespan, key[0])
        intervals: dict[int, list[cp_model.IntervalVar]] = {}
        chains: dict[int, list[tuple[int, int, int, int, cp_model.IntVar]]] = {}
        xs_of: dict[tuple[int, int], list[cp_model.IntVar]] = {}
        vs_of: dict[tuple[int, int, int], list[cp_model.IntVar]] = {}
        pkg_ends = []
        for a, pk in enumerate(data):
            prev_end: cp_model.IntVar | int = 0
            for s, ws in enumerate(pk):
                end = m.new_int_var(0, horizon, f"end_{a}_{s}")
                m.add_hint(end, stage_ends[a][s])
                options = range(len(ws)) if a in free else (sel[a][s],)
                xs = []
                for w in options:
                    bs, tail = ws[w]
                    x = None
                    if a in free:
                        x = m.new_bool_var(f"x_{a}_{s}_{w}")
                        m.add_hint(x, w == sel[a][s])
                        xs.append(x)
                    prev: cp_model.IntVar | int = prev_end
                    vs = []
                    for k, (i, occ, lag) in enumerate(bs):
                        v = m.new_int_var(0, horizon, f"b_{a}_{s}_{w}_{k}")
                        if w == sel[a][s]:
                            m.add_hint(v, boards[a][s][k])
                        ct = m.add(v >= prev + lag)
                        if x is not None:
                            ct.only_enforce_if(x)
                        if occ > 0:
                            if x is not None:
                                iv = m.new_optional_fixed_size_interval_var(v, occ, x, "")
                            else:  # kept: its order at the interchange too
                                iv = m.new_fixed_size_interval_var(v, occ, "")
                                chains.setdefault(i, []).append((boards[a][s][k], a, s, k, v))
                            intervals.setdefault(i, []).append(iv)
                        vs.append(v)
                        prev = v
                    ct = m.add(end >= prev + tail)
                    if x is not None:
                        ct.only_enforce_if(x)
                    vs_of[a, s, w] = vs
                if xs:
                    m.add_exactly_one(xs)
                    xs_of[a, s] = xs
                prev_end = end
            m.add(makespan >= prev_end)
            pkg_ends.append(prev_end)
        for i in sorted(chains):
            chain = sorted(chains[i], key=lambda e: e[:4])
            for p, q in itertools.pairwise(chain):
                m.add(q[4] >= p[4])
        for i in sorted(intervals):
            if capacity == 1:
                m.add_no_overlap(intervals[i])
            else:
                m.add_cumulative(intervals[i], [1] * len(intervals[i]), capacity)
        # lexicographic: the latest end, then the sum of ends (at most n * horizon)
        m.minimize(makespan * (n * horizon + 1) + sum(pkg_ends))
        solver = cp_model.CpSolver()
        prm = solver.parameters
        prm.num_workers = 1
        prm.random_seed = int(rng.integers(1 << 30))
        prm.max_deterministic_time = max(_EPS, min(_LNS_STEP, effort - spent))
        if math.isfinite(deadline):
            prm.max_time_in_seconds = max(0.0, deadline - time.perf_counter())
        status = solver.solve(m)
        spent += float(solver.deterministic_time)
        name = solver.status_name(status)
        if name not in {"OPTIMAL", "FEASIBLE"}:
            continue
        new_sel = [
            [
                next(w for w, x in enumerate(xs_of[a, s]) if solver.value(x))
                if a in free
                else sel[a][s]
                for s in range(len(pk))
            ]
            for a, pk in enumerate(data)
        ]
        new_boards = [
            [[int(solver.value(v)) for v in vs_of[a, s, w]] for s, w in enumerate(per)]
            for a, per in enumerate(new_sel)
        ]
        new_ends = _int_ends(data, new_sel, new_boards)
        new_key = (max(new_ends), sum(new_ends))
        if new_key <= key:
            if new_key < key:
                stall = 0
            sel, boards, ends, key = new_sel, new_boards, new_ends, new_key
            kept += 1
        if name == "OPTIMAL" and len(free) == n:
            break  # the whole model solved: nothing better exists over these ways
    return sel, boards, steps, kept, spent


def _solve_whole(
    space: SearchSpace,
    ways: Sequence[Sequence[Sequence[_Way]]],
    own: Sequence[Sequence[_Way]],
    hint_boards: Sequence[Sequence[Sequence[float]]],
    hint_ends: Sequence[Sequence[float]],
    before: float,
    effort: float,
    deadline: float,
    seed: int,
) -> tuple[str, float, float, list[list[int]] | None, list[list[list[int]]] | None]:
    """The whole model solved by CP-SAT from the hint: its status name, bound,
    deterministic time, and (when it has a solution) the way and the integer boarding
    times chosen per package and stage."""
    from ortools.sat.python import cp_model

    horizon = _up(before) + 1 + sum(_up(w.duration) for pk in own for w in pk)
    m = cp_model.CpModel()
    makespan = m.new_int_var(0, horizon, "makespan")
    m.add_hint(makespan, int(max(e[-1] for e in hint_ends)))
    intervals: dict[int, list[cp_model.IntervalVar]] = {}
    starts: list[list[list[list[cp_model.IntVar]]]] = []
    chosen: list[list[list[cp_model.IntVar]]] = []
    for a, pk in enumerate(ways):
        prev_end: cp_model.IntVar | int = 0
        starts.append([])
        chosen.append([])
        for s, ws in enumerate(pk):
            end = m.new_int_var(0, horizon, f"end_{a}_{s}")
            m.add_hint(end, int(hint_ends[a][s]))
            xs, st = [], []
            for n, w in enumerate(ws):
                x = m.new_bool_var(f"x_{a}_{s}_{n}")
                m.add_hint(x, n == 0)
                xs.append(x)
                prev: cp_model.IntVar | int = prev_end
                vs = []
                for k, (i, occ, lag) in enumerate(w.boards):
                    v = m.new_int_var(0, horizon, f"b_{a}_{s}_{n}_{k}")
                    if n == 0:
                        m.add_hint(v, int(hint_boards[a][s][k]))
                    m.add(v >= prev + _up(lag)).only_enforce_if(x)
                    if occ > 0:
                        iv = m.new_optional_fixed_size_interval_var(
                            v, _up(occ), x, f"i_{a}_{s}_{n}_{k}"
                        )
                        intervals.setdefault(i, []).append(iv)
                    vs.append(v)
                    prev = v
                m.add(end >= prev + _up(w.tail)).only_enforce_if(x)
                st.append(vs)
            m.add_exactly_one(xs)
            starts[a].append(st)
            chosen[a].append(xs)
            prev_end = end
        m.add(makespan >= prev_end)
    for i in sorted(intervals):
        if space.capacity == 1:
            m.add_no_overlap(intervals[i])
        else:
            m.add_cumulative(intervals[i], [1] * len(intervals[i]), space.capacity)
    m.minimize(makespan)
    solver = cp_model.CpSolver()
    prm = solver.parameters
    prm.num_workers = 1
    # one thread running CP-SAT's large-neighbourhood subsolvers from the hint, in turn
    # (deterministic: interleave_search); at 10k, 3 units: 1,958.5 s against 2,030.0 s
    # for the default single-worker search (BENCHMARKS.md)
    prm.interleave_search = True
    prm.use_lns_only = True
    prm.random_seed = int(seed)
    prm.max_deterministic_time = float(effort)
    if math.isfinite(deadline):
        prm.max_time_in_seconds = max(0.0, deadline - time.perf_counter())
    status = solver.solve(m)
    name = solver.status_name(status)
    if name not in {"OPTIMAL", "FEASIBLE"}:
        return name, math.nan, float(solver.deterministic_time), None, None
    pick = [[next(n for n, x in enumerate(xs) if solver.value(x)) for xs in per] for per in chosen]
    boards = [
        [[int(solver.value(v)) for v in starts[a][s][n]] for s, n in enumerate(per)]
        for a, per in enumerate(pick)
    ]
    bound = float(solver.best_objective_bound)
    return name, bound, float(solver.deterministic_time), pick, boards


def optimise_rides(
    space: SearchSpace,
    schedule: RideSchedule,
    times: PassageTimes,
    *,
    planner: PlannerSpec,
    options: PlannerOptions | None = None,
    counters: SearchCounters | None = None,
    effort: float = 3.0,
    depot_choices: int = 8,
    deadline: float = math.inf,
    seed: int = 0,
    lns: float = 0.0,
    every_interchange: bool = True,
) -> tuple[RideSchedule, RideCpReport]:
    """A strictly earlier schedule of ``schedule``'s packages, or ``schedule`` itself.

    Parameters
    ----------
    space
        The search space.
    schedule
        A conflict-free schedule (:func:`uavhitch.rides.schedule_rides`): its packages,
        one per UAV from ``t = 0``; its ways join the candidates and start the search.
    times
        Layer 1's passage times (they rank each package's depots).
    planner
        The planner that finds the candidate ways (the plan's own).
    options, counters
        Planner options; search counters to add to.
    effort
        CP-SAT's limit of deterministic time (machine-independent; at 48 ride
        packages on this project's 2-core machine one unit is about a minute of CPU).
    depot_choices
        Depots each way whose best ways join the candidates.
    deadline
        Optional :func:`time.perf_counter` instant after which CP-SAT stops (the result
        then depends on the machine's speed).
    seed
        CP-SAT's ``random_seed``, and the large-neighbourhood search's.
    lns
        Deterministic time of the large-neighbourhood search around the model
        (:func:`_lns`, after the whole model's solve; ``0``, the default: off). With
        ``effort = 0`` it starts from the given schedule.
    every_interchange
        Add each package's fastest single-ride way through every interchange, per leg
        (``per_leg`` only; module docstring). ``True`` by default: the model only gains
        candidates (at 10,000 × 1,000 × 30: 1,561 ways instead of 1,204, and with
        ``lns = 100`` a ride schedule ending at 1,903.7 s instead of 1,931.3 s).

    Returns
    -------
    schedule, report
        The better schedule (``schedule`` itself unless strictly earlier) and what was
        done.
    """
    t_start = time.perf_counter()
    before = schedule.makespan
    if not schedule.paths or (effort <= 0 and lns <= 0):
        return schedule, RideCpReport("skipped", makespan_before=before, makespan_after=before)
    options = options or PlannerOptions()
    counters = counters if counters is not None else SearchCounters()
    cands = _Candidates(
        space, schedule, times, planner, options, counters, depot_choices, every_interchange
    )
    ways = cands.ways
    n_ways = sum(len(ws) for per in ways for ws in per)
    # the hint: the given schedule's ways (index 0) in its order, on integer times
    seed_boards = []
    for path in schedule.paths:
        rides = [leg.board for leg in path.legs if leg.kind == "ride"]
        per, k = [], 0
        for w in _stages(space, path):
            per.append(rides[k : k + len(w.boards)])
            k += len(w.boards)
        seed_boards.append(per)
    own = [[per[0] for per in pk] for pk in ways]
    hint_boards, hint_ends = _replay_rounded(space, own, seed_boards)
    name, bound, dtime = "", math.nan, 0.0
    pick: list[list[int]] | None = None
    int_boards: list[list[list[int]]] | None = None
    if effort > 0:
        name, bound, dtime, pick, int_boards = _solve_whole(
            space, ways, own, hint_boards, hint_ends, before, effort, deadline, seed
        )
    steps = kept = 0
    lns_before = math.nan
    if lns > 0 and time.perf_counter() < deadline:
        if pick is None or int_boards is None:  # from the given schedule's ways
            pick = [[0] * len(pk) for pk in ways]
            int_boards = [[[int(t) for t in ts] for ts in per] for per in hint_boards]
        data = _integer_ways(ways)
        lns_before = float(max(_int_ends(data, pick, int_boards)))
        pick, int_boards, steps, kept, spent = _lns(
            data, space.capacity, pick, int_boards, effort=lns, seed=seed, deadline=deadline
        )
        dtime += spent

    def report(status_: str, after: float) -> RideCpReport:
        return RideCpReport(
            status_,
            ways=n_ways,
            solver_status=name,
            makespan_before=before,
            makespan_after=after,
            model_bound=bound,
            deterministic_time=dtime,
            seconds=time.perf_counter() - t_start,
            lns_steps=steps,
            lns_kept=kept,
            lns_before=lns_before,
        )

    if pick is None or int_boards is None:
        return schedule, report("no better", before)
    sel = [[ways[a][s][n] for s, n in enumerate(per)] for a, per in enumerate(pick)]
    cp_boards = [[[float(t) for t in ts] for ts in per] for per in int_boards]
    replayed = _replay(space, sel, cp_boards)
    paths = []
    for a, path in enumerate(schedule.paths):
        legs, t = replayed[a]
        first, last = sel[a][0], sel[a][-1]
        req = replace(path.request, depot_from=first.depot_from, depot_to=last.depot_to)
        paths.append(
            SubtaskPath(
                request=req,
                depot_to=last.depot_to,
                end=t,
                arrive_package=_arrival(space, path, legs),
                legs=tuple(legs),
                occupancy=tuple(
                    (leg.a, leg.board, leg.depart)
                    for leg in legs
                    if leg.kind == "ride" and leg.depart > leg.board
                ),
                flight=sum(w.flight for w in sel[a]),
            )
        )
    after = max(p.end for p in paths)
    if not after < before - _EPS * max(1.0, before):
        return schedule, report("no better", before)
    table = ReservationTable(space.n_interchanges, space.capacity)
    for p in paths:  # strict: raises on an overlap (a defect, never expected)
        table.add_all(p.occupancy)
    out = replace(schedule, paths=tuple(paths))
    return out, report("improved", after)
