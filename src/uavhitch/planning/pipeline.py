"""Algorithm 1 (UAV-Task-Allocation-Path-Planning), Layer 2: subtasks in rounds.

Round ``k`` plans every UAV's ``k``-th subtask (Algorithm 1, lines 2–10), each
starting when and where that UAV's previous subtask ended. Inside a round the
requests go to the planner in order of start time, then UAV index (the priority of
CABPS); the planner commits each placed path's occupancy to the reservation table I_c
(Algorithm 1, line 5), so later rounds see it.

Continuity (decisions where the paper is silent):

* A subtask departs from the depot where the UAV actually is. That depot differs
  from the allocation's ``d`` when an earlier subtask failed (the UAV never left) or,
  in round-trip mode, when the planner returned it to a nearer depot than the
  allocation's ``d'``. The subtask is then planned from the current depot; no extra
  reposition is inserted.
* A reposition (``g`` is ``None``) to the depot where the UAV already is has nothing
  to do; it is skipped and listed in :attr:`PlanningResult.skipped`.
* A failed subtask is recorded in ``Plan.failed`` with its reason; the UAV stays at
  its depot at the same time. A failed reposition (no package to record) is listed in
  :attr:`PlanningResult.skipped`.
* A package that no tour contains is recorded as failed, "not allocated to any UAV".
"""

from __future__ import annotations

import logging
import statistics
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from uavhitch._gc import collect_less
from uavhitch.errors import InvalidInputError
from uavhitch.plan import (
    Failure,
    FlyLeg,
    HoldLeg,
    Leg,
    Plan,
    PlanNode,
    PlanParams,
    PlanRoute,
    RideLeg,
    Subtask,
    UavSchedule,
)
from uavhitch.planning.planner import (
    Planner,
    PlannerOptions,
    PlannerSpec,
    SubtaskFailure,
    SubtaskPath,
    SubtaskRequest,
)
from uavhitch.planning.registry import resolve_planner
from uavhitch.planning.reservations import ReservationTable
from uavhitch.planning.search import PathLeg, SearchCounters
from uavhitch.planning.space import SearchSpace

__all__ = ["PlanningResult", "SubtaskTiming", "build_plan", "plan_tours"]

logger = logging.getLogger(__name__)

Tour = Sequence[tuple[int, int | None, int]]

Progress = Callable[[str, int, int], None]
"""A progress callback: ``progress(stage, done, total)``."""


@dataclass(frozen=True)
class SubtaskTiming:
    """Compute time of one planned (or failed) subtask."""

    uav: int
    round: int
    package: int | None
    seconds: float
    ok: bool


@dataclass(frozen=True)
class PlanningResult:
    """A plan and how it was computed (wall-clock times live here, not in the plan)."""

    plan: Plan
    timings: tuple[SubtaskTiming, ...]
    counters: SearchCounters
    skipped: tuple[str, ...] = ()
    runtime: float = 0.0
    rounds: int = 0
    paths: tuple[tuple[SubtaskPath, ...], ...] = ()
    """The placed paths of each UAV, in order (what :func:`build_plan` turned into the plan)."""
    failures: tuple[tuple[int, int, str], ...] = ()
    """``(package, uav, reason)`` of every failed package (``uav`` -1: in no tour)."""

    @property
    def seconds_per_subtask(self) -> np.ndarray:
        return np.asarray([t.seconds for t in self.timings], dtype=float)

    def summary(self) -> str:
        """Readable lines: the plan's summary, compute times and search counters."""
        sec = self.seconds_per_subtask
        med = float(np.median(sec)) * 1e3 if sec.size else 0.0
        c = self.counters
        lines = [
            self.plan.summary(),
            f"rounds     {self.rounds}",
            f"compute    {self.runtime:.3f} s total, median {med:.2f} ms per subtask",
            f"searches   {c.searches}, labels expanded {c.labels_expanded}, "
            f"pushed {c.labels_pushed}, straight legs without search {c.direct}"
            + (f", CBS nodes {c.cbs_nodes}" if c.cbs_nodes else ""),
        ]
        if self.skipped:
            lines.append(f"skipped    {len(self.skipped)} (see .skipped)")
        return "\n".join(lines)


def _point_index(space: SearchSpace) -> tuple[list[str], Callable[[int], str]]:
    """Plan ids by node index (interchanges ``i…``, depots ``d…``, packages ``g…``),
    a list looked up per leg rather than formatted, and the id of a point index."""
    n_i, k = space.n_interchanges, space.n_depots
    names = [f"i{i}" for i in range(n_i)] + [f"d{d}" for d in range(k)]
    names += [f"g{g}" for g in range(space.n_packages)]

    def point_id(p: int) -> str:
        return names[n_i + p]

    return names, point_id


@collect_less()  # a path, its legs and a timing per subtask live to the end
def plan_tours(
    space: SearchSpace,
    tours: Sequence[Tour],
    *,
    planner: str | PlannerSpec | Planner = "cabps",
    options: PlannerOptions | None = None,
    payment: np.ndarray | None = None,
    unallocated: Mapping[int, str] | None = None,
    progress: Progress | None = None,
) -> PlanningResult:
    """Plan every UAV's subtasks in rounds (Algorithm 1, lines 2–10).

    Parameters
    ----------
    space
        The search space.
    tours
        One tour per UAV (UAV ``n`` is ``"u{n}"``): subtasks ``(d, g, d2)`` with
        ``d``, ``d2`` depot indices (``0..K-1``) and ``g`` a point index of the
        allocation graph (``K..K+M-1``, i.e. package ``g - K``) or ``None`` for an
        empty move. This is :attr:`uavhitch.allocation.Allocation.tours` as given by
        :func:`uavhitch.allocation.allocate` on :func:`estimate_passage_times`.
    planner
        A registered name (``"direct"``, ``"single_hop"``, ``"cabps"``, ``"cbs"``),
        a :class:`~uavhitch.planning.PlannerSpec`, or a planner function (see
        :func:`~uavhitch.planning.resolve_planner`).
    options
        Planner options (CBS time limit).
    payment
        Optional ``(I,)`` expected payment per hitch at each interchange; the plan's
        metrics then include ``expected_payment``.
    unallocated
        Failure reasons of packages (package index ``0..M-1``) that no tour contains;
        others not in any tour fail with "not allocated to any UAV".
    progress
        Called as ``progress("planning", done, total)`` after each round with the
        subtasks planned so far (the CLI's ``--progress`` bar).

    Returns
    -------
    PlanningResult
    """
    plan_round = resolve_planner(planner)
    name = plan_round.name
    options = options or PlannerOptions()
    k, m = space.n_depots, space.n_packages
    if payment is not None:
        payment = np.asarray(payment, dtype=float).reshape(-1)
        if payment.size != space.n_interchanges or not np.isfinite(payment).all():
            raise InvalidInputError(f"payment must hold {space.n_interchanges} finite values")
    parsed: list[list[tuple[int, int | None, int]]] = []
    seen: dict[int, int] = {}  # package -> its tour
    for n, tour in enumerate(tours):
        rows = []
        for j, sub in enumerate(tour):
            try:
                d, g, d2 = sub
            except (TypeError, ValueError):
                raise InvalidInputError(
                    f"tour {n} subtask {j}: expected (d, g, d2), got {sub!r}"
                ) from None
            # plain ints in range pass at once (bool is not int here); the rest is checked
            if not (type(d) is int and type(d2) is int and 0 <= d < k and 0 <= d2 < k):
                for name_, v in (("d", d), ("d2", d2)):
                    if (
                        isinstance(v, bool)
                        or not isinstance(v, (int, np.integer))
                        or not 0 <= v < k
                    ):
                        raise InvalidInputError(
                            f"tour {n} subtask {j}: {name_}={v!r} is not a depot index 0..{k - 1}"
                        )
            pkg: int | None = None
            if g is not None:
                if not (type(g) is int and k <= g < k + m) and (
                    isinstance(g, bool)
                    or not isinstance(g, (int, np.integer))
                    or not k <= g < k + m
                ):
                    raise InvalidInputError(
                        f"tour {n} subtask {j}: g={g!r} is not a package point index "
                        f"{k}..{k + m - 1}"
                    )
                pkg = int(g) - k
                if pkg in seen:
                    raise InvalidInputError(
                        f"package g{pkg} appears twice (in tour {seen[pkg]} and tour {n})"
                    )
                seen[pkg] = n
            rows.append((int(d), pkg, int(d2)))
        parsed.append(rows)

    t_start = time.perf_counter()
    table = ReservationTable(space.n_interchanges, space.capacity)
    counters = SearchCounters()
    at_time = [0.0] * len(parsed)
    at_depot = [rows[0][0] if rows else 0 for rows in parsed]
    done: list[list[SubtaskPath]] = [[] for _ in parsed]
    failed: list[tuple[int, int, str]] = []  # (package, uav, reason)
    timings: list[SubtaskTiming] = []
    skipped: list[str] = []
    n_rounds = max((len(r) for r in parsed), default=0)
    n_subtasks = sum(len(rows) for rows in parsed)
    processed = 0
    active = list(range(len(parsed)))  # the UAVs whose tour has a subtask in this round
    for rnd in range(n_rounds):
        active = [n for n in active if rnd < len(parsed[n])]
        keyed: list[tuple[float, int, int | None, int]] = []
        for n in active:
            _d, pkg, d2 = parsed[n][rnd]
            if pkg is None and d2 == at_depot[n]:
                skipped.append(f"u{n} round {rnd}: reposition to d{d2}, where the UAV already is")
                continue
            keyed.append((at_time[n], n, pkg, d2))
        # by start time, then UAV index: distinct, so the rest of a key is never compared
        keyed.sort()
        requests = [
            SubtaskRequest(n, at_depot[n], pkg, d2, start, rnd) for start, n, pkg, d2 in keyed
        ]
        outcomes = plan_round(space, requests, table, options=options, counters=counters)
        if len(outcomes) != len(requests):
            raise RuntimeError(
                f"planner {name!r} returned {len(outcomes)} outcomes for {len(requests)} requests"
            )
        for req, out in zip(requests, outcomes, strict=True):
            timings.append(
                SubtaskTiming(req.uav, rnd, req.package, out.seconds, isinstance(out, SubtaskPath))
            )
            if isinstance(out, SubtaskFailure):
                if req.package is None:
                    skipped.append(
                        f"u{req.uav} round {rnd}: reposition d{req.depot_from}->d{req.depot_to} "
                        f"failed: {out.reason}"
                    )
                else:
                    failed.append((req.package, req.uav, out.reason))
                continue
            done[req.uav].append(out)
            at_time[req.uav] = out.end
            at_depot[req.uav] = out.depot_to
        if progress is not None:
            processed += len(active)
            progress("planning", processed, n_subtasks)
    runtime = time.perf_counter() - t_start
    for g in range(m):
        if g not in seen:
            reason = (unallocated or {}).get(g, "not allocated to any UAV")
            failed.append((g, -1, reason))
    plan = build_plan(space, name, done, failed, payment)
    logger.info("planned %d subtasks with %s in %.3f s", len(timings), name, runtime)
    return PlanningResult(
        plan=plan,
        timings=tuple(timings),
        counters=counters,
        skipped=tuple(skipped),
        runtime=runtime,
        rounds=n_rounds,
        paths=tuple(tuple(d) for d in done),
        failures=tuple(failed),
    )


def build_plan(
    space: SearchSpace,
    name: str,
    done: Sequence[Sequence[SubtaskPath]],
    failed: Sequence[tuple[int, int, str]],
    payment: np.ndarray | None,
) -> Plan:
    """The :class:`~uavhitch.plan.Plan` of placed paths (one sequence per UAV, ``"u{n}"``).

    ``failed`` holds ``(package, uav, reason)`` (``uav`` -1: in no tour); ``payment``
    the optional expected payment per hitch of each interchange. The plan's metrics
    (rides, flight, ride, wait and hold times, payment) are summed from the legs.
    """
    names, _ = _point_index(space)
    n_i, k = space.n_interchanges, space.n_depots
    nodes: dict[str, PlanNode] = {}
    for d, (x, y) in enumerate(space.depot_xy.tolist()):
        nodes[names[n_i + d]] = PlanNode("depot", x, y)
    for g, (x, y) in enumerate(space.package_xy.tolist(), start=n_i + k):
        nodes[names[g]] = PlanNode("package", x, y)
    for i, (x, y) in enumerate(space.interchange_xy.tolist()):
        pay_i = None if payment is None else float(payment[i])
        nodes[names[i]] = PlanNode("interchange", x, y, float(space.wait[i]), pay_i)
    routes = {
        r.id: PlanRoute(
            tuple(names[s] for s in r.stops),
            tuple(float(t) for t in r.times.tolist()),
            departures=(
                tuple(float(t) for t in r.departures.tolist())
                if r.departures is not None and r.wait is not None
                else None
            ),
            window=float(r.window_s) if r.window_s is not None and r.wait is not None else None,
            wait=tuple(float(w) for w in r.wait.tolist()) if r.wait is not None else None,
        )
        for r in space.routes
    }
    uavs = []
    n_rides = 0
    flight = ride = wait = hold = pay = 0.0
    delivery_times: list[float] = []
    subtask_times: list[float] = []
    depot_names, package_names = names[n_i : n_i + k], names[n_i + k :]
    for n, paths in enumerate(done):
        subtasks = []
        for p in paths:
            legs: list[Leg] = []
            for leg in p.legs:  # _plan_leg, inline; the sums in leg order
                kind = leg.kind
                if kind == "fly":
                    legs.append(FlyLeg(names[leg.a], names[leg.b], leg.begin, leg.end))
                    flight += leg.end - leg.begin
                elif kind == "hold":
                    legs.append(HoldLeg(names[leg.a], leg.begin, leg.end))
                    hold += leg.end - leg.begin
                else:
                    legs.append(_plan_leg(space, leg, names))
                    n_rides += 1
                    ride += leg.end - leg.depart
                    wait += leg.depart - leg.board
                    if payment is not None and space.routes[leg.route].wait is None:
                        pay += float(payment[leg.a])  # Stage I pays crowdsourced vehicles only
            req = p.request
            pkg = req.package
            subtasks.append(
                Subtask(
                    depot_names[req.depot_from],
                    None if pkg is None else package_names[pkg],
                    depot_names[p.depot_to],
                    req.start,
                    p.end,
                    tuple(legs),
                )
            )
            if pkg is not None:
                delivery_times.append(p.arrive_package - req.start)
                subtask_times.append(p.end - req.start)
        uavs.append(UavSchedule(f"u{n}", tuple(subtasks)))
    fails = [
        Failure(f"g{g}", None if u < 0 else f"u{u}", reason) for g, u, reason in sorted(failed)
    ]
    extra: dict[str, float | int] = {
        "mean_delivery_time": statistics.fmean(delivery_times) if delivery_times else 0.0,
        "mean_subtask_time": statistics.fmean(subtask_times) if subtask_times else 0.0,
        "rides": n_rides,
        "total_flight_time": flight,
        "total_ride_time": ride,
        "total_wait_time": wait,
        "total_hold_time": hold,
    }
    if payment is not None:
        extra["expected_payment"] = pay
    return Plan.build(
        planner=name,
        params=PlanParams(space.uav_speed, space.flight_budget, space.budget_mode, space.capacity),
        nodes=nodes,
        routes=routes,
        uavs=uavs,
        failed=fails,
        extra_metrics=extra,
    )


_build_plan = build_plan  # the former private name (online mode imports it)


def _plan_leg(space: SearchSpace, leg: PathLeg, names: Sequence[str]) -> Leg:
    if leg.kind == "fly":
        return FlyLeg(names[leg.a], names[leg.b], leg.begin, leg.end)
    if leg.kind == "hold":
        return HoldLeg(names[leg.a], leg.begin, leg.end)
    return RideLeg(
        space.routes[leg.route].id, names[leg.a], names[leg.b], leg.board, leg.depart, leg.end
    )
