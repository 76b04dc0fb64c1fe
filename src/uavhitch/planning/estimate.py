"""Layer 1's predicted passage times (Section IV: the weights w_uv of G_A).

:func:`estimate_passage_times` gives the matrix over the allocation graph's points,
depots first, then packages: the shortest multimodal time (flights and rides, each
ride costing W_i plus the vehicle time) from each depot to each package, from each
package to each depot and between depots (repositions), within the flight budget and
ignoring occupancy, with ``2K`` forward searches (depot to every package, depot to
every depot) and ``K`` searches of the reversed graph (every package to a depot).
Unreachable pairs are ``inf``; package-to-package entries are
``inf`` (Layer 1 never uses them) and the diagonal is 0.
"""

from __future__ import annotations

import math

import numpy as np

from uavhitch.errors import InvalidInputError
from uavhitch.planning.search import SearchCounters, earliest_arrivals
from uavhitch.planning.space import SearchSpace

__all__ = ["estimate_passage_times"]


def estimate_passage_times(
    space: SearchSpace,
    *,
    leg_budget: float | None = None,
    max_rides: int | None = None,
    counters: SearchCounters | None = None,
) -> np.ndarray:
    """The ``(K+M, K+M)`` predicted passage-time matrix (s), depots first.

    Parameters
    ----------
    space
        The search space.
    leg_budget
        Flight allowed for one depot↔package leg. Default: T̄/2 in ``per_leg`` mode
        (the paper's predicted passage time), T̄ in ``round_trip`` mode (a leg may use
        the whole battery there, so the estimate is a lower bound on what a round
        trip can achieve). Depot-to-depot moves always get T̄ (plan rule 7).
    max_rides
        Rides per leg (``None``: unlimited, as CABPS; 1: single hop; 0: direct).
    counters
        Accumulates search work.

    Returns
    -------
    numpy.ndarray
        ``times[u, v]``: ``inf`` where unreachable.
    """
    if leg_budget is None:
        leg_budget = (
            space.flight_budget / 2.0 if space.budget_mode == "per_leg" else space.flight_budget
        )
    if not (isinstance(leg_budget, (int, float)) and math.isfinite(leg_budget) and leg_budget > 0):
        raise InvalidInputError(f"leg_budget must be a finite number > 0, got {leg_budget!r}")
    k, m = space.n_depots, space.n_packages
    n = k + m
    times = np.full((n, n), math.inf)
    np.fill_diagonal(times, 0.0)
    depots = list(range(k))
    packages = list(range(k, n))
    for d in depots:
        if packages:
            for p, t in earliest_arrivals(
                space, d, packages, 0.0, leg_budget, max_rides=max_rides, counters=counters
            ).items():
                times[d, p] = t
        others = [e for e in depots if e != d]
        if others:
            for p, t in earliest_arrivals(
                space, d, others, 0.0, space.flight_budget, max_rides=max_rides, counters=counters
            ).items():
                times[d, p] = t
    # every package to depot d in one search of the reversed (static) graph
    if packages:
        for d in depots:
            for p, t in earliest_arrivals(
                space,
                d,
                packages,
                0.0,
                leg_budget,
                max_rides=max_rides,
                reverse=True,
                counters=counters,
            ).items():
                times[p, d] = t
    return times
