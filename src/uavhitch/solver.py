"""One entry point: a scenario in, a verified-ready plan out (the paper's whole Stage II).

:func:`solve` composes the layers, each of which knows only what lies below it:

1. **Stage I** (:mod:`uavhitch.pricing`): the W_i of every interchange are already in
   the scenario's network (priced by :func:`uavhitch.scenario.build_network`); here
   the expected payment per hitch is priced for the plan's ``expected_payment``.
2. **Layer 1 input** (:func:`uavhitch.planning.passage_times`): the estimated
   depot/package passage times on the multimodal network, in blocks (no packages ×
   packages array).
3. **Layer 1** (:func:`uavhitch.allocation.allocate`, Algorithm 2): tours of subtasks
   ``(d, g, d')``, one per UAV, minimising the makespan.
4. **Layer 2** (:func:`uavhitch.planning.plan_tours`, Algorithm 1's rounds with the
   chosen planner): the timed, conflict-free :class:`uavhitch.plan.Plan`.

The result is a :class:`Solution`: the plan and everything about how it was made.

Examples
--------
>>> import uavhitch as uh
>>> net = uh.build_network("coquimbo", n_interchanges=10, n_routes=5, seed=0)
>>> scenario = uh.make_scenario(net, n_depots=2, n_packages=6, n_uavs=2, seed=0)
>>> solution = uh.solve(scenario, planner="cabps")
>>> solution.status
<DeliveryStatus.ALL_DELIVERED: 'all'>
>>> uh.verify_plan(solution.plan)  # the independent checker: no violations
[]
>>> solution.to_dict()["delivered"]
6
"""

from __future__ import annotations

import enum
import logging
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from uavhitch._gc import collect_less
from uavhitch.allocation import Allocation, AllocationMethod, UnservableError, allocate
from uavhitch.congestion import CongestionBound, congestion_bound
from uavhitch.errors import InvalidInputError, InvalidScenarioError
from uavhitch.feedback import FeedbackReport, improve_plan
from uavhitch.geometry import add_geometry
from uavhitch.passage import PassageTimes
from uavhitch.plan import Plan
from uavhitch.planning import (
    Planner,
    PlannerOptions,
    PlannerSpec,
    SearchCounters,
    SearchSpace,
    SubtaskTiming,
    plan_tours,
    resolve_planner,
)
from uavhitch.planning import passage_times as planning_passage_times
from uavhitch.planning.estimate import passage_times_for
from uavhitch.pricing import expected_payment_per_hitch
from uavhitch.queues import interchange_load
from uavhitch.scenario import Scenario
from uavhitch.types import ESTIMATES, Estimate

__all__ = ["DeliveryStatus", "Solution", "StageSeconds", "passage_times", "solve"]

logger = logging.getLogger(__name__)

_BUSIEST = 5
"""Interchanges listed in :meth:`Solution.to_dict` (``busiest_interchanges``)."""

REASON_UNREACHABLE = (
    "unreachable: no depot-package-depot way within the flight budget "
    "(Layer 1 passage-time estimate)"
)
"""Failure reason of a package without a finite depot → package → depot estimate."""


class DeliveryStatus(enum.Enum):
    """How much of the scenario a :class:`Solution` delivers."""

    ALL_DELIVERED = "all"
    SOME_DELIVERED = "some"
    NONE_DELIVERED = "none"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class StageSeconds:
    """Wall-clock seconds of each stage of :func:`solve` (never part of the plan)."""

    pricing: float
    """Stage I: the expected payment per hitch at every interchange."""
    estimate: float
    """Layer 1's input: the passage-time matrix."""
    allocation: float
    """Layer 1: :func:`uavhitch.allocation.allocate`."""
    planning: float
    """Layer 2: :func:`uavhitch.planning.plan_tours`."""
    feedback: float = 0.0
    """Layer 1 ↔ Layer 2 feedback: :func:`uavhitch.feedback.improve_plan`."""

    @property
    def total(self) -> float:
        """All stages."""
        return self.pricing + self.estimate + self.allocation + self.planning + self.feedback

    def to_dict(self) -> dict[str, float]:
        """The stages and their ``total``, in seconds."""
        return {
            "pricing": self.pricing,
            "estimate": self.estimate,
            "allocation": self.allocation,
            "planning": self.planning,
            "feedback": self.feedback,
            "total": self.total,
        }


@dataclass(frozen=True, eq=False)
class Solution:
    """The result of :func:`solve`: a plan and how it was computed.

    Attributes
    ----------
    scenario
        The scenario solved.
    plan
        The plan (Layer 2's output); check it with :func:`uavhitch.verify.check_plan`.
    planner
        The planner that made it.
    allocation
        Layer 1's result, or ``None`` when nothing could be allocated (no package has a
        finite round trip, or :class:`uavhitch.allocation.UnservableError`).
    times
        Layer 1's passage times (``inf`` where there is no way), read-only, in blocks:
        depots × depots, depots × packages, packages × depots
        (:class:`uavhitch.passage.PassageTimes`; ``times[u, v]`` with depots first,
        ``times.dense()`` the ``(K + M, K + M)`` matrix for small instances).
    payment
        Expected payment per hitch at each interchange (Stage I), or ``None``.
    subtask_timings
        Compute time of every planned (or failed) subtask.
    counters
        Work of the searches (summed over the run).
    skipped
        Repositions with nothing to do, and failed repositions, with the reason.
    rounds
        Rounds of Algorithm 1.
    seconds
        Wall-clock seconds per stage.
    feedback
        What the Layer 1 ↔ Layer 2 feedback did (:func:`uavhitch.feedback.improve_plan`),
        or ``None`` when it did not run. When it moved packages, ``plan``'s tours differ
        from ``allocation``'s (which stays Layer 1's answer, with its estimate and
        bound), and ``subtask_timings`` are those of the first Layer 2 pass.
    """

    scenario: Scenario
    plan: Plan
    planner: PlannerSpec
    allocation: Allocation | None
    times: PassageTimes
    payment: np.ndarray | None
    subtask_timings: tuple[SubtaskTiming, ...]
    counters: SearchCounters
    skipped: tuple[str, ...]
    rounds: int
    seconds: StageSeconds
    feedback: FeedbackReport | None = None
    estimate: Estimate = "multimodal"
    """Layer 1's estimate (:func:`solve`'s ``estimate``)."""

    @property
    def status(self) -> DeliveryStatus:
        """All, some or none of the packages delivered."""
        delivered = self.plan.delivered
        if delivered == self.scenario.n_packages:
            return DeliveryStatus.ALL_DELIVERED
        return DeliveryStatus.SOME_DELIVERED if delivered else DeliveryStatus.NONE_DELIVERED

    @property
    def allocation_makespan(self) -> float:
        """Layer 1's makespan on the estimated times (0 without an allocation)."""
        return 0.0 if self.allocation is None else float(self.allocation.makespan)

    @property
    def allocation_lower_bound(self) -> float:
        """Layer 1's provable lower bound on that makespan (0 without an allocation).

        A bound on Layer 1's problem on its estimated times. In ``per_leg`` mode those
        are exact uncongested times, so it bounds every plan's makespan too; in
        ``round_trip`` mode a leg that fits in half the battery is estimated as flown
        with half (:func:`passage_times`), which is no lower bound on a real leg, so
        it need not bound plans: :meth:`congestion_bound` recomputes a valid one with
        whole-battery legs.
        """
        return 0.0 if self.allocation is None else float(self.allocation.lower_bound)

    @property
    def allocation_bound_is_plan_bound(self) -> bool:
        """Whether :attr:`allocation_lower_bound` also bounds every plan's makespan.

        True when Layer 1's times are exact uncongested lower bounds: the multimodal
        estimate in ``per_leg`` mode. In ``round_trip`` mode, or with the planner's
        own estimate, it bounds Layer 1's problem only (:meth:`congestion_bound` gives a
        valid bound then).
        """
        return (
            self.allocation is not None
            and self.estimate == "multimodal"
            and self.scenario.uav.budget_mode == "per_leg"
        )

    @property
    def seconds_per_subtask(self) -> np.ndarray:
        """Planner wall-clock seconds of each subtask, in planning order."""
        return np.asarray([t.seconds for t in self.subtask_timings], dtype=float)

    def failure_reasons(self) -> dict[str, int]:
        """How many packages failed for each reason (sorted by reason)."""
        reasons: dict[str, int] = {}
        for f in self.plan.failed:
            reasons[f.reason] = reasons.get(f.reason, 0) + 1
        return dict(sorted(reasons.items()))

    def congestion_bound(
        self,
        *,
        tol: float = 1.0,
        solver: str = "flow",
        integral: bool = True,
        linked: bool = False,
        linked_grid: float = 5.0,
        pairs: bool = False,
    ) -> CongestionBound:
        """A lower bound on the makespan of any plan that delivers what this one does.

        :func:`uavhitch.congestion.congestion_bound` (the capacity LP) for the packages
        the plan delivers, combined with Layer 1's lower bound. Layer 1's times and
        bound are reused when they are valid lower bounds for these packages
        (``per_leg`` mode, the multimodal estimate, every allocated package
        delivered); otherwise they are recomputed (the whole battery per leg in
        ``round_trip`` mode, unlimited rides).

        Parameters
        ----------
        tol
            Seconds of the binary search on the makespan.
        solver
            ``"flow"`` or ``"lp"`` (:data:`uavhitch.congestion.SOLVERS`).
        integral
            Go on with the integral assignment (a MILP) from the LP's bound.
        linked, linked_grid
            Go on with the linked LP (out and back boardings coupled, on a time grid of
            ``linked_grid`` seconds; ``per_leg`` mode) up to this plan's makespan.
        pairs
            Then the pairs model (implies ``linked``): each package's two first
            boardings one column, the link exact within it (stronger).
        """
        space = SearchSpace.from_scenario(self.scenario)
        delivered = np.asarray(
            sorted(
                int(s.package[1:])
                for u in self.plan.uavs
                for s in u.subtasks
                if s.package is not None
            ),
            dtype=np.int64,
        )
        exact = self.estimate == "multimodal" and space.budget_mode == "per_leg"
        times = self.times if exact else None
        layer1: float | None = None
        if exact and self.allocation is not None:
            k = space.n_depots
            tours = self.allocation.tours
            allocated = sorted(g - k for t in tours for _, g, _ in t if g is not None)
            if allocated == delivered.tolist():
                layer1 = float(self.allocation.lower_bound)
        makespan = float(self.plan.metrics["makespan"])
        return congestion_bound(
            space,
            times,
            packages=delivered,
            layer1_bound=layer1,
            upper=makespan if layer1 is None or makespan >= layer1 else None,
            tol=tol,
            solver=solver,
            integral=integral,
            linked=linked,
            linked_grid=linked_grid,
            pairs=pairs,
        )

    def to_dict(self) -> dict[str, Any]:
        """The numbers of :meth:`summary`, JSON-ready (``None`` where there is none)."""
        scenario, m = self.scenario, self.plan.metrics
        sec = self.seconds_per_subtask
        c = self.counters
        return {
            "city": scenario.network.city,
            "planner": self.plan.planner,
            "uavs": scenario.n_uavs,
            "depots": scenario.n_depots,
            "packages": scenario.n_packages,
            "interchanges": len(scenario.network.interchange_nodes),
            "routes": len(scenario.network.routes),
            "status": self.status.value,
            "delivered": int(m["delivered"]),
            "failed": int(m["failed"]),
            "failure_reasons": self.failure_reasons(),
            "makespan_s": float(m["makespan"]),
            "mean_delivery_time_s": m.get("mean_delivery_time"),
            "mean_subtask_time_s": m.get("mean_subtask_time"),
            "rides": m.get("rides"),
            "flight_time_s": m.get("total_flight_time"),
            "ride_time_s": m.get("total_ride_time"),
            "wait_time_s": m.get("total_wait_time"),
            "hold_time_s": m.get("total_hold_time"),
            "expected_payment": m.get("expected_payment"),
            "allocation_makespan_estimate_s": self.allocation_makespan,
            "allocation_lower_bound_s": self.allocation_lower_bound,
            "allocation_bound_is_plan_bound": self.allocation_bound_is_plan_bound,
            "rounds": self.rounds,
            "skipped": len(self.skipped),
            "searches": c.searches,
            "labels_expanded": c.labels_expanded,
            "labels_pushed": c.labels_pushed,
            "cbs_nodes": c.cbs_nodes,
            "compute_s_per_subtask_median": float(np.median(sec)) if sec.size else 0.0,
            "compute_s_per_subtask_mean": float(np.mean(sec)) if sec.size else 0.0,
            "feedback": None if self.feedback is None else self.feedback.to_dict(),
            "busiest_interchanges": [q.to_dict() for q in interchange_load(self.plan)[:_BUSIEST]],
            "compute_s": self.seconds.to_dict(),
        }

    def summary(self) -> str:
        """Readable lines: the scenario, what was delivered, the plan's times, compute."""
        s = self.to_dict()
        lines = [
            f"city        {s['city']}: {s['interchanges']} interchanges, {s['routes']} routes",
            f"fleet       {s['uavs']} UAVs, {s['depots']} depots, {s['packages']} packages",
            f"planner     {s['planner']}",
            f"delivered   {s['delivered']} of {s['packages']}, failed {s['failed']}",
        ]
        for reason, count in s["failure_reasons"].items():
            lines.append(f"  failed    {count} × {reason}")
        lines += [
            f"makespan    {_fmt(s['makespan_s'], ' s')}"
            f"  (Layer 1 on estimated times: {_fmt(s['allocation_makespan_estimate_s'], ' s')},"
            f" its lower bound {_fmt(s['allocation_lower_bound_s'], ' s')}"
            + (
                ""
                if s["allocation_bound_is_plan_bound"] or not s["allocation_lower_bound_s"]
                else ", on those times only: no bound on plans"
            )
            + ")",
            f"delivery    mean {_fmt(s['mean_delivery_time_s'], ' s')} depot → package",
            f"rides       {s['rides']}; flying {_fmt(s['flight_time_s'], ' s', 0)},"
            f" riding {_fmt(s['ride_time_s'], ' s', 0)}, waiting for vehicles"
            f" {_fmt(s['wait_time_s'], ' s', 0)}, holding {_fmt(s['hold_time_s'], ' s', 0)}",
            f"payment     {_fmt(s['expected_payment'], '', 2)} expected to vehicles",
            *_queue_line(s["busiest_interchanges"]),
            *_feedback_line(self.feedback),
            f"compute     {s['compute_s']['total']:.2f} s total, median"
            f" {s['compute_s_per_subtask_median'] * 1e3:.2f} ms per subtask",
        ]
        return "\n".join(lines)


def _queue_line(busiest: list[dict[str, Any]]) -> list[str]:
    if not busiest:
        return []
    parts = [
        f"{q['interchange']} {q['saturation']:.0%} busy ({q['boardings']} boardings,"
        f" {q['held_s']:,.0f} s held)"
        for q in busiest[:3]
    ]
    return ["queues      " + "; ".join(parts)]


def _feedback_line(report: FeedbackReport | None) -> list[str]:
    if report is None:
        return []
    return [
        f"feedback    makespan {report.makespan_before:,.1f} s -> {report.makespan_after:,.1f} s"
        f" in {report.rounds} rounds ({report.accepted} moves, {report.moved_packages}"
        f" packages moved, stopped: {report.stopped}, {report.seconds:.2f} s)",
        *_rides_line(report),
    ]


def _rides_line(report: FeedbackReport) -> list[str]:
    r = report.rides
    if r is None:
        return []
    if r.status == "skipped" or math.isnan(r.ride_makespan):
        return [f"  rides     stage {r.status}: {r.reason}"]
    line = (
        f"  rides     {r.ride_packages} ride packages on UAVs of their own: rides end at"
        f" {r.ride_makespan_first:,.1f} s -> {r.ride_makespan:,.1f} s ({r.iterations}"
        f" iterations, {r.stopped}); plan {r.makespan_after:,.1f} s, {r.status}"
    )
    cp = r.cp
    if cp is not None:
        line += (
            f"; CP-SAT over {cp['ways']} ways: {cp['status']}"
            f" ({cp['makespan_before_s']:,.1f} s -> {cp['makespan_after_s']:,.1f} s)"
        )
    return [line]


def _fmt(value: Any, unit: str = "", digits: int = 1) -> str:
    if value is None:
        return "n/a"
    return f"{value:,.{digits}f}{unit}"


def passage_times(
    space: SearchSpace,
    *,
    max_rides: int | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> PassageTimes:
    """Layer 1's passage times for ``space`` (the rule :func:`solve` uses), in blocks.

    :func:`uavhitch.planning.passage_times` with rides limited to ``max_rides`` per
    leg. In round-trip mode the true cost of a round trip does not split into two
    legs: a leg that fits in half the battery is estimated as flown with half (both
    halves together are a feasible round trip, so their sum bounds the optimal round
    trip from above); a leg that needs more keeps the estimate with the whole battery
    (a lower bound). On the bundled city (N = 10, K = 5, M = 100, T̄ = 600 s, seeds
    0–2) this lowered the planned makespan by 3–17 % against whole-battery estimates
    alone, which are too optimistic and unbalance the tours. Both budgets come from one
    label search per depot (:func:`uavhitch.planning.estimate.passage_times_for`).
    """
    if space.budget_mode != "round_trip":
        return planning_passage_times(space, max_rides=max_rides, progress=progress)
    whole, half = passage_times_for(
        space,
        [space.flight_budget, space.flight_budget / 2.0],
        max_rides=max_rides,
        progress=progress,
    )
    return half.where_finite(whole)


@collect_less()
def solve(
    scenario: Scenario,
    *,
    planner: str | PlannerSpec | Planner = "cabps",
    allocation: str | AllocationMethod = "mct",
    estimate: Estimate = "multimodal",
    options: PlannerOptions | None = None,
    with_payment: bool = True,
    allocation_time_limit: float | None = None,
    improve_rounds: int = 0,
    improve_seconds: float | None = None,
    improve_ride_cp: float = 0.0,
    improve_ride_lns: float = 0.0,
    progress: Callable[[str, int, int], None] | None = None,
) -> Solution:
    """Plan a scenario end to end: Stage I → Layer 1 → Layer 2 (the paper's Algorithm 1).

    Parameters
    ----------
    scenario
        The delivery problem (:func:`uavhitch.scenario.make_scenario` or
        :func:`uavhitch.scenario.load_scenario`).
    planner
        Layer 2's planner: a name of :data:`uavhitch.planning.PLANNERS` (``"direct"``,
        ``"single_hop"``, ``"cabps"``, ``"cbs"``), a
        :class:`~uavhitch.planning.PlannerSpec` (how a custom planner joins, with its
        ride limit) or a planner function.
    allocation
        Layer 1's method: a name of :data:`uavhitch.allocation.METHODS` (``"mct"``,
        ``"mct_paper"``, ``"routing"``, ``"exact"``) or a method function.
    estimate
        Layer 1's passage times. ``"multimodal"`` (the paper): on the full multimodal
        network whatever the planner, so a flying-only or single-hop planner may be
        given packages that only several rides reach. ``"planner"``: with the
        planner's own ride limit (:attr:`PlannerSpec.max_rides`: 0 for ``direct``, 1
        per leg for ``single_hop``), so that each network type of the paper's Fig. 5
        gets the allocation that suits it.
    options
        Planner options (CBS limits).
    with_payment
        Price the expected payment per hitch (Stage I) into the plan's metrics.
    allocation_time_limit
        Seconds for time-limited allocation methods (``"routing"``).
    improve_rounds
        Iterations of the Layer 1 ↔ Layer 2 feedback (:func:`uavhitch.feedback.improve_plan`:
        a large-neighbourhood search that re-allocates around the holds of the realised
        plan). ``0`` (the default) turns it off: the plan is then the paper's
        Algorithm 1 alone. The feedback never returns a plan that ends later or
        delivers fewer packages, and is deterministic for a given number of rounds
        (``uavhitch.feedback.DEFAULT_IMPROVE_ROUNDS`` = 50 is a good start; it stops
        earlier when no move helps).
    improve_seconds
        Optional wall-clock budget of the feedback, in seconds (the plan then depends
        on the machine's speed; ``None``: only ``improve_rounds`` limits it). Given
        alone (``improve_rounds=0``) the rounds are unlimited.
    improve_ride_cp
        CP-SAT's deterministic time for the feedback's ride stage to search the exact
        model of the ride subtasks' schedule after its LNS
        (:func:`uavhitch.rides_cp.optimise_rides`; ``0``, the default: off). Needs
        ``improve_rounds`` or ``improve_seconds``; deterministic.
    improve_ride_lns
        Deterministic time of a large-neighbourhood search around that exact model
        (``improve_plan(ride_lns=...)``; ``0``, the default: off); deterministic.
    progress
        Called as ``progress(stage, done, total)`` during the long stages
        (``"estimate"``: depots done; ``"planning"``: subtasks done), e.g. to draw a bar.

    Returns
    -------
    Solution

    Raises
    ------
    InvalidInputError
        An unknown planner, allocation method or estimate.
    InvalidScenarioError
        The scenario gives its packages release times (``scenario.package_release``):
        this plan starts every subtask at t = 0 and would pick packages up before they
        exist. Plan it with :func:`uavhitch.online.plan_online` (rolling horizon) or
        :func:`uavhitch.online.plan_offline` (every release known in advance), or drop
        the times (``dataclasses.replace(scenario, package_release=None)``).

    Notes
    -----
    Packages that cannot be served never stop the plan: those without a finite
    depot-package-depot estimate, and those :func:`uavhitch.allocation.allocate`
    excludes (one-way trips between depot groups that cannot reach each other, depot
    groups left without a UAV) are recorded in ``Plan.failed`` with their reason; if
    nothing at all can be allocated (:class:`uavhitch.allocation.UnservableError`)
    every package fails with its reason. The same scenario and arguments give the same
    plan, byte for byte.
    """
    if estimate not in ESTIMATES:
        raise InvalidInputError(
            f"unknown estimate {estimate!r}; known: {', '.join(sorted(ESTIMATES))}"
        )
    if scenario.package_release is not None:
        raise InvalidScenarioError(
            "packages.release: the scenario gives its packages release times, which "
            "solve() does not honour (it starts every subtask at t = 0); plan it with "
            "uavhitch.online.plan_online or plan_offline, or drop the times with "
            "dataclasses.replace(scenario, package_release=None)"
        )
    spec = resolve_planner(planner)

    t0 = time.perf_counter()
    payment = _payment(scenario) if with_payment else None
    t1 = time.perf_counter()
    space = SearchSpace.from_scenario(scenario)
    times = passage_times(
        space, max_rides=spec.max_rides if estimate == "planner" else None, progress=progress
    )
    t2 = time.perf_counter()
    alloc, tours, unserved = _allocate(
        times,
        space,
        method=allocation,
        seed=int(scenario.seed),
        time_limit=allocation_time_limit,
    )
    t3 = time.perf_counter()
    result = plan_tours(
        space,
        tours,
        planner=spec,
        options=options,
        payment=payment,
        unallocated=unserved,
        progress=progress,
    )
    t4 = time.perf_counter()
    report: FeedbackReport | None = None
    rounds = sys.maxsize if improve_seconds is not None and not improve_rounds else improve_rounds
    if rounds and alloc is not None:
        result, report = improve_plan(
            space,
            tours,
            result,
            times,
            planner=spec,
            options=options,
            payment=payment,
            rounds=rounds,
            seconds=improve_seconds,
            ride_cp=improve_ride_cp,
            ride_lns=improve_ride_lns,
        )
    t5 = time.perf_counter()
    logger.info(
        "solved with %s/%s: %d of %d delivered in %.3f s",
        spec.name,
        allocation if isinstance(allocation, str) else "custom",
        result.plan.delivered,
        scenario.n_packages,
        t5 - t0,
    )
    return Solution(
        scenario=scenario,
        plan=add_geometry(result.plan, scenario),
        planner=spec,
        allocation=alloc,
        times=times,
        payment=payment,
        subtask_timings=result.timings,
        counters=result.counters,
        skipped=result.skipped,
        rounds=result.rounds,
        seconds=StageSeconds(
            pricing=t1 - t0,
            estimate=t2 - t1,
            allocation=t3 - t2,
            planning=t4 - t3,
            feedback=t5 - t4 if report is not None else 0.0,
        ),
        feedback=report,
        estimate=estimate,
    )


def _payment(scenario: Scenario) -> np.ndarray | None:
    payment = np.asarray(
        expected_payment_per_hitch(scenario.network.alpha, scenario.pricing), dtype=float
    )
    return payment if np.isfinite(payment).all() else None


def _allocate(
    times: PassageTimes,
    space: SearchSpace,
    *,
    method: str | AllocationMethod,
    seed: int,
    time_limit: float | None,
) -> tuple[Allocation | None, Sequence[Sequence[tuple[int, int | None, int]]], Mapping[int, str]]:
    """Layer 1 on the packages that have a finite round trip; the reasons of the rest."""
    k = space.n_depots
    servable = np.isfinite(times.dg).any(axis=0) & np.isfinite(times.gd).any(axis=1)
    unserved: dict[int, str] = dict.fromkeys(np.flatnonzero(~servable).tolist(), REASON_UNREACHABLE)
    reachable = (k + np.flatnonzero(servable)).tolist()
    empty: list[tuple[tuple[int, int | None, int], ...]] = [() for _ in range(space.n_uavs)]
    if not reachable:  # allocate refuses an empty set
        return None, empty, unserved
    try:
        alloc = allocate(
            times,
            list(range(k)),
            reachable,
            space.n_uavs,
            method=method,
            seed=seed,
            time_limit=time_limit,
        )
    except UnservableError as exc:  # nothing can be allocated: every package fails
        for p in reachable:
            unserved[p - k] = exc.reasons.get(p, f"not allocated: {exc}")
        return None, empty, unserved
    # packages allocate excluded (e.g. depot groups that cannot reach each other)
    for p, reason in alloc.excluded_reasons.items():
        unserved[p - k] = reason
    return alloc, alloc.tours, unserved
