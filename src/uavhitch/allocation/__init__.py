"""Layer 1: task allocation -- minimum connecting tours (paper, Sec. IV, Algorithm 2).

:func:`allocate` turns a matrix of estimated passage times between depots and packages
into one ordered list of subtasks ``(d, g, d')`` per UAV, minimising the largest UAV
cost (makespan), and reports a provable lower bound and the optimality gap.

Methods (registry :data:`METHODS`; ``method=`` takes a name or a function):

``"mct"`` (default)
    Algorithm 2 (min-cost circulation P1, merge, Euler tour) followed by an optimal
    split of the tour, depot re-choice and local search; never worse than the paper's
    split.
``"mct_paper"``
    Algorithm 2 as the paper describes it (split: fill each UAV to ``|T|/N``).
``"routing"``
    OR-Tools routing with a global-span objective (time-limited baseline).
``"exact"``
    Dynamic programming, exact, for tiny instances (``M <= 10``).

The problem solved is defined in :mod:`uavhitch.allocation.bounds`: every UAV may start
at any depot and end at any depot; an empty UAV costs 0. Depots that cannot all reach
each other by empty moves are split into depot groups, each solved on its own with a
min-max fleet split (:mod:`uavhitch.allocation.groups`); packages that cannot be served
are reported with their reason (``Allocation.excluded_reasons``), never dropped.

Examples
--------
>>> import numpy as np
>>> from uavhitch.allocation import allocate
>>> t = np.array([[0, 5, 1, 9], [5, 0, 9, 1], [1, 9, 0, 9], [9, 1, 9, 0]], float)
>>> a = allocate(t, depots=[0, 1], packages=[2, 3], n_uavs=2)
>>> a.tours
(((0, 2, 0),), ((1, 3, 1),))
>>> a.makespan, a.lower_bound
(2.0, 2.0)
"""

from __future__ import annotations

import enum
import itertools
import logging
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Protocol

import numpy as np

from uavhitch._limits import MAX_UAVS, check_count, check_number, check_seed
from uavhitch.allocation._validate import (
    REASON_NO_ROUND_TRIP,
    Instance,
    UnservableError,
    validate_instance,
)
from uavhitch.allocation.bounds import PaperBound, lower_bound, paper_bound
from uavhitch.allocation.circulation import min_cost_circulation
from uavhitch.allocation.exact import solve_exact
from uavhitch.allocation.groups import depot_groups, reasons_mapping, solve_groups
from uavhitch.allocation.mct import MethodResult, solve_mct, solve_mct_paper
from uavhitch.allocation.model import Subtask, WalkModel
from uavhitch.errors import InvalidInputError
from uavhitch.passage import PassageTimes

__all__ = [
    "METHODS",
    "Allocation",
    "AllocationMethod",
    "AllocationStatus",
    "Instance",
    "MethodResult",
    "PassageTimes",
    "Subtask",
    "UnservableError",
    "WalkModel",
    "allocate",
    "tour_cost",
    "validate_instance",
]

logger = logging.getLogger(__name__)

Tour = tuple[Subtask, ...]

OPTIMAL_RTOL = 1e-6  # status OPTIMAL when the makespan is this close to the lower bound


class AllocationStatus(enum.Enum):
    """How good an :class:`Allocation` is known to be."""

    OPTIMAL = "optimal"  # proved: exact solver, or makespan <= lower bound * (1 + 1e-6)
    FEASIBLE = "feasible"  # valid, with the optimality gap reported

    def __str__(self) -> str:
        return self.value


class AllocationMethod(Protocol):
    """Signature shared by the allocation methods of :data:`METHODS`."""

    def __call__(
        self, model: WalkModel, *, seed: int = 0, time_limit: float | None = None
    ) -> MethodResult: ...


def _exact_method(
    model: WalkModel, *, seed: int = 0, time_limit: float | None = None
) -> MethodResult:
    res = solve_exact(model)
    tours = [model.subtasks(list(o)) for o in res.orders]
    return MethodResult(tours=tours, stats={"exact_makespan": res.makespan}, proven_optimal=True)


def _routing_method(
    model: WalkModel, *, seed: int = 0, time_limit: float | None = None
) -> MethodResult:
    from uavhitch.allocation.routing import solve_routing

    return solve_routing(model, seed=seed, time_limit=time_limit)


METHODS: Mapping[str, AllocationMethod] = MappingProxyType(
    {
        "mct": solve_mct,
        "mct_paper": solve_mct_paper,
        "routing": _routing_method,
        "exact": _exact_method,
    }
)


def tour_cost(times: np.ndarray | PassageTimes, tour: Sequence[Subtask]) -> float:
    """Cost of one UAV's subtasks: ``sum times[d,g] + times[g,d']`` (``times[d,d']`` if empty)."""
    return tour_costs(times, [tour])[0]


def tour_costs(
    times: np.ndarray | PassageTimes, tours: Sequence[Sequence[Subtask]]
) -> tuple[float, ...]:
    """:func:`tour_cost` of every tour: the subtask costs of all tours in one
    fancy-indexing call each, then summed per tour in tour order (the same float
    operations as one subtask at a time)."""
    flat = [s for t in tours for s in t]
    n = len(flat)
    if n == 0:
        return tuple(0.0 for _ in tours)
    a = np.fromiter((s[0] for s in flat), dtype=np.int64, count=n)
    b = np.fromiter((s[2] if s[1] is None else s[1] for s in flat), np.int64, count=n)
    c = np.fromiter((s[2] for s in flat), dtype=np.int64, count=n)
    real = np.fromiter((s[1] is not None for s in flat), dtype=bool, count=n)
    first = np.asarray(times[a, b], dtype=np.float64)
    second = np.zeros(n)
    if real.any():
        second[real] = np.asarray(times[b[real], c[real]], dtype=np.float64)
    costs = np.where(real, first + second, first).tolist()
    out = []
    pos = 0
    for t in tours:
        total = 0.0
        for x in costs[pos : pos + len(t)]:
            total += x
        pos += len(t)
        out.append(total)
    return tuple(out)


@dataclass(frozen=True)
class Allocation:
    """Result of :func:`allocate`.

    Attributes
    ----------
    tours
        Exactly ``n_uavs`` tuples (some possibly empty) of subtasks ``(d, g, d')`` in the
        caller's indices; ``g is None`` marks an empty move ``d -> d'``. Consecutive
        subtasks are continuous (``d`` of the next is ``d'`` of the previous).
    costs
        Cost of each UAV, recomputed from ``times``.
    makespan
        ``max(costs)``.
    lower_bound
        Provable lower bound on the optimal makespan (:mod:`uavhitch.allocation.bounds`).
    gap
        ``(makespan - lower_bound) / lower_bound`` (0 if both are 0).
    status
        :class:`AllocationStatus`.
    method
        Name of the method used.
    runtime
        Wall-clock seconds of the whole call.
    unreachable
        Sorted packages (caller's indices) in no tour: no finite round trip from any
        depot, only one-way trips between depot groups, or a depot group without a UAV
        (:mod:`uavhitch.allocation.groups`); the reason of each is in
        ``excluded_reasons``.
    paper_bound
        ``alpha``, ``beta``, ``gamma`` of the paper's bound (MCT methods), else ``None``.
    stats
        Method counters (circulation cost, split makespans, moves, ...); a plain dict
        so that the result pickles (treat it as read-only). With several depot groups
        the counters are summed over the groups (maxima for ``*makespan``) and
        ``depot_groups``, ``served_depot_groups``, ``split_lower_bound`` are added.
    excluded_reasons
        Package (caller's index) -> why it is in no tour; keys = ``unreachable``. A plain
        dict (read-only by convention) so that the result pickles.
    """

    tours: tuple[Tour, ...]
    costs: tuple[float, ...]
    makespan: float
    lower_bound: float
    gap: float
    status: AllocationStatus
    method: str
    runtime: float
    unreachable: tuple[int, ...] = ()
    paper_bound: PaperBound | None = None
    stats: Mapping[str, float] = field(default_factory=dict)
    excluded_reasons: Mapping[int, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.excluded_reasons and set(self.excluded_reasons) != set(self.unreachable):
            raise InvalidInputError(
                "Allocation.excluded_reasons must give a reason for exactly the unreachable"
            )
        if len(self.costs) != len(self.tours):
            raise InvalidInputError("Allocation needs one cost per tour")
        if self.tours and not math.isclose(
            self.makespan, max(self.costs), rel_tol=1e-12, abs_tol=1e-12
        ):
            raise InvalidInputError("Allocation.makespan must equal max(costs)")
        if self.lower_bound < 0 or math.isnan(self.lower_bound):
            raise InvalidInputError("Allocation.lower_bound must be >= 0")
        for n, tour in enumerate(self.tours):
            for a, b in itertools.pairwise(tour):
                if a[2] != b[0]:
                    raise InvalidInputError(f"tour {n} is not continuous at {a} -> {b}")

    @property
    def n_uavs(self) -> int:
        """Number of UAVs (tours, some possibly empty)."""
        return len(self.tours)

    @property
    def total_cost(self) -> float:
        """Sum of the UAV costs."""
        return float(sum(self.costs))

    def summary(self) -> str:
        """A short human-readable report."""
        served = sum(1 for t in self.tours for s in t if s[1] is not None)
        used = sum(1 for t in self.tours if t)
        lines = [
            f"allocation ({self.method}): {self.status.value}",
            f"  packages served: {served}, unreachable: {len(self.unreachable)}",
            f"  UAVs used: {used} of {self.n_uavs}",
            f"  makespan: {self.makespan:.6g}   lower bound: {self.lower_bound:.6g}   "
            f"gap: {100 * self.gap:.3f} %",
            f"  total cost: {self.total_cost:.6g}   runtime: {self.runtime:.4f} s",
        ]
        if self.paper_bound is not None:
            pb = self.paper_bound
            lines.append(
                f"  paper bound terms: alpha={pb.alpha} beta={pb.beta:.6g} gamma={pb.gamma:.6g}"
            )
        return "\n".join(lines)


def _to_global(inst: Instance, tour: list[Subtask]) -> Tour:
    dep, pkg = inst.depots, inst.packages
    return tuple((int(dep[a]), None if g is None else int(pkg[g]), int(dep[b])) for a, g, b in tour)


_UAVS_WHY = "one tour per UAV; 10,000,000 UAVs did not finish in an hour"


def allocate(
    times: np.ndarray | PassageTimes,
    depots: Sequence[int],
    packages: Sequence[int],
    n_uavs: int,
    *,
    method: str | AllocationMethod = "mct",
    seed: int = 0,
    time_limit: float | None = None,
) -> Allocation:
    """Allocate packages to UAVs minimising the makespan (paper, Algorithm 2).

    Parameters
    ----------
    times
        Square matrix of estimated passage times between allocation-graph points
        (need not be symmetric; ``inf`` where there is no way; ``>= 0``), or its
        depot/package blocks as a :class:`PassageTimes` (depots ``0..K-1``, packages
        ``K..K+M-1``; no packages × packages array, for large instances).
    depots, packages
        Disjoint lists of distinct indices into ``times``.
    n_uavs
        Number of UAVs ``N >= 1``.
    method
        A name from :data:`METHODS` or a function with the :class:`AllocationMethod`
        signature.
    seed
        Seed for methods with randomness (``"mct"``'s perturbations on small instances);
        the same inputs and seed give the same allocation.
    time_limit
        Seconds for time-limited methods (``"routing"``); ignored by the others. With
        several depot groups it applies to each group solve.

    Returns
    -------
    Allocation

    Raises
    ------
    InvalidInputError
        For bad input (the message names every problem) or an unknown method; also a
        seed outside ``[0, 2**63 - 1]``, a ``time_limit`` that is not a finite number
        > 0, and more than ``MAX_UAVS`` (100,000) UAVs (:mod:`uavhitch._limits`).
    UnservableError
        (an :class:`~uavhitch.errors.InfeasibleError`) only if NO package can be
        allocated at all; its ``reasons`` maps every package to why. Callers that must
        always produce a plan (:func:`uavhitch.planning.pipeline.plan_scenario`) catch it
        and record every package as failed with its reason.

    Notes
    -----
    When the depots cannot all reach each other by empty moves they are split into
    depot groups, solved separately with a min-max fleet split, and the packages that no
    group can serve are excluded with a reason (:mod:`uavhitch.allocation.groups`; the
    ``paper_bound`` is then ``None``). With all depots mutually reachable the result is
    exactly that of Algorithm 2 on the whole instance.
    """
    t0 = time.perf_counter()
    if isinstance(method, str):
        if method not in METHODS:
            raise InvalidInputError(
                f"unknown allocation method {method!r}; choose one of {sorted(METHODS)}"
            )
        name, func = method, METHODS[method]
    elif callable(method):
        name, func = getattr(method, "__name__", "custom"), method
    else:
        raise InvalidInputError(f"method must be a name or a function, got {method!r}")
    check_seed(seed)
    if time_limit is not None:
        check_number("time_limit", time_limit, minimum=0.0, exclusive_minimum=True)
    if isinstance(n_uavs, int | np.integer) and not isinstance(n_uavs, bool) and n_uavs > 1:
        # the lower bound is one of validate_instance's problems, reported with the others
        check_count("n_uavs", n_uavs, minimum=1, maximum=MAX_UAVS, why=_UAVS_WHY)
    inst = validate_instance(times, depots, packages, n_uavs)
    groups = depot_groups(inst.t_dd)
    pb: PaperBound | None = None
    if len(groups) > 1:
        return _allocate_groups(inst, groups, name, func, seed, time_limit, t0)
    excluded = dict.fromkeys(inst.unreachable, REASON_NO_ROUND_TRIP)
    model = WalkModel.build(inst)
    res = func(model, seed=seed, time_limit=time_limit)
    tours = [_to_global(inst, t) for t in res.tours]
    if len(tours) > inst.n_uavs:
        raise InvalidInputError(f"method {name!r} returned {len(tours)} tours for {n_uavs} UAVs")
    tours += [() for _ in range(inst.n_uavs - len(tours))]
    costs = tour_costs(inst.times, tours)
    makespan = max(costs)
    hub = min_cost_circulation(inst, model.dist, hub_capacity=inst.n_uavs, rounding="floor")
    lb, flow_lb, trip_lb = lower_bound(inst, hub)
    lb = min(lb, makespan) if res.proven_optimal else lb
    pb = paper_bound(inst, model.dist, res.n_merges) if res.n_merges is not None else None
    stats = dict(res.stats)
    stats.update({"flow_lower_bound": flow_lb, "trip_lower_bound": trip_lb})
    return _finish(inst, name, tours, lb, res.proven_optimal, excluded, pb, stats, t0)


def _finish(
    inst: Instance,
    name: str,
    tours: list[Tour],
    lb: float,
    proven_optimal: bool,
    excluded: dict[int, str],
    pb: PaperBound | None,
    stats: dict[str, float],
    t0: float,
) -> Allocation:
    costs = tour_costs(inst.times, tours)
    makespan = max(costs)
    gap = (makespan - lb) / lb if lb > 0 else (0.0 if makespan == 0 else math.inf)
    status = (
        AllocationStatus.OPTIMAL
        if proven_optimal or makespan <= lb * (1 + OPTIMAL_RTOL)
        else AllocationStatus.FEASIBLE
    )
    runtime = time.perf_counter() - t0
    logger.info(
        "allocate(%s): M=%d K=%d N=%d makespan %.6g lb %.6g gap %.3f%% in %.4f s",
        name,
        inst.n_packages,
        inst.n_depots,
        inst.n_uavs,
        makespan,
        lb,
        100 * gap,
        runtime,
    )
    return Allocation(
        tours=tuple(tours),
        costs=costs,
        makespan=makespan,
        lower_bound=lb,
        gap=gap,
        status=status,
        method=name,
        runtime=runtime,
        unreachable=tuple(sorted(excluded)),
        paper_bound=pb,
        stats=stats,
        excluded_reasons=reasons_mapping(excluded),
    )


def _allocate_groups(
    inst: Instance,
    groups: list[np.ndarray],
    name: str,
    func: AllocationMethod,
    seed: int,
    time_limit: float | None,
    t0: float,
) -> Allocation:
    """Several depot groups (:mod:`uavhitch.allocation.groups`); one solve per group size."""

    def solve(model: WalkModel) -> tuple[list[list[Subtask]], bool, dict[str, float]]:
        res = func(model, seed=seed, time_limit=time_limit)
        if len(res.tours) > model.inst.n_uavs:
            raise InvalidInputError(
                f"method {name!r} returned {len(res.tours)} tours for {model.inst.n_uavs} UAVs"
            )
        return res.tours, res.proven_optimal, dict(res.stats)

    out = solve_groups(inst, groups, solve)
    if not out.tours:
        raise UnservableError(
            f"no package can be allocated: {len(out.excluded)} package(s) excluded "
            f"(depots form {len(groups)} groups that cannot reach each other)",
            out.excluded,
        )
    tours = list(out.tours) + [() for _ in range(inst.n_uavs - len(out.tours))]
    makespan = max(tour_costs(inst.times, tours))
    lb = min(out.lower_bound, makespan) if out.proven_optimal else out.lower_bound
    stats = dict(out.stats)
    stats.update({"flow_lower_bound": out.flow_bound, "trip_lower_bound": out.trip_bound})
    return _finish(inst, name, tours, lb, out.proven_optimal, out.excluded, None, stats, t0)
