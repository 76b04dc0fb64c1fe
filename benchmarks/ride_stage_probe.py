"""What limits the ride schedule at 10,000 × 1,000 × 30 (issue 12's quality target).

Runs the ride stage alone, as ``--improve-ride-lns`` does inside the feedback: the
ride packages of the default plan, ``schedule_rides`` on UAVs of their own, then
``optimise_rides(lns=...)``; then four probes of the schedule it ends with:

1. **saturation** of each interchange (``uavhitch.queues`` on the schedule's boardings):
   occupied seconds over the span from its first boarding to its last departure;
2. **best responses**: each of the latest packages re-planned by the plan's planner
   against the reservations of all the others, from its 8 nearest depots (3 back):
   does any single package have a better path alone?
3. **the order for these ways**: the schedule's ways fixed, CP-SAT on the job shop
   that is left (the same integer model as ``uavhitch.rides_cp``): optimal or not?
4. **a bound over the candidate ways**: a MILP (HiGHS) picks one candidate way per
   stage and minimises ``T`` subject to one-machine bounds at every interchange —
   ``T >= a + sum(occupancy) + b`` over the chosen boardings there that start no
   sooner than ``a`` after ``t = 0`` (their own lags, the other stage at its fastest)
   and leave at least ``b`` after their occupancy — added lazily until the chosen
   ways satisfy all of them, and ``T >=`` each package's chosen ways end to end. No
   schedule over these candidate ways ends before it (integer model: every duration
   rounded up); it is not a bound on every plan (other ways exist).

``python benchmarks/ride_stage_probe.py --lns 100`` (about 10 minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import pickle
import time
from collections import defaultdict

import numpy as np
import scipy.sparse as sp
from ortools.sat.python import cp_model
from scipy.optimize import Bounds, LinearConstraint, milp

from uavhitch.planning import (
    PlannerOptions,
    SearchCounters,
    SearchSpace,
    SubtaskFailure,
    SubtaskRequest,
    passage_times,
    resolve_planner,
)
from uavhitch.planning.reservations import ReservationTable
from uavhitch.rides import schedule_rides
from uavhitch.rides_cp import _Candidates, _integer_ways, _stages, optimise_rides
from uavhitch.scenario import UavParams, build_network, make_scenario
from uavhitch.solver import solve


def _ride_packages(sol) -> list[int]:
    return sorted(
        int(s.package[1:])
        for u in sol.plan.uavs
        for s in u.subtasks
        if s.package is not None and any(leg.kind == "ride" for leg in s.legs)
    )


def _saturation(space: SearchSpace, sched) -> list[tuple[float, int, int, float]]:
    occ: dict[int, list[tuple[float, float]]] = defaultdict(list)
    for p in sched.paths:
        for i, a, b in p.occupancy:
            occ[i].append((a, b))
    out = []
    for i, iv in occ.items():
        busy = sum(b - a for a, b in iv)
        span = max(b for _, b in iv) - min(a for a, _ in iv)
        out.append((busy, i, len(iv), busy / (space.capacity * span) if span > 0 else 0.0))
    return sorted(out, reverse=True)


def _best_responses(space, sched, times, spec, top: int) -> list[tuple[int, float, float]]:
    dg, gd = np.asarray(times.dg), np.asarray(times.gd)
    rows = []
    for a, path in sorted(enumerate(sched.paths), key=lambda kv: (-kv[1].end, kv[0]))[:top]:
        table = ReservationTable(space.n_interchanges, space.capacity)
        for b, p in enumerate(sched.paths):
            if b != a:
                table.add_all(p.occupancy)
        g = path.request.package
        best = path.end
        for d in np.argsort(dg[:, g], kind="stable")[:8].tolist():
            for d2 in np.argsort(gd[g, :], kind="stable")[:3].tolist():
                req = SubtaskRequest(0, int(d), g, int(d2), 0.0, 0)
                (out,) = spec(
                    space, [req], table, options=PlannerOptions(), counters=SearchCounters()
                )
                if not isinstance(out, SubtaskFailure):
                    best = min(best, out.end)
        rows.append((g, path.end, best))
    return rows


def _job_shop(data, pick) -> tuple[int, str, float]:
    m = cp_model.CpModel()
    horizon = 100_000
    mk = m.new_int_var(0, horizon, "mk")
    ivs = defaultdict(list)
    for a, pk in enumerate(data):
        prev: cp_model.IntVar | int = 0
        for s in range(len(pk)):
            boards, tail = pk[s][pick[a][s]]
            p = prev
            for i, occ, lag in boards:
                v = m.new_int_var(0, horizon, "")
                m.add(v >= p + lag)
                if occ > 0:
                    ivs[i].append(m.new_fixed_size_interval_var(v, occ, ""))
                p = v
            e = m.new_int_var(0, horizon, "")
            m.add(e >= p + tail)
            prev = e
        m.add(mk >= prev)
    for i in sorted(ivs):
        m.add_no_overlap(ivs[i])
    m.minimize(mk)
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = 1
    solver.parameters.max_deterministic_time = 60.0
    status = solver.solve(m)
    return int(solver.objective_value), solver.status_name(status), solver.best_objective_bound


def _candidate_bound(data) -> tuple[float, int]:
    """The one-machine-bound MILP over the candidate ways (module docstring, 4)."""
    var = [
        (a, s, w) for a, pk in enumerate(data) for s, ws in enumerate(pk) for w in range(len(ws))
    ]
    vid = {v: n for n, v in enumerate(var)}
    nv = len(var) + 1  # the last column is T
    dur = {}
    for a, s, w in var:
        boards, tail = data[a][s][w]
        dur[a, s, w] = sum(lag for _, _, lag in boards) + tail
    fastest = {
        (a, s): min(dur[a, s, w] for w in range(len(ws)))
        for a, pk in enumerate(data)
        for s, ws in enumerate(pk)
    }
    rows = []  # (column, interchange, occupancy, head, time left after it)
    for a, s, w in var:
        boards, tail = data[a][s][w]
        before = sum(fastest[a, s2] for s2 in range(s))
        after = sum(fastest[a, s2] for s2 in range(s + 1, len(data[a])))
        lags = [lag for _, _, lag in boards]
        head = before
        for k, (i, occ, lag) in enumerate(boards):
            head += lag
            rows.append((vid[a, s, w], i, occ, head, sum(lags[k + 1 :]) + tail + after - occ))
    b_arr = np.array(rows, dtype=float)
    one = sp.lil_matrix((len(fastest), nv))
    for r, key in enumerate(sorted(fastest)):
        for w in range(len(data[key[0]][key[1]])):
            one[r, vid[key[0], key[1], w]] = 1
    chain = sp.lil_matrix((len(data), nv))
    for (a, s, w), n in vid.items():
        chain[a, n] = dur[a, s, w]
    chain[:, nv - 1] = -1
    base = [LinearConstraint(one.tocsr(), 1, 1), LinearConstraint(chain.tocsr(), -np.inf, 0)]
    cuts: list[tuple[int, float, float]] = []

    def worst(cols: np.ndarray) -> list[tuple[float, tuple[int, float, float]]]:
        chosen = np.isin(b_arr[:, 0], cols)
        out = []
        for i in np.unique(b_arr[chosen, 1]):
            m = chosen & (b_arr[:, 1] == i)
            h, q, o = b_arr[m, 3], b_arr[m, 4], b_arr[m, 2]
            top = (-1.0, (int(i), 0.0, 0.0))
            for a_ in np.unique(h):
                for b_ in np.unique(q):
                    sel = (h >= a_) & (q >= b_)
                    if sel.any() and a_ + b_ + o[sel].sum() > top[0]:
                        top = (float(a_ + b_ + o[sel].sum()), (int(i), float(a_), float(b_)))
            out.append(top)
        return sorted(out, reverse=True)

    while True:
        cons = list(base)
        if cuts:
            cm = sp.lil_matrix((len(cuts), nv))
            for r, (i, a_, b_) in enumerate(cuts):
                m = (b_arr[:, 1] == i) & (b_arr[:, 3] >= a_) & (b_arr[:, 4] >= b_)
                for n, o in zip(b_arr[m, 0].astype(int), b_arr[m, 2], strict=True):
                    cm[r, n] += o
            cm[:, nv - 1] = -1
            rhs = np.array([-(a_ + b_) for _, a_, b_ in cuts])
            cons.append(LinearConstraint(cm.tocsr(), -np.inf, rhs))
        c = np.zeros(nv)
        c[-1] = 1.0
        integ = np.ones(nv)
        integ[-1] = 0
        ub = np.r_[np.ones(nv - 1), np.inf]
        res = milp(c, constraints=cons, integrality=integ, bounds=Bounds(np.zeros(nv), ub))
        t = float(res.x[-1])
        cols = np.flatnonzero(res.x[:-1] > 0.5)
        new = [key for val, key in worst(cols)[:8] if val > t + 0.5 and key not in cuts]
        if not new:
            return t, len(cuts)
        cuts += new


def ten_k_scenario():
    """Issue 12's quality case: ``coquimbo-full``, 10,000 packages, 1,000 UAVs, 30
    depots, T̄ = 600 s, capacity 1, seed 0 (``uavhitch plan``'s defaults otherwise)."""
    return make_scenario(
        build_network("coquimbo-full", seed=0),
        n_depots=30,
        n_packages=10000,
        n_uavs=1000,
        uav=UavParams(flight_budget=600.0),
        capacity=1,
        seed=0,
    )


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--lns", type=float, default=100.0, help="optimise_rides(lns=...)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--responses", type=int, default=12, help="latest packages probed")
    ap.add_argument("--save", metavar="PATH", help="pickle the optimised RideSchedule there")
    args = ap.parse_args()
    t0 = time.perf_counter()
    scen = ten_k_scenario()
    space = SearchSpace.from_scenario(scen)
    times = passage_times(space)
    spec = resolve_planner("cabps")
    pkgs = _ride_packages(solve(scen))
    sched = schedule_rides(space, pkgs, times, planner=spec, iterations=4000, stall=1000)
    print(f"{len(pkgs)} ride packages; schedule_rides {sched.makespan:,.1f} s")
    sched, rep = optimise_rides(
        space, sched, times, planner=spec, effort=0.0, lns=args.lns, seed=args.seed
    )
    print(
        f"optimise_rides(effort=0, lns={args.lns:g}, seed={args.seed}): {sched.makespan:,.1f} s"
        f" over {rep.ways} ways ({time.perf_counter() - t0:,.0f} s so far)"
    )
    if args.save:
        with open(args.save, "wb") as fh:
            pickle.dump(sched, fh)
    print("saturation (occupied s, interchange, boardings, share of its span in use):")
    for busy, i, n, sat in _saturation(space, sched)[:8]:
        print(f"  i{i:<4} {n:>3} boardings {busy:>8,.1f} s  {sat:6.1%}")
    print(
        f"best responses of the {args.responses} latest"
        " (package: its end -> its best alone against the others):"
    )
    for g, end, best in _best_responses(space, sched, times, spec, args.responses):
        print(f"  g{g:<6} {end:>8,.1f} -> {best:>8,.1f}{'  better' if best < end - 1e-6 else ''}")
    cands = _Candidates(space, sched, times, spec, PlannerOptions(), SearchCounters(), 8, True)
    data = _integer_ways(cands.ways)
    own = [[0] * len(pk) for pk in data]  # each package's own way is candidate 0
    val, status, bound = _job_shop(data, own)
    print(f"its ways fixed, the job shop (integer seconds): {val} {status} (bound {bound:,.0f})")
    t1 = time.perf_counter()
    lb, n_cuts = _candidate_bound(data)
    n_ways = sum(len(ws) for pk in data for ws in pk)
    print(
        f"no schedule over these {n_ways} candidate ways ends before {lb:,.0f} s"
        f" (integer model; {n_cuts} cuts, {time.perf_counter() - t1:.0f} s)"
    )
    assert all(len(_stages(space, p)) == len(pk) for p, pk in zip(sched.paths, data, strict=True))


if __name__ == "__main__":
    main()
