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
The search (cheapest-arc start, guided local search) stops at ``time_limit`` seconds,
so its result can vary with machine load; ``seed`` is not used by OR-Tools here.
"""

from __future__ import annotations

import logging

import numpy as np
from ortools.constraint_solver import pywrapcp, routing_enums_pb2

from uavhitch.allocation.mct import MethodResult
from uavhitch.allocation.model import WalkModel
from uavhitch.errors import SearchTimeoutError

__all__ = ["DEFAULT_TIME_LIMIT", "solve_routing"]

logger = logging.getLogger(__name__)

DEFAULT_TIME_LIMIT = 1.0
_SPAN_COEFFICIENT = 100


def solve_routing(
    model: WalkModel, *, seed: int = 0, time_limit: float | None = None
) -> MethodResult:
    """Solve the min-max allocation with OR-Tools routing (time-limited baseline).

    Parameters
    ----------
    model
        Cost model of the instance.
    seed
        Unused (kept for the common method signature).
    time_limit
        Search time in seconds (default :data:`DEFAULT_TIME_LIMIT`).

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
    sol = routing.SolveWithParameters(params)
    if sol is None:
        raise SearchTimeoutError(f"OR-Tools routing found no solution in {limit} s")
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
        stats={"time_limit": limit, "objective": float(sol.ObjectiveValue())},
    )
