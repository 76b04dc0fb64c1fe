"""Algorithm 2, line 12: split the closed tour ``T`` into at most ``N`` UAV task lists.

A piece is a run of consecutive items of ``T``; it starts and ends at a depot, and its
leading and trailing empty moves are dropped (a UAV may start and end at any depot), so
a piece costs the sum of its items from its first to its last package.

* :func:`split_paper` -- the paper's rule: walk along ``T`` from its start and give each
  UAV items until its share reaches ``|T| / N``; the last UAV takes the rest. Every
  piece then costs ``< |T|/N + gamma`` (the one item that crosses the average), which
  is the second inequality of Sec. IV-B.
* :func:`split_optimal` -- the best split of the *cyclic* tour into at most ``N``
  consecutive pieces minimising the longest piece: binary search on the threshold
  ``lam`` with a greedy feasibility test from every start point in the first greedy
  window (an optimal cyclic split has a cut there), all starts advanced together with
  a precomputed "furthest reach" array. Its result is never worse than
  :func:`split_paper` on the same tour.
"""

from __future__ import annotations

import numpy as np

__all__ = ["piece_cost", "split_optimal", "split_paper"]


def piece_cost(cost: np.ndarray, real: np.ndarray, idx: np.ndarray) -> float:
    """Cost of the items ``idx`` (in order) with leading/trailing empty moves dropped."""
    r = np.flatnonzero(real[idx])
    if r.size == 0:
        return 0.0
    return float(cost[idx[r[0] : r[-1] + 1]].sum())


def _trim(real: np.ndarray, idx: np.ndarray) -> np.ndarray:
    r = np.flatnonzero(real[idx])
    if r.size == 0:
        return idx[:0]
    return idx[r[0] : r[-1] + 1]


def split_paper(cost: np.ndarray, real: np.ndarray, n: int) -> list[np.ndarray]:
    """The paper's split: fill each UAV up to the average ``|T| / n`` in tour order.

    Parameters
    ----------
    cost
        Item costs in tour order.
    real
        ``True`` where an item serves a package (``False`` for empty moves).
    n
        Number of UAVs.

    Returns
    -------
    list of numpy.ndarray
        At most ``n`` non-empty pieces (item indices, trimmed of empty moves).
    """
    total = float(cost.sum())
    avg = total / n
    pieces: list[np.ndarray] = []
    cur: list[int] = []
    acc = 0.0
    for i, c in enumerate(cost.tolist()):
        cur.append(i)
        acc += c
        if acc >= avg and len(pieces) < n - 1:
            pieces.append(np.asarray(cur, dtype=np.int64))
            cur, acc = [], 0.0
    if cur:
        pieces.append(np.asarray(cur, dtype=np.int64))
    out = [_trim(real, p) for p in pieces]
    return [p for p in out if p.size]


def split_optimal(
    cost: np.ndarray, real: np.ndarray, n: int, *, upper: float | None = None
) -> list[np.ndarray]:
    """Optimal split of the cyclic tour into at most ``n`` consecutive pieces.

    Parameters
    ----------
    cost, real
        As in :func:`split_paper`.
    n
        Number of UAVs.
    upper
        A known feasible threshold (e.g. the paper split's makespan); the result's
        longest piece is ``<= upper``.

    Returns
    -------
    list of numpy.ndarray
        At most ``n`` non-empty pieces (item indices into the tour, possibly wrapping),
        whose longest cost is within ``1e-9`` (relative) of the optimum.
    """
    ln = cost.size
    if ln == 0:
        return []
    c2 = np.concatenate([cost, cost])
    r2 = np.concatenate([real, real])
    p = np.concatenate([[0.0], np.cumsum(c2)])  # p[i] = sum c2[:i]
    # first real item index >= i (2L if none) and 1 + last real item index < j
    ridx = np.flatnonzero(r2)
    fr = ridx[np.minimum(np.searchsorted(ridx, np.arange(2 * ln + 1)), ridx.size - 1)]
    fr = np.where(np.arange(2 * ln + 1) > ridx[-1], 2 * ln, fr)
    pos = np.searchsorted(ridx, np.arange(2 * ln + 1), side="left") - 1  # last real < j
    lr = np.where(pos >= 0, ridx[np.maximum(pos, 0)] + 1, 0)
    q = p[lr]  # nondecreasing in j
    base = p[np.minimum(fr, 2 * ln)]
    idx_all = np.arange(2 * ln + 1)

    def reach(lam: float) -> np.ndarray:
        nx = np.searchsorted(q, base + lam * (1 + 1e-12), side="right") - 1
        return np.minimum(np.maximum(nx, idx_all), 2 * ln)

    def test(lam: float) -> tuple[bool, int, np.ndarray]:
        nx = reach(lam)
        first = int(min(nx[0], ln - 1))
        starts = np.arange(0, first + 1)
        cur = starts.copy()
        for _ in range(n):
            cur = nx[cur]
        ok = cur >= starts + ln
        if ok.any():
            return True, int(starts[int(np.argmax(ok))]), nx
        return False, -1, nx

    real_cost = cost[real]
    lo = float(real_cost.max()) if real_cost.size else 0.0
    hi = float(upper) if upper is not None else float(cost[real].sum() if real.any() else 0.0)
    hi = max(hi, lo)
    ok, best_start, best_nx = test(hi)
    if not ok:  # the caller's bound was not feasible here: fall back to the whole tour
        hi = float(cost.sum())
        ok, best_start, best_nx = test(hi)
    ok_lo, s_lo, nx_lo = test(lo)
    if ok_lo:
        hi, best_start, best_nx = lo, s_lo, nx_lo
    else:
        for _ in range(100):
            if hi - lo <= 1e-9 * max(hi, 1e-300):
                break
            mid = 0.5 * (lo + hi)
            ok, s, nx = test(mid)
            if ok:
                hi, best_start, best_nx = mid, s, nx
            else:
                lo = mid
    pieces: list[np.ndarray] = []
    i = best_start
    end = best_start + ln
    for _ in range(n):
        if i >= end:
            break
        j = int(min(best_nx[i], end))
        pieces.append(np.arange(i, j) % ln)
        i = j
    out = [_trim(real, pc) for pc in pieces]
    return [pc for pc in out if pc.size]
