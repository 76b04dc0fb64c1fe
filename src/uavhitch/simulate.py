"""Stochastic execution of a plan: random vehicles, private costs, real queues.

A plan is made with each interchange's *expected* waiting time W_i. This module
replays it many times the way it would happen (paper Section III, eq 1), with the
event-driven executor of :mod:`uavhitch.execute`: while a UAV waits at interchange i,
in every slot of ``slot_seconds`` a suitable vehicle passes with probability
``alpha_i``; its private cost is drawn from U[0, b]; it accepts when the cost is at
most the posted price ``p(n)`` of the n-th slot of this wait (the box-constrained
infinite-horizon schedule of :mod:`uavhitch.pricing`). The UAV leaves after ``N``
failed slots (the accepting slot not counted, as in ``E[N]``), pays ``p(N)``, and
rides for the route's road time. At most ``capacity`` UAVs occupy an interchange at
once; one that finds it full waits (occupying nothing, using no flight). Flights take
their planned time. Every UAV starts its first subtask at its planned start and each
later one as soon as the previous one is done, so delays propagate.

How the fleet reacts is the *policy* (:data:`uavhitch.execute.POLICIES`):
``open_loop`` (the plan's commands, first come first served; the baseline),
``ordered`` (the planned order at every interchange kept) or ``replan`` (CABPS
re-planning and Layer 1 in the loop). Run ``r`` draws from the streams of ``(seed,
r, interchange)`` under every policy, so results of different policies are paired
run by run (:func:`paired_difference`). Failed packages stay failed. The result
compares the realised makespan, delivery times, waits, queueing and payments with the
plan's, with confidence intervals over the runs.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from uavhitch.errors import InvalidInputError
from uavhitch.execute import (
    ExecutionContext,
    ReplanOptions,
    StageIWaits,
    TimetableWaits,
    WaitSampler,
    WaitSource,
    execute_plan,
    execution_context,
)
from uavhitch.plan import FlyLeg, HoldLeg, Plan, RideLeg
from uavhitch.pricing import PricingParams

__all__ = [
    "SimulationResult",
    "WaitSampler",
    "alpha_by_interchange",
    "paired_difference",
    "simulate_plan",
]

logger = logging.getLogger(__name__)

_Z95 = 1.959963984540054


@dataclass(frozen=True)
class SimulationResult:
    """Realised outcomes of ``runs`` stochastic executions of one plan under one policy.

    Arrays have one entry per run (run ``r`` at index ``r``). ``planned`` holds the
    plan's own numbers. ``invalid_runs`` counts executed runs that the verifier
    rejected (checked only with ``verify=True``; ``None`` otherwise); ``executed`` is
    the executed run of run 0, as a plan.
    """

    makespan: np.ndarray
    mean_delivery_time: np.ndarray
    total_wait: np.ndarray
    total_queue: np.ndarray
    total_payment: np.ndarray
    mean_wait_per_ride: np.ndarray
    rides: int
    planned: Mapping[str, float]
    seed: int
    policy: str = "open_loop"
    invalid_runs: int | None = None
    executed: Plan | None = None
    ground_hold: np.ndarray | None = None
    """Per run, seconds UAVs waited at a depot before leaving instead of queueing at an
    interchange (``replan``'s ground holds; 0 for the other policies)."""

    @property
    def runs(self) -> int:
        return int(self.makespan.size)

    def mean_ci(self, name: str, *, z: float = _Z95) -> tuple[float, float, float]:
        """Mean of a per-run metric and its normal 95 % confidence interval."""
        values = np.asarray(getattr(self, name), dtype=np.float64)
        return _mean_ci(values, z)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: per metric mean and 95 % interval, beside the plan's."""
        out: dict[str, Any] = {
            "runs": self.runs,
            "seed": self.seed,
            "rides": self.rides,
            "policy": self.policy,
        }
        for name in _METRICS:
            mean, lo, hi = self.mean_ci(name)
            out[name] = {
                "mean": _finite(mean),
                "ci95": [_finite(lo), _finite(hi)],
                "planned": _finite(self.planned.get(name, math.nan)),
            }
        if self.ground_hold is not None:
            mean, lo, hi = self.mean_ci("ground_hold")
            out["ground_hold"] = {"mean": mean, "ci95": [lo, hi], "planned": 0.0}
        if self.invalid_runs is not None:
            out["invalid_runs"] = self.invalid_runs
        return out

    def summary(self) -> str:
        """Readable lines: realised vs planned."""
        lines = [
            f"simulated  {self.runs} runs (seed {self.seed}), policy {self.policy}, "
            f"{self.rides} rides planned"
            + ("" if self.invalid_runs is None else f", {self.invalid_runs} invalid runs")
        ]
        labels = {
            "makespan": "makespan",
            "mean_delivery_time": "delivery",
            "mean_wait_per_ride": "wait/ride",
            "total_queue": "queueing",
            "total_payment": "payment",
        }
        for name, label in labels.items():
            mean, lo, hi = self.mean_ci(name)
            planned = self.planned.get(name, math.nan)
            lines.append(
                f"  {label:<10} {mean:10.1f}  [{lo:.1f}, {hi:.1f}]   planned {planned:.1f}"
            )
        if self.ground_hold is not None and self.ground_hold.any():
            mean, lo, hi = self.mean_ci("ground_hold")
            lines.append(f"  {'at depots':<10} {mean:10.1f}  [{lo:.1f}, {hi:.1f}]   (ground holds)")
        return "\n".join(lines)


_METRICS = (
    "makespan",
    "mean_delivery_time",
    "total_wait",
    "total_queue",
    "total_payment",
    "mean_wait_per_ride",
)


def _mean_ci(values: np.ndarray, z: float) -> tuple[float, float, float]:
    values = values[np.isfinite(values)]
    if values.size == 0:
        return math.nan, math.nan, math.nan
    mean = float(values.mean())
    half = z * float(values.std(ddof=1)) / math.sqrt(values.size) if values.size > 1 else 0.0
    return mean, mean - half, mean + half


def paired_difference(
    a: SimulationResult, b: SimulationResult, name: str = "makespan", *, z: float = _Z95
) -> tuple[float, float, float]:
    """Mean of ``b − a`` run by run for metric ``name``, with its 95 % interval.

    Both results must come from the same plan, seed and number of runs, so that run
    ``r`` saw the same vehicles under both policies (paired comparison).
    """
    if a.runs != b.runs or a.seed != b.seed:
        raise InvalidInputError("paired results need the same seed and number of runs")
    diff = np.asarray(getattr(b, name), dtype=float) - np.asarray(getattr(a, name), dtype=float)
    return _mean_ci(diff, z)


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def alpha_by_interchange(scenario: Any) -> dict[str, float]:
    """Map plan interchange ids ``"i0"``.. to the scenario network's ``alpha``."""
    alpha = np.asarray(scenario.network.alpha, dtype=np.float64)
    return {f"i{k}": float(a) for k, a in enumerate(alpha)}


def simulate_plan(
    plan: Plan,
    *,
    alpha: Mapping[str, float] | None = None,
    pricing: PricingParams | None = None,
    runs: int = 100,
    seed: int = 0,
    policy: str = "open_loop",
    options: ReplanOptions | None = None,
    waits: WaitSource | None = None,
    context: ExecutionContext | None = None,
    verify: bool = False,
) -> SimulationResult:
    """Execute ``plan`` ``runs`` times with random vehicles and costs under ``policy``.

    Parameters
    ----------
    plan
        A plan (see :mod:`uavhitch.plan`); it should be valid (:mod:`uavhitch.verify`).
    alpha
        Per-slot vehicle probability of every interchange that a ride boards at,
        keyed by plan node id (see :func:`alpha_by_interchange`).
    pricing
        Stage I parameters: ``b``, ``rho`` (the price schedule) and ``slot_seconds``.
    runs
        Number of independent executions, >= 1.
    seed
        Seed of the random streams; same inputs and seed, same result. Run ``r`` gets
        the same draws under every policy.
    policy
        ``open_loop`` (default), ``ordered`` or ``replan`` (:data:`uavhitch.execute.POLICIES`).
    options
        Options of ``replan``.
    waits
        A wait model instead of ``alpha`` and ``pricing`` (e.g.
        :class:`uavhitch.execute.FixedWaits`).
    context
        Precomputed :func:`uavhitch.execute.execution_context` for ``replan``.
    verify
        Check every executed run with :func:`uavhitch.verify.verify_plan` and count
        the invalid ones in ``invalid_runs``.

    Raises
    ------
    InvalidInputError
        ``runs < 1``, an unknown policy, or an interchange that a ride boards at has
        no alpha in (0, 1].
    """
    from uavhitch._limits import MAX_RUNS, check_count
    from uavhitch.verify import verify_plan

    check_count(
        "runs",
        runs,
        minimum=1,
        maximum=MAX_RUNS,
        why="about 23 ms per run for 100 packages here: 10,000 runs take 4 minutes",
    )
    boards = sorted(
        {leg.from_ for _, s in plan.subtasks() for leg in s.legs if isinstance(leg, RideLeg)}
    )
    if waits is None:
        if alpha is None or pricing is None:
            raise InvalidInputError("simulate_plan needs alpha and pricing, or waits")
        stage1 = StageIWaits(alpha, pricing)
        stage1.check(boards)
        if policy == "replan":  # re-planned rides may board at any interchange
            stage1.check([k for k, n in plan.nodes.items() if n.kind == "interchange"])
        waits = stage1
        if any(r.departures is not None for r in plan.routes.values()):
            waits = TimetableWaits(plan, stage1)
    if policy == "replan" and context is None:
        context = execution_context(plan)
    planned = _planned(plan)
    rows = []
    invalid = 0
    first: Plan | None = None
    for r in range(runs):
        ex = execute_plan(
            plan, policy=policy, waits=waits, seed=seed, run=r, options=options, context=context
        )
        if verify:
            violations = verify_plan(ex)
            if violations:
                invalid += 1
                logger.warning("run %d (%s) is invalid: %s", r, policy, violations[0])
        if first is None:
            first = ex
        m = ex.metrics
        n_rides = int(m["rides"])
        rows.append(
            (
                ex.makespan,
                float(m["mean_delivery_time"]) if ex.delivered else math.nan,
                float(m["total_wait_time"]),
                float(m["total_hold_time"]),
                float(m["payment"]),
                float(m["total_wait_time"]) / n_rides if n_rides else math.nan,
                float(m.get("ground_hold_time", 0.0)),
            )
        )
    cols = np.asarray(rows, dtype=np.float64).T
    return SimulationResult(
        makespan=cols[0],
        mean_delivery_time=cols[1],
        total_wait=cols[2],
        total_queue=cols[3],
        total_payment=cols[4],
        mean_wait_per_ride=cols[5],
        rides=int(planned.pop("rides")),
        planned=planned,
        seed=seed,
        policy=policy,
        invalid_runs=invalid if verify else None,
        executed=first,
        ground_hold=cols[6],
    )


def _planned(plan: Plan) -> dict[str, float]:
    planned_wait = [
        leg.depart - leg.board
        for _, s in plan.subtasks()
        for leg in s.legs
        if isinstance(leg, RideLeg)
    ]
    delivered = [s for _, s in plan.subtasks() if s.package is not None]
    return {
        "makespan": plan.makespan,
        "mean_delivery_time": _mean([_reach_time(s) - s.start for s in delivered]),
        "total_wait": float(sum(planned_wait)),
        "total_queue": float(
            sum(
                leg.end - leg.start
                for _, s in plan.subtasks()
                for leg in s.legs
                if isinstance(leg, HoldLeg)
            )
        ),
        "total_payment": float(plan.metrics.get("expected_payment", math.nan)),
        "mean_wait_per_ride": _mean(planned_wait),
        "rides": float(len(planned_wait)),
    }


def _mean(values: list[float]) -> float:
    return float(np.mean(values)) if values else math.nan


def _reach_time(subtask: Any) -> float:
    for leg in subtask.legs:
        if isinstance(leg, FlyLeg) and leg.to == subtask.package:
            return leg.arrive
    return math.nan
