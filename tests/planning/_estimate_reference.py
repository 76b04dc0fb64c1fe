"""The former Layer 1 estimate, kept as the reference of the vectorised one.

``3K`` searches over the whole point set with
:func:`uavhitch.planning.search.earliest_arrivals` (the code of
``uavhitch.planning.estimate.estimate_passage_times`` before the vectorised version):
depot to every package, depot to every depot, and every package to a depot in one
search of the reversed graph.
"""

from __future__ import annotations

import math

import numpy as np

from uavhitch.planning.search import earliest_arrivals
from uavhitch.planning.space import SearchSpace


def reference_passage_times(
    space: SearchSpace, *, leg_budget: float | None = None, max_rides: int | None = None
) -> np.ndarray:
    """The dense ``(K+M, K+M)`` estimate, as computed before the vectorised version."""
    if leg_budget is None:
        leg_budget = (
            space.flight_budget / 2.0 if space.budget_mode == "per_leg" else space.flight_budget
        )
    k, m = space.n_depots, space.n_packages
    n = k + m
    times = np.full((n, n), math.inf)
    np.fill_diagonal(times, 0.0)
    depots = list(range(k))
    packages = list(range(k, n))
    for d in depots:
        if packages:
            for p, t in earliest_arrivals(
                space, d, packages, 0.0, leg_budget, max_rides=max_rides
            ).items():
                times[d, p] = t
        others = [e for e in depots if e != d]
        if others:
            for p, t in earliest_arrivals(
                space, d, others, 0.0, space.flight_budget, max_rides=max_rides
            ).items():
                times[d, p] = t
    if packages:
        for d in depots:
            for p, t in earliest_arrivals(
                space, d, packages, 0.0, leg_budget, max_rides=max_rides, reverse=True
            ).items():
                times[p, d] = t
    return times
