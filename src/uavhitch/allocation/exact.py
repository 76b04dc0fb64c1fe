"""Exact Layer 1 optimum for tiny instances (tests and reference).

Solves the problem defined in :mod:`uavhitch.allocation.bounds` exactly: Held-Karp
dynamic programming gives, for every subset of packages, the cheapest walk serving it
(free start and end depots, best depots between packages through
:class:`~uavhitch.allocation.model.WalkModel` links); a second dynamic programme over
subsets then partitions the packages among at most ``N`` UAVs minimising the largest
walk. With ``closed=True`` every UAV must end at the depot it started from (the
setting in which P1 bounds the sum of the tours, used to check the paper's bound).
Work is ``O(2^M M^2 K + 3^M N)``: meant for ``M <= 10``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavhitch.allocation.model import WalkModel
from uavhitch.errors import InvalidInputError

__all__ = ["MAX_EXACT_PACKAGES", "ExactResult", "solve_exact"]

MAX_EXACT_PACKAGES = 10


@dataclass(frozen=True)
class ExactResult:
    """Optimal makespan and one optimal assignment (package orders per UAV)."""

    makespan: float
    orders: tuple[tuple[int, ...], ...]
    start_depots: tuple[int | None, ...]  # closed walks: the depot; free walks: None


def _held_karp(
    link: np.ndarray, first: np.ndarray, last: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cheapest walk per subset: ``first[g] + sum link + last[h]``; with parents."""
    m = first.size
    full = 1 << m
    f = np.full((full, m), np.inf)
    par = np.full((full, m), -1, dtype=np.int64)
    for g in range(m):
        f[1 << g, g] = first[g]
    for mask in range(1, full):
        row = f[mask]
        if not np.isfinite(row).any():
            continue
        cand = row[:, None] + link  # [g, h]
        best_g = np.argmin(cand, axis=0)
        best = cand[best_g, np.arange(m)]
        for h in range(m):
            if mask >> h & 1:
                continue
            nm = mask | (1 << h)
            if best[h] < f[nm, h]:
                f[nm, h] = best[h]
                par[nm, h] = best_g[h]
    tot = f + last[None, :]
    return tot.min(axis=1), tot.argmin(axis=1), par


def _path(mask: int, end: int, par: np.ndarray) -> list[int]:
    out = []
    while mask:
        out.append(end)
        prev = int(par[mask, end])
        mask &= ~(1 << end)
        end = prev
    return out[::-1]


def solve_exact(model: WalkModel, *, closed: bool = False) -> ExactResult:
    """Optimal makespan of the instance of ``model`` by dynamic programming.

    Parameters
    ----------
    model
        Cost model of the instance (``M <= MAX_EXACT_PACKAGES``).
    closed
        Require every UAV to return to its start depot.

    Returns
    -------
    ExactResult

    Raises
    ------
    InvalidInputError
        If the instance has more than ``MAX_EXACT_PACKAGES`` packages.
    """
    inst = model.inst
    m, k, n = inst.n_packages, inst.n_depots, inst.n_uavs
    if m > MAX_EXACT_PACKAGES:
        raise InvalidInputError(
            f"the exact solver handles at most {MAX_EXACT_PACKAGES} packages, got {m}"
        )
    ids = np.arange(m)
    link = model.link_matrix(ids, ids)
    np.fill_diagonal(link, np.inf)
    full = 1 << m
    if not closed:
        cost, ends, par = _held_karp(link, inst.t_dg.min(axis=0), inst.t_gd.min(axis=1))
        pars = [par]
        which = np.zeros(full, dtype=np.int64)
    else:
        cost = np.full(full, np.inf)
        ends = np.zeros(full, dtype=np.int64)
        which = np.zeros(full, dtype=np.int64)
        pars = []
        for d in range(k):
            first = np.min(model.dist[d][:, None] + inst.t_dg, axis=0)
            last = np.min(inst.t_gd + model.dist[:, d][None, :], axis=1)
            c, e, p = _held_karp(link, first, last)
            better = c < cost
            cost = np.where(better, c, cost)
            ends = np.where(better, e, ends)
            which = np.where(better, d, which)
            pars.append(p)
    cost[0] = 0.0
    # partition into at most n subsets minimising the max (lowest package in each block)
    n_eff = min(n, m)
    best = cost.copy()  # best[mask] with 1 block
    choice = [np.arange(full, dtype=np.int64)]
    for _ in range(1, n_eff):
        nb = best.copy()
        ch = np.full(full, -1, dtype=np.int64)  # -1: fewer blocks are as good
        for mask in range(1, full):
            low = mask & -mask
            rest = mask ^ low
            sub = rest
            while True:
                blk = sub | low
                v = max(cost[blk], best[mask ^ blk])
                if v < nb[mask]:
                    nb[mask] = v
                    ch[mask] = blk
                if sub == 0:
                    break
                sub = (sub - 1) & rest
        best = nb
        choice.append(ch)
    mask = full - 1
    blocks: list[int] = []
    level = n_eff - 1
    while mask:
        blk = int(choice[level][mask])
        level -= 1
        if blk < 0:
            continue
        blocks.append(blk)
        mask ^= blk
    orders: list[tuple[int, ...]] = []
    starts: list[int | None] = []
    for blk in blocks:
        if blk == 0:
            continue
        d = int(which[blk])
        par = pars[d] if closed else pars[0]
        orders.append(tuple(_path(blk, int(ends[blk]), par)))
        starts.append(d if closed else None)
    while len(orders) < n:
        orders.append(())
        starts.append(None)
    return ExactResult(
        makespan=float(best[full - 1]), orders=tuple(orders), start_depots=tuple(starts)
    )
