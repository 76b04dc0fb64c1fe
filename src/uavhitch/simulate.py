"""Stochastic execution of a plan: random vehicles, private costs, real queues.

A plan is made with each interchange's *expected* waiting time W_i. This module
replays it the way it would happen (paper Section III, eq 1): while a UAV waits at
interchange i, in every slot of ``slot_seconds`` a suitable vehicle passes with
probability ``alpha_i``; its private cost is drawn from U[0, b]; it accepts when the
cost is at most the posted price ``p(n)`` of the n-th slot of this wait (the
box-constrained infinite-horizon schedule of :mod:`uavhitch.pricing`). The UAV leaves
after ``N`` failed slots (the accepting slot not counted, as in ``E[N]``), pays
``p(N)``, and rides for the route's road time. At most ``capacity`` UAVs occupy an
interchange at once; one that finds it full queues first come, first served
(occupying nothing, using no flight). Flights take their planned time. Every UAV
starts its first subtask at its planned start and each later one as soon as the
previous one is done, so delays propagate.

Planned holds are not replayed: real queueing replaces them. Failed packages stay
failed. The result compares the realised makespan, delivery times, waits and
payments with the plan's, with confidence intervals over the runs.
"""

from __future__ import annotations

import heapq
import logging
import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavhitch.errors import InvalidInputError
from uavhitch.plan import FlyLeg, HoldLeg, Plan, RideLeg
from uavhitch.pricing import PricingParams, infinite_horizon_schedule

__all__ = ["SimulationResult", "WaitSampler", "alpha_by_interchange", "simulate_plan"]

logger = logging.getLogger(__name__)

_RELEASE, _ARRIVE = 0, 1  # at equal times a release frees the slot before a request


class WaitSampler:
    """Draws ``N`` (failed slots before acceptance) and the price paid, for one alpha.

    Uses the exact survival of the box-constrained infinite-horizon schedule: the
    acceptance probability in slot n is ``pi_n = alpha * min(p(n), b) / b``; past the
    schedule's stored prices the price is its constant tail, so the tail of ``N`` is
    geometric and is drawn exactly.
    """

    def __init__(self, alpha: float, pricing: PricingParams) -> None:
        schedule = infinite_horizon_schedule(alpha, b=pricing.b, rho=pricing.rho)
        self.prices = np.asarray(schedule.prices, dtype=np.float64)
        b = pricing.b
        self.accept = alpha * np.minimum(self.prices, b) / b
        self.tail_price = float(schedule.tail_price)
        self.tail_accept = alpha * min(self.tail_price, b) / b
        # survival[n] = P(N >= n) for n = 0..L
        self.survival = np.concatenate(([1.0], np.cumprod(1.0 - self.accept)))

    def expected_slots(self) -> float:
        """E[N] from the same survival function (cross-check of the sampler)."""
        head = float(self.survival[1:].sum())
        tail = self.survival[-1] * (1.0 - self.tail_accept) / self.tail_accept
        return head + float(tail)

    def draw(self, rng: np.random.Generator) -> tuple[int, float]:
        """One wait: ``(N, price paid)``."""
        u = rng.random()
        # N = n exactly when survival[n + 1] < u <= survival[n]
        below = np.nonzero(self.survival[1:] < u)[0]
        if below.size:
            n = int(below[0])
            return n, float(self.prices[n])
        n_head = self.prices.size
        extra = int(rng.geometric(self.tail_accept)) - 1
        return n_head + extra, self.tail_price


@dataclass(frozen=True)
class SimulationResult:
    """Realised outcomes of ``runs`` stochastic executions of one plan.

    Arrays have one entry per run. ``planned`` holds the plan's own numbers.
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

    @property
    def runs(self) -> int:
        return int(self.makespan.size)

    def mean_ci(self, name: str, *, z: float = 1.959963984540054) -> tuple[float, float, float]:
        """Mean of a per-run metric and its normal 95 % confidence interval."""
        values = np.asarray(getattr(self, name), dtype=np.float64)
        values = values[np.isfinite(values)]
        if values.size == 0:
            return math.nan, math.nan, math.nan
        mean = float(values.mean())
        half = z * float(values.std(ddof=1)) / math.sqrt(values.size) if values.size > 1 else 0.0
        return mean, mean - half, mean + half

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: per metric mean and 95 % interval, beside the plan's."""
        out: dict[str, Any] = {"runs": self.runs, "seed": self.seed, "rides": self.rides}
        for name in (
            "makespan",
            "mean_delivery_time",
            "total_wait",
            "total_queue",
            "total_payment",
            "mean_wait_per_ride",
        ):
            mean, lo, hi = self.mean_ci(name)
            out[name] = {
                "mean": _finite(mean),
                "ci95": [_finite(lo), _finite(hi)],
                "planned": _finite(self.planned.get(name, math.nan)),
            }
        return out

    def summary(self) -> str:
        """Readable lines: realised vs planned."""
        lines = [f"simulated  {self.runs} runs (seed {self.seed}), {self.rides} rides per run"]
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
        return "\n".join(lines)


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def alpha_by_interchange(scenario: Any) -> dict[str, float]:
    """Map plan interchange ids ``"i0"``.. to the scenario network's ``alpha``."""
    alpha = np.asarray(scenario.network.alpha, dtype=np.float64)
    return {f"i{k}": float(a) for k, a in enumerate(alpha)}


@dataclass
class _Uav:
    legs: list[tuple[int, Any]]  # (subtask index, leg) with holds dropped
    starts: list[float]  # planned start of each subtask
    packages: list[str | None]
    pos: int = 0
    sub_start: float = 0.0
    ends: list[float] = field(default_factory=list)
    reached: list[float] = field(default_factory=list)


def simulate_plan(
    plan: Plan,
    *,
    alpha: Mapping[str, float],
    pricing: PricingParams,
    runs: int = 100,
    seed: int = 0,
) -> SimulationResult:
    """Replay ``plan`` ``runs`` times with random vehicles and costs.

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
        Seed of ``numpy.random.default_rng``; same inputs and seed, same result.

    Raises
    ------
    InvalidInputError
        ``runs < 1``, or an interchange that a ride boards at has no alpha in (0, 1].
    """
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise InvalidInputError(f"runs must be an integer >= 1, got {runs!r}")
    boards = sorted(
        {leg.from_ for _, s in plan.subtasks() for leg in s.legs if isinstance(leg, RideLeg)}
    )
    samplers: dict[str, WaitSampler] = {}
    for node in boards:
        a = alpha.get(node)
        if a is None or not (isinstance(a, (int, float)) and 0.0 < a <= 1.0):
            raise InvalidInputError(f"alpha of interchange {node!r} must be in (0, 1], got {a!r}")
        samplers[node] = WaitSampler(float(a), pricing)
    planned_wait = [
        leg.depart - leg.board
        for _, s in plan.subtasks()
        for leg in s.legs
        if isinstance(leg, RideLeg)
    ]
    delivered = [s for _, s in plan.subtasks() if s.package is not None]
    planned = {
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
    }
    rng = np.random.default_rng(seed)
    rows = [_run_once(plan, samplers, pricing, rng) for _ in range(runs)]
    cols = np.asarray(rows, dtype=np.float64).T
    return SimulationResult(
        makespan=cols[0],
        mean_delivery_time=cols[1],
        total_wait=cols[2],
        total_queue=cols[3],
        total_payment=cols[4],
        mean_wait_per_ride=cols[5],
        rides=len(planned_wait),
        planned=planned,
        seed=seed,
    )


def _mean(values: list[float]) -> float:
    return float(np.mean(values)) if values else math.nan


def _reach_time(subtask: Any) -> float:
    for leg in subtask.legs:
        if isinstance(leg, FlyLeg) and leg.to == subtask.package:
            return leg.arrive
    return math.nan


def _run_once(
    plan: Plan,
    samplers: Mapping[str, WaitSampler],
    pricing: PricingParams,
    rng: np.random.Generator,
) -> tuple[float, float, float, float, float, float]:
    slot = pricing.slot_seconds
    uavs: list[_Uav] = []
    for u in plan.uavs:
        legs = [
            (k, leg)
            for k, s in enumerate(u.subtasks)
            for leg in s.legs
            if not isinstance(leg, HoldLeg)
        ]
        uavs.append(
            _Uav(
                legs=legs,
                starts=[s.start for s in u.subtasks],
                packages=[s.package for s in u.subtasks],
                ends=[math.nan] * len(u.subtasks),
                reached=[math.nan] * len(u.subtasks),
            )
        )
    capacity = plan.params.capacity
    occupied: dict[str, int] = {}
    queues: dict[str, deque[tuple[float, int]]] = {}
    events: list[tuple[float, int, int, int]] = []  # (time, kind, seq, uav)
    seq = 0
    for n, uav in enumerate(uavs):
        if uav.starts:
            uav.sub_start = uav.starts[0]
            heapq.heappush(events, (uav.starts[0], _ARRIVE, seq, n))
            seq += 1
    total_wait = total_queue = total_payment = 0.0
    waits: list[float] = []
    release_of: dict[int, tuple[str, float]] = {}  # uav -> (interchange, ride time)

    def board(n: int, node: str, t: float) -> None:
        nonlocal seq, total_wait, total_payment
        occupied[node] = occupied.get(node, 0) + 1
        slots, price = samplers[node].draw(rng)
        wait = slots * slot
        total_wait += wait
        total_payment += price
        waits.append(wait)
        heapq.heappush(events, (t + wait, _RELEASE, seq, n))
        seq += 1

    while events:
        t, kind, _, n = heapq.heappop(events)
        uav = uavs[n]
        if kind == _RELEASE:
            node, ride = release_of.pop(n)
            occupied[node] -= 1
            queue = queues.get(node)
            if queue:
                since, m = queue.popleft()
                total_queue += t - since
                board(m, node, t)
            uav.pos += 1  # the ride leg is done once the vehicle arrives
            heapq.heappush(events, (t + ride, _ARRIVE, seq, n))
            seq += 1
            continue
        # the UAV is ready for its next leg at time t
        if uav.pos >= len(uav.legs):
            continue
        k, leg = uav.legs[uav.pos]
        prev_k = uav.legs[uav.pos - 1][0] if uav.pos else -1
        if k != prev_k:
            if prev_k >= 0:
                uav.ends[prev_k] = t
            uav.sub_start = t
        if isinstance(leg, FlyLeg):
            arrive = t + (leg.arrive - leg.depart)
            if leg.to == uav.packages[k]:
                uav.reached[k] = arrive
            uav.pos += 1
            if uav.pos == len(uav.legs):
                uav.ends[k] = arrive
            heapq.heappush(events, (arrive, _ARRIVE, seq, n))
            seq += 1
            continue
        # a ride: occupy the boarding interchange, or queue for it
        release_of[n] = (leg.from_, leg.arrive - leg.depart)
        if occupied.get(leg.from_, 0) < capacity:
            board(n, leg.from_, t)
        else:
            queues.setdefault(leg.from_, deque()).append((t, n))
    ends: list[float] = []
    deliveries: list[float] = []
    for uav in uavs:
        # a subtask whose last leg was a ride ends when the ride arrives
        if uav.legs and math.isnan(uav.ends[-1]):
            uav.ends[-1] = uav.sub_start
        ends.extend(e for e in uav.ends if math.isfinite(e))
        for k, package in enumerate(uav.packages):
            if package is not None and math.isfinite(uav.reached[k]):
                deliveries.append(uav.reached[k] - _start_of(uav, k))
    return (
        max(ends) if ends else 0.0,
        _mean(deliveries),
        total_wait,
        total_queue,
        total_payment,
        _mean(waits),
    )


def _start_of(uav: _Uav, k: int) -> float:
    if k == 0:
        return uav.starts[0]
    return uav.ends[k - 1]
