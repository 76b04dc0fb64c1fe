"""Algorithm 2 (TaskAllocation) of the paper, faithful and improved.

``solve_mct_paper``: MCC (P1; Algorithm 2, line 2) -> components (line 3) -> merge
through the cheapest depot pairs (lines 4–10) -> Euler tour ``T`` (line 11) -> the
paper's split (line 12: fill each UAV to ``|T|/N``). Line 1's allocation graph ``G_A``
is the matrix of passage times given to :func:`uavhitch.allocation.allocate`. Its makespan obeys
``<= |T|/N + gamma`` (Sec. IV-B).

``solve_mct``: the same tour ``T``, then (i) the optimal split of the cyclic tour into at
most ``N`` pieces (never worse than the paper's split), (ii) re-choosing every depot of
each piece (never worse), (iii) local search on the longest UAV, iterated with seeded
random perturbations on small instances, where a greedy min-max insertion is also
improved as a second start and the better one kept (never worse). The result is compared with the
paper's split and the better one is returned, so the paper's guarantee
``makespan <= OPT_closed + beta + gamma`` is kept.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from uavhitch.allocation.circulation import min_cost_circulation
from uavhitch.allocation.improve import (
    LocalSearchStats,
    greedy_insertion,
    iterated_local_search,
)
from uavhitch.allocation.model import Subtask, WalkModel
from uavhitch.allocation.split import piece_cost, split_optimal, split_paper
from uavhitch.allocation.tours import GiantTour, giant_tour

__all__ = ["MethodResult", "solve_mct", "solve_mct_paper"]

logger = logging.getLogger(__name__)

MAX_KICKS = 30  # perturbation rounds of the local search on small instances ...
KICK_WORK = 3000  # ... at most KICK_WORK // M of them ...
KICK_MAX_PACKAGES = 200  # ... and none above this many packages


@dataclass(frozen=True)
class MethodResult:
    """What an allocation method returns: subtasks per UAV (local indices) and counters."""

    tours: list[list[Subtask]]
    stats: dict[str, float] = field(default_factory=dict)
    n_merges: int | None = None
    proven_optimal: bool = False


def _items_to_subtasks(model: WalkModel, tour: GiantTour, idx: np.ndarray) -> list[Subtask]:
    out: list[Subtask] = []
    for i in idx.tolist():
        a, g, b = int(tour.tail[i]), int(tour.package[i]), int(tour.head[i])
        if g >= 0:
            out.append((a, g, b))
        else:
            out.extend(model.empty_chain(a, b))
    return out


def _tour(model: WalkModel) -> tuple[GiantTour, float]:
    inst = model.inst
    circ = min_cost_circulation(inst, model.dist)
    tour = giant_tour(circ, inst.t_dg, inst.t_gd, model.dist)
    logger.debug(
        "MCT: circulation %.6g, %d merges (+%.6g), |T| = %.6g, %d items",
        circ.cost,
        tour.n_merges,
        tour.merge_cost,
        tour.total,
        tour.cost.size,
    )
    return tour, circ.cost


def _pad(tours: list[list[Subtask]], n: int) -> list[list[Subtask]]:
    return tours + [[] for _ in range(n - len(tours))]


def solve_mct_paper(
    model: WalkModel, *, seed: int = 0, time_limit: float | None = None
) -> MethodResult:
    """Algorithm 2 with the paper's split (deterministic; ``seed``/``time_limit`` unused)."""
    n = model.inst.n_uavs
    tour, circ_cost = _tour(model)
    real = tour.package >= 0
    pieces = split_paper(tour.cost, real, n)
    tours = [_items_to_subtasks(model, tour, p) for p in pieces]
    stats = {"circulation_cost": circ_cost, "tour_cost": tour.total}
    return MethodResult(tours=_pad(tours, n), stats=stats, n_merges=tour.n_merges)


def solve_mct(
    model: WalkModel,
    *,
    seed: int = 0,
    time_limit: float | None = None,
    work_budget: float | None = None,
) -> MethodResult:
    """Algorithm 2 with the optimal split, depot re-choice and local search.

    Parameters
    ----------
    model
        Cost model of the instance.
    seed
        Seed of the perturbations of the iterated local search (same seed, same result).
    time_limit
        Unused; the local search has a deterministic work budget instead.
    work_budget
        Elementary operations the local search may spend (default
        :func:`~uavhitch.allocation.improve.local_search`'s, about a second at most).

    Returns
    -------
    MethodResult
    """
    inst = model.inst
    n = inst.n_uavs
    tour, circ_cost = _tour(model)
    model = model.with_dense()
    real = tour.package >= 0
    paper_pieces = split_paper(tour.cost, real, n)
    paper_ms = max(piece_cost(tour.cost, real, p) for p in paper_pieces)
    pieces = split_optimal(tour.cost, real, n, upper=paper_ms)
    split_ms = max(piece_cost(tour.cost, real, p) for p in pieces)
    orders = [tour.package[p][real[p]].tolist() for p in pieces]
    orders += [[] for _ in range(n - len(orders))]
    redepot_ms = max(model.order_cost(o) for o in orders)
    m = inst.n_packages
    small = m <= KICK_MAX_PACKAGES
    kicks = min(MAX_KICKS, KICK_WORK // m) if small else 0
    budget = 1.5e8 if work_budget is None else work_budget
    target = float((inst.t_dg.min(axis=0) + inst.t_gd.min(axis=1)).max())
    starts = [orders, greedy_insertion(model, n)] if small else [orders]
    best: tuple[list[list[int]], np.ndarray, LocalSearchStats] | None = None
    for k, start in enumerate(starts):  # each start improved; the best one kept
        res = iterated_local_search(
            model,
            start,
            seed=seed + k,
            kicks=kicks // len(starts),
            work_budget=budget / len(starts),
            target=target,
        )
        if best is None or res[1].max() < best[1].max():
            best = res
    if best is None:  # pragma: no cover - starts is never empty
        raise RuntimeError("no local search start")
    orders, costs, ls = best
    final_ms = float(costs.max())
    stats = {
        "circulation_cost": circ_cost,
        "tour_cost": tour.total,
        "paper_split_makespan": paper_ms,
        "optimal_split_makespan": split_ms,
        "redepot_makespan": redepot_ms,
        "local_search_moves": float(ls.moves),
        "local_search_link_evaluations": float(ls.link_evaluations),
    }
    # Each step is monotone, so the improved makespan can exceed the paper's only by
    # floating-point rounding (the same costs summed in another order, e.g. with one UAV
    # at one depot). Beyond that tolerance it would be a bug: keep the guard.
    if final_ms > paper_ms * (1.0 + 1e-9) + 1e-9:
        logger.warning("MCT improvement was worse than the paper's split; using the latter")
        tours = [_items_to_subtasks(model, tour, p) for p in paper_pieces]
    elif final_ms > paper_ms:  # equal up to rounding: the paper's pieces, silently
        tours = [_items_to_subtasks(model, tour, p) for p in paper_pieces]
    else:
        tours = [model.subtasks(o) for o in orders]
    return MethodResult(tours=_pad(tours, n), stats=stats, n_merges=tour.n_merges)
