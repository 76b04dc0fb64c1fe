"""Local search on the UAV task lists (our addition to Algorithm 2).

Works on package orders with free depot choice (:mod:`uavhitch.allocation.model`):
re-choosing the depots of a piece never raises its cost, so the split of the tour is
first "re-depoted", then improved by moves that involve the longest UAV ``L``:

* relocate a package inside ``L`` (or-opt of one package);
* relocate a package of ``L`` to the best position of another UAV ``T``;
* swap a package of ``L`` with one of ``T`` (each takes the other's position);
* exchange tails (2-opt*): ``L[:i] + T[j:]`` and ``T[:j] + L[i:]``.

Every move is evaluated exactly (vectorised over all packages and positions) and the
one giving the smallest ``max(new cost of L, new cost of T)`` is applied if that is
below the cost of ``L``; so the makespan never increases and the search stops at a
local optimum or when its deterministic work budget (counted link evaluations) is used
up. Candidate receivers ``T`` are the ``n_receivers`` cheapest other UAVs.
"""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass

import numpy as np

from uavhitch.allocation.model import WalkModel

__all__ = ["LocalSearchStats", "local_search"]

logger = logging.getLogger(__name__)

_ALL_RECEIVERS_WORK = 5_000  # try every UAV as receiver while |L| * M stays below this


@dataclass(frozen=True)
class LocalSearchStats:
    """Counters of one :func:`local_search` run."""

    moves: int
    iterations: int
    link_evaluations: int
    budget_exhausted: bool


def _padded(model: WalkModel, order: list[int]) -> np.ndarray:
    s = model.sentinel
    return np.asarray([s, *order, s], dtype=np.int64)


def local_search(
    model: WalkModel,
    orders: list[list[int]],
    *,
    n_receivers: int | None = None,
    work_budget: float = 1.5e8,
) -> tuple[list[list[int]], np.ndarray, LocalSearchStats]:
    """Lower the makespan of ``orders`` (one package order per UAV) by local moves.

    Parameters
    ----------
    model
        Cost model of the instance.
    orders
        One list of local package indices per UAV (lists may be empty); not modified.
    n_receivers
        How many of the cheapest other UAVs are tried as receivers per iteration
        (default: all on small instances, else the 4 cheapest).
    work_budget
        Maximum number of elementary operations spent (a link evaluation costs 1 with
        the dense link table, ``K`` without).

    Returns
    -------
    orders, costs, stats
        The improved orders, their costs and the search counters.
    """
    orders = [list(o) for o in orders]
    costs = np.array([model.order_cost(o) for o in orders])
    work = 0.0
    moves = 0
    it = 0
    exhausted = False
    while True:
        it += 1
        li = int(np.argmax(costs))
        cl = float(costs[li])
        ol = orders[li]
        n = len(ol)
        if n == 0 or cl <= 0:
            break
        pl = _padded(model, ol)
        g = pl[1:-1]
        xl, yl = pl[:-1], pl[1:]
        # removal saving of each package of L
        base_l = model.links(xl, yl)  # link(P[j], P[j+1]) for gaps j = 0..n
        skip = model.links(pl[:-2], pl[2:])
        rem = base_l[:-1] + base_l[1:] - skip  # saving when removing g[i]
        new_l_rem = cl - rem
        best_val = cl * (1.0 - 1e-12)
        best: tuple[str, int, int, int, float, float] | None = None

        # 1. or-opt inside L
        lx = model.link_matrix(xl, g)  # (n+1, n): link(x_j, g_i) -> [j, i]
        ly = model.link_matrix(g, yl)  # (n, n+1): link(g_i, y_j)
        work += 2 * n * (n + 1)
        ins = lx.T + ly - base_l[None, :]  # [i, j]
        ar = np.arange(n)
        ins[ar, ar] = np.inf
        ins[ar, ar + 1] = np.inf
        val = new_l_rem[:, None] + ins
        i, j = (int(x) for x in np.unravel_index(int(np.argmin(val)), val.shape))
        if val[i, j] < best_val:
            best_val = float(val[i, j])
            best = ("intra", int(i), li, int(j), best_val, 0.0)

        # 2./3. relocate and swap with the cheapest other UAVs, all receivers at once
        others = [t for t in np.argsort(costs, kind="stable").tolist() if t != li]
        n_recv = n_receivers
        m_all = sum(len(o) for o in orders)
        if n_recv is None:
            n_recv = (
                len(others)
                if model.dense is not None and len(g) * m_all <= _ALL_RECEIVERS_WORK
                else 4
            )
        recv = others[:n_recv]
        if recv:
            pts = [_padded(model, orders[t]) for t in recv]
            sizes = np.array([len(x) - 1 for x in pts])  # gaps per receiver
            own = np.repeat(np.arange(len(recv)), sizes)
            xt = np.concatenate([x[:-1] for x in pts])
            yt = np.concatenate([x[1:] for x in pts])
            base_t = model.links(xt, yt)
            ct = costs[np.asarray(recv)][own]
            tx = model.link_matrix(xt, g)  # (G, n)
            ty = model.link_matrix(g, yt)  # (n, G)
            work += 2 * n * xt.size
            new_t = ct[None, :] + tx.T + ty - base_t[None, :]  # [i, gap]
            val = np.maximum(new_l_rem[:, None], new_t)
            i, j = (int(x) for x in np.unravel_index(int(np.argmin(val)), val.shape))
            if val[i, j] < best_val:
                best_val = float(val[i, j])
                off = int(np.concatenate([[0], np.cumsum(sizes)])[own[j]])
                best = ("move", i, recv[own[j]], j - off, float(new_l_rem[i]), 0.0)
            # tail exchange (2-opt*): L[:i] + T[j:] and T[:j] + L[i:]
            gap_off = np.concatenate([[0], np.cumsum(sizes)])
            pre_t = np.concatenate(
                [
                    np.concatenate([[0.0], np.cumsum(base_t[a:b])[:-1]])
                    for a, b in itertools.pairwise(gap_off)
                ]
            )  # links of T before gap j
            tot_t = costs[np.asarray(recv)][own]
            suf_t = tot_t - pre_t - base_t  # links of T after gap j
            pre_l = np.concatenate([[0.0], np.cumsum(base_l)[:-1]])
            suf_l = cl - pre_l - base_l
            cross_lt = model.link_matrix(xl, yt)  # (n+1, G): link(L[i-1], T[j])
            cross_tl = model.link_matrix(xt, yl)  # (G, n+1): link(T[j-1], L[i])
            work += 2 * (n + 1) * xt.size
            ex_l = pre_l[:, None] + cross_lt + suf_t[None, :]
            ex_t = pre_t[None, :] + cross_tl.T + suf_l[:, None]
            val = np.maximum(ex_l, ex_t)
            i, j = (int(x) for x in np.unravel_index(int(np.argmin(val)), val.shape))
            if val[i, j] < best_val:
                best_val = float(val[i, j])
                r = int(own[j])
                best = ("cross", i, recv[r], j - int(gap_off[r]), float(ex_l[i, j]), 0.0)
            # swaps: every package position of every receiver
            offs = np.concatenate([[0], np.cumsum(sizes)[:-1]])
            prev_g = np.concatenate(
                [o + np.arange(sz - 1) for o, sz in zip(offs, sizes, strict=True)]
            ).astype(np.int64)
            if prev_g.size:
                next_g = prev_g + 1
                h = yt[prev_g]  # the package after gap prev_g
                lh = model.link_matrix(xl, h)  # (n+1, P)
                hl = model.link_matrix(h, yl)  # (P, n+1)
                work += 2 * h.size * (n + 1)
                sw_l = cl - (base_l[:-1] + base_l[1:])[:, None] + lh[:-1, :] + hl[:, 1:].T
                sw_t = (
                    ct[prev_g][None, :]
                    - (base_t[prev_g] + base_t[next_g])[None, :]
                    + tx[prev_g, :].T
                    + ty[:, next_g]
                )
                val = np.maximum(sw_l, sw_t)
                i, j = (int(x) for x in np.unravel_index(int(np.argmin(val)), val.shape))
                if val[i, j] < best_val:
                    best_val = float(val[i, j])
                    r = int(own[prev_g[j]])
                    pos = int(prev_g[j] - int(np.concatenate([[0], np.cumsum(sizes)])[r]))
                    best = ("swap", i, recv[r], pos, float(sw_l[i, j]), float(sw_t[i, j]))
        if best is None:
            break
        kind, bi, ti, bj, _, _ = best
        i, j = int(bi), int(bj)
        gi = ol[i]
        prev_t = orders[ti]
        if kind == "intra":
            new = ol[:i] + ol[i + 1 :]
            jj = j if j <= i else j - 1
            new.insert(jj, gi)
            orders[li] = new
        elif kind == "move":
            orders[li] = ol[:i] + ol[i + 1 :]
            ot = list(orders[ti])
            ot.insert(j, gi)
            orders[ti] = ot
        elif kind == "cross":
            ot = list(orders[ti])
            orders[li], orders[ti] = ol[:i] + ot[j:], ot[:j] + ol[i:]
        else:
            ot = list(orders[ti])
            hj = ot[j]
            ot[j] = gi
            nl = list(ol)
            nl[i] = hj
            orders[li], orders[ti] = nl, ot
        new_cl = model.order_cost(orders[li])
        new_ct = model.order_cost(orders[ti]) if ti != li else new_cl
        if max(new_cl, new_ct) >= cl:  # numerical safety: never accept a worsening
            orders[ti] = prev_t
            orders[li] = ol
            logger.debug("local search: rejected a move on exact recomputation")
            break
        costs[li] = new_cl
        costs[ti] = new_ct
        moves += 1
        if work * model.link_cost >= work_budget:
            exhausted = True
            break
    stats = LocalSearchStats(
        moves=moves, iterations=it, link_evaluations=int(work), budget_exhausted=exhausted
    )
    return orders, costs, stats


def _kick(
    model: WalkModel, orders: list[list[int]], costs: np.ndarray, rng: np.random.Generator
) -> list[list[int]]:
    """Move a random run of 1-3 packages of the longest UAV to another UAV's best gap."""
    out = [list(o) for o in orders]
    li = int(np.argmax(costs))
    n_uavs = len(out)
    if n_uavs < 2 or not out[li]:
        return out
    ol = out[li]
    length = int(rng.integers(1, min(3, len(ol)) + 1))
    start = int(rng.integers(0, len(ol) - length + 1))
    run = ol[start : start + length]
    out[li] = ol[:start] + ol[start + length :]
    ti = int(rng.integers(0, n_uavs - 1))
    ti = ti + 1 if ti >= li else ti
    ot = out[ti]
    best_j, best_c = 0, np.inf
    for j in range(len(ot) + 1):
        c = model.order_cost(ot[:j] + run + ot[j:])
        if c < best_c:
            best_j, best_c = j, c
    out[ti] = ot[:best_j] + run + ot[best_j:]
    return out


def iterated_local_search(
    model: WalkModel,
    orders: list[list[int]],
    *,
    seed: int,
    kicks: int,
    work_budget: float = 1.5e8,
    target: float = 0.0,
) -> tuple[list[list[int]], np.ndarray, LocalSearchStats]:
    """:func:`local_search`, then ``kicks`` rounds of random perturbation + local search.

    Stops early once the makespan reaches ``target`` (a lower bound: then it is optimal).

    A perturbation moves a random run of packages of the longest UAV to a random other
    UAV (:func:`_kick`); the perturbed solution is improved again and kept when its
    makespan is not worse than the current one. The best solution seen is returned, so
    the makespan never exceeds that of plain :func:`local_search`. Deterministic for a
    given ``seed``.
    """
    rng = np.random.default_rng(seed)
    best, best_c, st = local_search(model, orders, work_budget=work_budget)
    used = st.link_evaluations * model.link_cost
    moves, iters = st.moves, st.iterations
    cur, cur_c = best, best_c
    done = 0
    for _ in range(kicks):
        if used >= work_budget or best_c.max() <= target * (1 + 1e-12):
            break
        cand = _kick(model, cur, cur_c, rng)
        cand, cand_c, st = local_search(model, cand, work_budget=work_budget - used)
        used += st.link_evaluations * model.link_cost
        moves += st.moves
        iters += st.iterations
        done += 1
        if cand_c.max() <= cur_c.max() * (1 + 1e-12):
            cur, cur_c = cand, cand_c
            if cand_c.max() < best_c.max() * (1 - 1e-12):
                best, best_c = cand, cand_c
    stats = LocalSearchStats(
        moves=moves,
        iterations=iters,
        link_evaluations=int(used / model.link_cost),
        budget_exhausted=used >= work_budget,
    )
    logger.debug("ILS: %d kicks, makespan %.6g", done, float(best_c.max()))
    return best, best_c, stats


def greedy_insertion(model: WalkModel, n_uavs: int) -> list[list[int]]:
    """Min-max greedy construction: packages by decreasing round-trip cost, each inserted
    at the position and UAV that give the smallest resulting UAV cost (LPT-like)."""
    inst = model.inst
    trip = inst.t_dg.min(axis=0) + inst.t_gd.min(axis=1)
    order = np.lexsort((np.arange(trip.size), -trip))
    orders: list[list[int]] = [[] for _ in range(n_uavs)]
    costs = np.zeros(n_uavs)
    pads = [_padded(model, o) for o in orders]
    for g in order.tolist():
        xt = np.concatenate([p[:-1] for p in pads])
        yt = np.concatenate([p[1:] for p in pads])
        own = np.repeat(np.arange(n_uavs), [p.size - 1 for p in pads])
        gg = np.array([g])
        delta = model.link_matrix(xt, gg)[:, 0] + model.link_matrix(gg, yt)[0] - model.links(xt, yt)
        new = costs[own] + delta
        j = int(np.argmin(new))
        u = int(own[j])
        pos = j - int(np.flatnonzero(own == u)[0])
        orders[u].insert(pos, g)
        costs[u] = new[j]
        pads[u] = _padded(model, orders[u])
    return orders
