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
``--dw T ...`` (Dantzig–Wolfe; ``congestion._pairs_infeasible``, the model of
    ``congestion_bound(pairs=True)`` / ``uavhitch plan --congestion-pairs``)
    A column is one package's *pair* of first boardings, an out option-time and a back
    option-time that the link allows together (some arrival ``a`` at the package with
    out start + gain <= ``a`` <= back start − flight + δ, ``a <= T``); the master keeps
    the capacity rows and at most one pair per package, and maximises the packages
    served. Column generation (OR-Tools GLOP) prices each package exactly (a prefix
    minimum over its out options sorted by time), so for any duals ``y >= 0`` on the
    capacity rows the Lagrangian ``b.y + sum_p max(0, 1 − v_p(y))`` (``v_p``: the least
    ``y``-cost of the package's compatible pairs) bounds the packages any plan ending by
    ``T`` serves: below the package count it proves that none exists. The link then holds exactly
    within each pair; a package may still be split over several pairs.
``--milp T`` (the integral linked model)
    The same rows with every first boarding integral (one option and one grid start
    per leg): HiGHS through :func:`scipy.optimize.milp`, maximising the legs served; a
    dual bound below the legs' count proves that no plan ends by ``T``.

Both are lower-bound arguments over *every* plan (the windows are the congestion
bound's), unlike ``ride_stage_probe.py``'s bound over candidate ways.

``python benchmarks/linked_bound_probe.py --lp 1750 1760 1770 --dw 1760 1770 1775 1780 1800``
(add ``--milp 1822 --seconds 2700`` for the integral model)
(the DW runs take seconds each; the MILP runs to its time limit).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp

import uavhitch.congestion as cb
from ride_stage_probe import ten_k_scenario
from uavhitch.planning import SearchSpace, passage_times


def _windows():  # the congestion bound's windows for the 10k case
    space = SearchSpace.from_scenario(ten_k_scenario())
    times = passage_times(space)
    arrive, back = times.dg.min(axis=0), times.gd.min(axis=1)
    must = np.flatnonzero(np.isfinite(arrive) & np.isfinite(back))
    return cb._windows(space, arrive, back, must, budget_aware=True)


def dantzig_wolfe(win, t: float, grid: float) -> str:
    found = cb._pairs_infeasible(win, 1, t, grid)
    return {True: "proven", False: "not proven", None: "undecided"}[found]


def integral(win, t: float, grid: float, seconds: float) -> str:
    built = cb._linked_model(win, 1, t, grid)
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
    args = ap.parse_args()
    cb._MAX_LINKED_VARIABLES = 10**9  # this probe wants the model at any size
    cb._MAX_LINKED_NONZEROS = 10**10
    win = _windows()
    print(f"{win.pkgs.size} forced packages, {win.inter.size} wait classes", flush=True)
    for t in args.lp:  # the linked LP itself on the same grid, for comparison
        t0 = time.perf_counter()
        found = cb._linked_infeasible(win, 1, t, args.grid)
        out = "proven" if found else "not proven"
        print(f"linked LP at T = {t:,.0f} s: {out} ({time.perf_counter() - t0:,.0f} s)", flush=True)
    for t in args.dw:
        t0 = time.perf_counter()
        out = dantzig_wolfe(win, t, args.grid)
        print(f"DW at T = {t:,.0f} s: {out} ({time.perf_counter() - t0:,.0f} s)", flush=True)
    for t in args.milp:
        t0 = time.perf_counter()
        out = integral(win, t, args.grid, args.seconds)
        print(f"MILP at T = {t:,.0f} s: {out} ({time.perf_counter() - t0:,.0f} s)", flush=True)


if __name__ == "__main__":
    main()
