"""Can the lower bound at 10,000 × 1,000 × 30 reach issue 12's target (1,821.9 s)?

The linked LP (``uavhitch.congestion``, ``linked=True``) proves that no plan ends before
1,761.5 s. Its relaxations include two that integrality would remove: a leg's first
boarding split over several options (interchange, start), and the link between a
package's two legs kept only on average over those splits. This probe tightens each on
the same model (``congestion._linked_model``: the same windows, grid and rows) at a
given makespan ``T``:

``--lp T ...``
    The linked LP itself on the same grid (``congestion._linked_infeasible``), for
    comparison.
``--dw T ...`` (Dantzig–Wolfe)
    A column is one package's *pair* of first boardings, an out option-time and a back
    option-time that the link allows together (some arrival ``a`` at the package with
    out start + gain <= ``a`` <= back start − flight + δ, ``a <= T``); the master keeps
    the capacity rows and at most one pair per package, and maximises the packages
    served. Column generation prices each package exactly (a prefix minimum over its out
    options sorted by time), so for any duals ``y >= 0`` on the capacity rows the
    Lagrangian ``b.y + sum_p max(0, 1 − v_p(y))`` (``v_p``: the least ``y``-cost of the
    package's compatible pairs) bounds the packages any plan ending by ``T`` serves:
    below the package count it proves that none exists. The link then holds exactly
    within each pair; a package may still be split over several pairs.
``--milp T`` (the integral linked model)
    The same rows with every first boarding integral (one option and one grid start
    per leg): HiGHS through :func:`scipy.optimize.milp`, maximising the legs served; a
    dual bound below the legs' count proves that no plan ends by ``T``.

Both are lower-bound arguments over *every* plan (the windows are the congestion
bound's), unlike ``ride_stage_probe.py``'s bound over candidate ways.

``python benchmarks/linked_bound_probe.py --dw 1760 1780 1800 --milp 1822 --seconds 2700``
(the DW runs take 1–4 minutes each on 2 cores; the MILP runs to its time limit).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.sparse as sp
from scipy.optimize import Bounds, LinearConstraint, linprog, milp

import uavhitch.congestion as cb
from uavhitch.planning import SearchSpace, passage_times
from uavhitch.scenario import UavParams, build_network, make_scenario


def _windows():  # the congestion bound's windows for the 10k case
    net = build_network("coquimbo-full", seed=0)
    scen = make_scenario(
        net,
        n_depots=30,
        n_packages=10000,
        n_uavs=1000,
        uav=UavParams(flight_budget=600.0),
        capacity=1,
        seed=0,
    )
    space = SearchSpace.from_scenario(scen)
    times = passage_times(space)
    arrive, back = times.dg.min(axis=0), times.gd.min(axis=1)
    must = np.flatnonzero(np.isfinite(arrive) & np.isfinite(back))
    return cb._windows(space, arrive, back, must, budget_aware=True)


def _model(win, t: float, grid: float):
    cb._MAX_LINKED_VARIABLES = 10**9  # this probe wants the model at any size
    cb._MAX_LINKED_NONZEROS = 10**10
    return cb._linked_model(win, 1, t, grid)


class _Pairs:
    """The linked model's first boardings regrouped per package for the DW master."""

    def __init__(self, built, t: float, grid: float) -> None:
        a, b, c, _, legs = built
        self.n_p = n_p = legs // 2
        n_x = int(c.sum())
        a = a.tocsc()
        n_cap = a.shape[0] - 4 * n_p  # rows: legs, capacity, out links, back links
        self.cap = a[2 * n_p : 2 * n_p + n_cap, :n_x].tocsc()
        self.b = b[2 * n_p : 2 * n_p + n_cap]
        leg_of = np.asarray(a[: 2 * n_p, :n_x].argmax(axis=0)).ravel()
        pkg = leg_of // 2
        out, back = np.flatnonzero(leg_of % 2 == 0), np.flatnonzero(leg_of % 2 == 1)
        # out: the earliest arrival at the package; back: the latest arrival it allows
        tval = np.zeros(n_x)
        tval[out] = np.asarray(a[2 * n_p + n_cap + pkg[out], out]).ravel()
        tval[back] = -np.asarray(a[3 * n_p + n_cap + pkg[back], back]).ravel() + grid
        self.t = tval
        self.outs, self.backs = [], []
        for p in range(n_p):
            o = out[(pkg[out] == p) & (tval[out] <= t)]
            self.outs.append(o[np.argsort(tval[o], kind="stable")])
            self.backs.append(back[(pkg[back] == p) & (tval[back] >= 0.0)])

    def price(self, y: np.ndarray, p: int, k: int) -> list[tuple[float, int, int]]:
        """The ``k`` cheapest compatible pairs ``(y-cost, out column, back column)``."""
        outs, backs = self.outs[p], self.backs[p]
        if outs.size == 0 or backs.size == 0:
            return []
        co = np.asarray(y @ self.cap[:, outs]).ravel()
        cbk = np.asarray(y @ self.cap[:, backs]).ravel()
        best = np.minimum.accumulate(co)
        arg = np.zeros(co.size, dtype=np.int64)  # where each prefix minimum is
        for n in range(1, co.size):
            arg[n] = n if co[n] < co[arg[n - 1]] else arg[n - 1]
        pos = np.searchsorted(self.t[outs], self.t[backs], side="right") - 1
        tot = np.where(pos >= 0, cbk + best[np.maximum(pos, 0)], np.inf)
        pick = np.argsort(tot, kind="stable")[:k]
        return [
            (float(tot[n]), int(outs[arg[pos[n]]]), int(backs[n]))
            for n in pick.tolist()
            if np.isfinite(tot[n])
        ]


def dantzig_wolfe(win, t: float, grid: float, iterations: int) -> str:
    built = _model(win, t, grid)
    if built is None:
        return "proven: a leg has no window"
    pr = _Pairs(built, t, grid)
    n_p, zero = pr.n_p, np.zeros(pr.cap.shape[0])
    cols = sorted({(p, jo, jb) for p in range(n_p) for _, jo, jb in pr.price(zero, p, 3)})
    seen = set(cols)
    for it in range(iterations):
        pp, jo, jb = (np.array(v) for v in zip(*cols, strict=True))
        n = len(cols)
        rows = sp.vstack(
            [
                sp.csr_matrix((np.ones(n), (pp, np.arange(n))), shape=(n_p, n)),
                pr.cap[:, jo] + pr.cap[:, jb],
            ]
        ).tocsr()
        res = linprog(-np.ones(n), A_ub=rows, b_ub=np.r_[np.ones(n_p), pr.b], bounds=(0, None))
        duals = np.maximum(-np.asarray(res.ineqlin.marginals), 0.0)
        u, y = duals[:n_p], duals[n_p:]
        lagrangian, added = float(pr.b @ y), 0
        for p in range(n_p):
            found = pr.price(y, p, 5)
            lagrangian += max(0.0, 1.0 - (found[0][0] if found else np.inf))
            for cost, a_, b_ in found:
                if 1.0 - u[p] - cost > 1e-9 and (p, a_, b_) not in seen:
                    seen.add((p, a_, b_))
                    cols.append((p, a_, b_))
                    added += 1
        if lagrangian < n_p - 1e-6:
            return (
                f"proven: Lagrangian {lagrangian:.4f} < {n_p} packages"
                f" (iteration {it}, {len(cols):,} columns)"
            )
        if added == 0:
            return (
                f"not proven: the DW LP serves {-res.fun:.4f} of {n_p}"
                f" ({it} iterations, {len(cols):,} columns)"
            )
    return f"undecided after {iterations} iterations (master {-res.fun:.4f} of {n_p})"


def integral(win, t: float, grid: float, seconds: float) -> str:
    built = _model(win, t, grid)
    if built is None:
        return "proven: a leg has no window"
    a, b, c, ub, legs = built
    n_x = int(c.sum())
    res = milp(
        -c,
        constraints=[LinearConstraint(a, -np.inf, b)],
        integrality=np.r_[np.ones(n_x), np.zeros(c.size - n_x)],
        bounds=Bounds(np.zeros(c.size), ub),
        options={"time_limit": seconds},
    )
    best = -res.fun if res.x is not None else float("nan")
    dual = -float(res.mip_dual_bound)
    verdict = "proven" if dual < legs - 1e-6 else "not proven"
    return (
        f"{verdict}: {c.size:,} columns ({n_x:,} integral), {a.shape[0]:,} rows; HiGHS "
        f"{res.message.split('(')[0].strip()}; best {best:.0f} of {legs} legs, dual bound "
        f"{dual:.3f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--lp", type=float, nargs="*", default=[], metavar="T")
    ap.add_argument("--dw", type=float, nargs="*", default=[], metavar="T")
    ap.add_argument("--milp", type=float, nargs="*", default=[], metavar="T")
    ap.add_argument("--grid", type=float, default=10.0, help="the linked model's grid, s")
    ap.add_argument("--seconds", type=float, default=600.0, help="the MILP's time limit")
    ap.add_argument("--iterations", type=int, default=600, help="DW column generation")
    args = ap.parse_args()
    win = _windows()
    print(f"{win.pkgs.size} forced packages, {win.inter.size} wait classes", flush=True)
    for t in args.lp:  # the linked LP itself on the same grid, for comparison
        t0 = time.perf_counter()
        _model(win, t, args.grid)  # lifts the size guard
        found = cb._linked_infeasible(win, 1, t, args.grid)
        out = "proven" if found else "not proven"
        print(f"linked LP at T = {t:,.0f} s: {out} ({time.perf_counter() - t0:,.0f} s)", flush=True)
    for t in args.dw:
        t0 = time.perf_counter()
        out = dantzig_wolfe(win, t, args.grid, args.iterations)
        print(f"DW at T = {t:,.0f} s: {out} ({time.perf_counter() - t0:,.0f} s)", flush=True)
    for t in args.milp:
        t0 = time.perf_counter()
        out = integral(win, t, args.grid, args.seconds)
        print(f"MILP at T = {t:,.0f} s: {out} ({time.perf_counter() - t0:,.0f} s)", flush=True)


if __name__ == "__main__":
    main()
