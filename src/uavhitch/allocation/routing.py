"""Baseline: OR-Tools vehicle routing with a global-span (min-max) objective.

The free-depot problem (:mod:`uavhitch.allocation.bounds`) is a min-max multiple TSP
on the packages: node 0 is a virtual depot standing for "any depot", the arc
``0 -> g`` costs ``min_d w[d, g]``, ``g -> 0`` costs ``min_d w[g, d]`` and ``g -> h``
costs ``link(g, h) = min_{d, d'} w[g, d] + D[d, d'] + w[d', h]`` (return to a depot,
maybe move empty, leave again). Every UAV is a vehicle from 0 to 0. A "time"
dimension accumulates these costs and ``SetGlobalSpanCostCoefficient`` penalises the
largest route (the makespan); the arc costs break ties towards a small total. The
depots are recovered from the argmins (:meth:`WalkModel.subtasks`).

Costs are scaled to integers (``scale = min(1000, 2**50 / ((M + 1) * max link))``,
rounded to nearest) for the solver only; the returned tours are costed in real times.
The search (cheapest-arc start, guided local search) is bounded by a fixed number
of solutions (:data:`DEFAULT_SOLUTION_LIMIT`, OR-Tools' ``solution_limit``), not by
wall time, so the same instance gives the same allocation on any machine and under
any load (the single-threaded OR-Tools search is deterministic for fixed
parameters). ``time_limit`` is only a safety cap; when the cap stops the search
before the solution budget is spent, the result depends on the machine, a warning is
logged and ``stats["reproducible"]`` is ``False``. ``seed`` is not used by OR-Tools.
"""

from __future__ import annotations

import logging
import time

import numpy as np
from ortools.constraint_solver import pywrapcp, routing_enums_pb2

from uavhitch.allocation.mct import MethodResult
from uavhitch.allocation.model import WalkModel
from uavhitch.errors import InvalidInputError, SearchTimeoutError

__all__ = ["DEFAULT_SOLUTION_LIMIT", "DEFAULT_TIME_LIMIT", "solve_routing"]

logger = logging.getLogger(__name__)

#: Solutions the guided local search may generate (its deterministic budget).
DEFAULT_SOLUTION_LIMIT = 300
#: Safety cap on wall time (s); a search stopped by it is not reproducible.
DEFAULT_TIME_LIMIT = 120.0
_SPAN_COEFFICIENT = 100


def solve_routing(
    model: WalkModel,
    *,
    seed: int = 0,
    time_limit: float | None = None,
    solution_limit: int = DEFAULT_SOLUTION_LIMIT,
) -> MethodResult:
    """Solve the min-max allocation with OR-Tools routing (a deterministic baseline).

    Parameters
    ----------
    model
        Cost model of the instance.
    seed
        Unused (kept for the common method signature).
    time_limit
        Safety cap on the search time in seconds (default :data:`DEFAULT_TIME_LIMIT`);
        the result is reproducible only when the solution budget ends the search.
    solution_limit
        Solutions the search may generate (default :data:`DEFAULT_SOLUTION_LIMIT`).

    Returns
    -------
    MethodResult

    Raises
    ------
    SearchTimeoutError
        If OR-Tools finds no solution within the time limit.
    """
    inst = model.inst
    m, n = inst.n_packages, inst.n_uavs
    limit = DEFAULT_TIME_LIMIT if time_limit is None else float(time_limit)
    if not (limit > 0 and np.isfinite(limit)):
        raise InvalidInputError(f"time_limit must be a finite number of seconds > 0, got {limit!r}")
    if (
        isinstance(solution_limit, bool)
        or not isinstance(solution_limit, int)
        or solution_limit < 1
    ):
        raise InvalidInputError(f"solution_limit must be an integer >= 1, got {solution_limit!r}")
    model = model.with_dense()
    order = np.concatenate([[m], np.arange(m)])  # node 0 = sentinel, node i+1 = package i
    cost = model.link_matrix(order, order)
    np.fill_diagonal(cost, 0.0)
    finite = np.isfinite(cost)
    max_link = float(cost[finite].max()) if finite.any() else 1.0
    scale = min(1000.0, 2**50 / ((m + 1) * max(max_link, 1e-300)))
    big = int(2**50 // (m + 2))
    icost = np.where(finite, np.rint(cost * scale), big).astype(np.int64)
    manager = pywrapcp.RoutingIndexManager(m + 1, n, 0)
    routing = pywrapcp.RoutingModel(manager)
    cb = routing.RegisterTransitMatrix(icost.tolist())
    routing.SetArcCostEvaluatorOfAllVehicles(cb)
    routing.AddDimension(cb, 0, 2**52, True, "time")
    routing.GetDimensionOrDie("time").SetGlobalSpanCostCoefficient(_SPAN_COEFFICIENT)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    )
    params.time_limit.FromMilliseconds(max(1, round(limit * 1000)))
    params.solution_limit = solution_limit
    started = time.perf_counter()
    sol = routing.SolveWithParameters(params)
    elapsed = time.perf_counter() - started
    if sol is None:
        raise SearchTimeoutError(f"OR-Tools routing found no solution in {limit} s")
    reproducible = elapsed < 0.95 * limit
    if not reproducible:
        logger.warning(
            "routing allocation stopped by its %.3g s safety time limit before its budget "
            "of %d solutions: the result depends on this machine's speed and load",
            limit,
            solution_limit,
        )
    orders: list[list[int]] = []
    for v in range(n):
        idx = routing.Start(v)
        seq: list[int] = []
        while not routing.IsEnd(idx):
            node = manager.IndexToNode(idx)
            if node:
                seq.append(int(node) - 1)
            idx = sol.Value(routing.NextVar(idx))
        orders.append(seq)
    costs = [model.order_cost(o) for o in orders]
    logger.debug("routing baseline: makespan %.6g after %.3g s", max(costs), limit)
    return MethodResult(
        tours=[model.subtasks(o) for o in orders],
        stats={
            "time_limit": limit,
            "solution_limit": solution_limit,
            "reproducible": reproducible,
            "objective": float(sol.ObjectiveValue()),
        },
    )
