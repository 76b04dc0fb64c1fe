"""Provable lower bounds on the optimal makespan and the paper's guarantee terms.

The problem bounded (the one :func:`uavhitch.allocation.allocate` solves and
:mod:`uavhitch.allocation.exact` solves exactly): ``N`` UAVs; each serves an ordered
(possibly empty) list of packages on a walk that starts at *any* depot, flies
``d -> g -> d'`` for each package and may move empty between depots, and ends at any
depot; the cost of a UAV is the total time of its walk; minimise the largest cost.

Lower bounds
------------
* ``flow / N``: take an optimal solution and close each UAV's walk through a hub node
  ``S`` (``end -> S -> start``, cost 0). The result is a feasible flow of the hub
  relaxation of P1 (:func:`uavhitch.allocation.circulation.min_cost_circulation` with
  ``hub_capacity=N``): every package entered once from a depot and left once to a
  depot, depots balanced, at most ``N`` units through ``S``. Hence the relaxation's
  optimum is ``<= sum of the N costs <= N * OPT``. Costs are rounded *down* before the
  integer solve, so ``integer optimum / scale`` is itself ``<=`` the real optimum.
  The paper's *closed* circulation P1 (no hub) is **not** a valid bound here: when a
  UAV may end at another depot than it started from, the closed circulation must pay
  for the way back (e.g. one package served ``d1 -> g -> d2`` with ``d2`` far from
  ``d1``). It bounds ``N * OPT_closed``, the optimum when every UAV must return to its
  start depot.
* ``max_g min_{d, d'} w[d, g] + w[g, d']``: some UAV serves ``g``.

The paper's guarantee (Sec. IV-B)
---------------------------------
``makespan <= |T|/N + gamma <= C_P1/N + beta + gamma <= OPT_closed + beta + gamma`` with
``beta = alpha / N * max_{d != d'} (D[d, d'] + D[d', d])`` (``alpha`` merges, ``D`` the
empty-move closure, which is ``<=`` the paper's ``w``) and
``gamma = max_{d, d', g} w[d, g] + w[g, d']`` over finite entries. Against the free-start
optimum ``OPT`` the closing of each walk can cost up to ``max D`` more, so then the
guarantee reads ``OPT + beta + gamma + max_{d, d'} D[d, d']``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavhitch.allocation._validate import Instance
from uavhitch.allocation.circulation import Circulation

__all__ = ["PaperBound", "lower_bound", "paper_bound"]

_SAFETY = 1e-12  # relative margin against floating-point division error


@dataclass(frozen=True)
class PaperBound:
    """The terms of the paper's bound ``makespan <= OPT + beta + gamma``."""

    alpha: int
    beta: float
    gamma: float
    closing: float  # max_{d, d'} D[d, d'], the extra term against the free-start OPT


def lower_bound(inst: Instance, hub: Circulation) -> tuple[float, float, float]:
    """The provable lower bound on the optimal makespan.

    Parameters
    ----------
    inst
        The instance.
    hub
        An optimal solution of the hub relaxation with ``hub_capacity = N`` solved with
        costs rounded down.

    Returns
    -------
    lb, flow_bound, trip_bound
        ``max(flow_bound, trip_bound)`` and its two parts.
    """
    flow = hub.integer_cost / hub.scale / inst.n_uavs * (1.0 - _SAFETY)
    trips = inst.t_dg.min(axis=0) + inst.t_gd.min(axis=1)
    trip = float(trips.max()) if trips.size else 0.0
    return max(flow, trip, 0.0), max(flow, 0.0), trip


def paper_bound(inst: Instance, dist: np.ndarray, n_merges: int) -> PaperBound:
    """``beta``, ``gamma`` (and the closing term) of the paper's bound for this instance."""
    k = dist.shape[0]
    off = ~np.eye(k, dtype=bool)
    pair = (dist + dist.T)[off]
    pair = pair[np.isfinite(pair)]
    beta = n_merges / inst.n_uavs * (float(pair.max()) if pair.size else 0.0)
    t_dg = np.where(np.isfinite(inst.t_dg), inst.t_dg, -np.inf)
    t_gd = np.where(np.isfinite(inst.t_gd), inst.t_gd, -np.inf)
    gamma = float((t_dg.max(axis=0) + t_gd.max(axis=1)).max())
    dd = dist[off]
    dd = dd[np.isfinite(dd)]
    closing = float(dd.max()) if dd.size else 0.0
    return PaperBound(alpha=n_merges, beta=beta, gamma=gamma, closing=closing)
