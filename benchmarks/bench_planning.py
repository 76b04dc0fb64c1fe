"""Benchmark of Layer 2 path finding (paper, Sec. V and Figs. 6-8).

Run on purpose (not a test)::

    python benchmarks/bench_planning.py           # writes benchmarks/results/planning.md
    python benchmarks/bench_planning.py --quick   # fewer repetitions

Measures (medians over repetitions, one process, one core):

1. CABPS per-subtask compute time and whole-plan time (N = 30 UAVs, K = 5 depots,
   M = 100 packages) on synthetic city-sized spaces (20 km square, I = 60 / 120 / 200
   interchanges, 60 routes) and on the bundled Coquimbo city (uavhitch.scenario),
   with the other planners and the passage-time estimate in the same process as
   baselines (ratios).
2. CABPS against CBS on small congested instances where CBS finishes within its
   limit: per-round sum of end times (CBS optimal), plan makespan, speed ratio.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from _machine import cpu_model
from _machine import nproc as n_cores
from uavhitch.allocation import allocate
from uavhitch.planning import (
    PlannerOptions,
    ReservationTable,
    SearchCounters,
    SearchSpace,
    SpaceRoute,
    SubtaskPath,
    SubtaskRequest,
    estimate_passage_times,
    plan_tours,
)
from uavhitch.planning.cabps import plan_cabps
from uavhitch.planning.cbs import plan_cbs

OUT = Path(__file__).resolve().parent / "results" / "planning.md"


def synthetic_space(
    seed: int,
    *,
    n_interchanges: int,
    n_routes: int = 60,
    n_depots: int = 5,
    n_packages: int = 100,
    n_uavs: int = 30,
    size: float = 20000.0,
    budget: float = 600.0,
    capacity: int = 1,
    mode: str = "per_leg",
) -> SearchSpace:
    """Random city: routes of 5-15 stops chained by nearest-ish neighbours, vehicles
    at 8-14 m/s over 1.1-1.6x the straight line, waits 30-300 s."""
    rng = np.random.default_rng(seed)
    inter = rng.uniform(0, size, (n_interchanges, 2))
    routes = []
    for r in range(n_routes):
        k = int(rng.integers(5, 16))
        stops = [int(rng.integers(n_interchanges))]
        while len(stops) < k:
            d = np.linalg.norm(inter - inter[stops[-1]], axis=1)
            d[stops] = np.inf
            near = np.argsort(d)[:6]
            stops.append(int(rng.choice(near)))
        legs = np.linalg.norm(np.diff(inter[stops], axis=0), axis=1) * rng.uniform(1.1, 1.6)
        dt = legs / rng.uniform(8.0, 14.0) + 1.0
        routes.append(SpaceRoute(f"r{r}", tuple(stops), np.concatenate([[0.0], np.cumsum(dt)])))
    return SearchSpace(
        depot_xy=rng.uniform(0.25 * size, 0.75 * size, (n_depots, 2)),
        package_xy=rng.uniform(0, size, (n_packages, 2)),
        interchange_xy=inter,
        wait=rng.uniform(30.0, 300.0, n_interchanges),
        routes=tuple(routes),
        uav_speed=15.0,
        flight_budget=budget,
        budget_mode=mode,  # type: ignore[arg-type]
        capacity=capacity,
        n_uavs=n_uavs,
    )


def tours_for(space: SearchSpace) -> tuple[tuple, float]:
    t0 = time.perf_counter()
    times = estimate_passage_times(space)
    t_est = time.perf_counter() - t0
    k, m = space.n_depots, space.n_packages
    reach = [k + g for g in range(m) if np.isfinite(times[:k, k + g]).any()]
    alloc = allocate(times, list(range(k)), reach, space.n_uavs)
    return alloc.tours, t_est


def bench_space(
    label: str,
    space: SearchSpace,
    reps: int,
    planners: tuple[str, ...] = ("direct", "single_hop", "cabps", "cbs"),
) -> list[str]:
    tours, _ = tours_for(space)
    est = []
    for _ in range(reps):
        t0 = time.perf_counter()
        estimate_passage_times(space)
        est.append(time.perf_counter() - t0)
    rows = []
    base = None
    for name in planners:
        per_sub, whole = [], []
        res = None
        for _ in range(reps if name != "cbs" else 1):
            res = plan_tours(
                space, tours, planner=name, options=PlannerOptions(cbs_time_limit=10.0)
            )
            per_sub.append(float(np.median(res.seconds_per_subtask)) * 1e3)
            whole.append(res.runtime)
        assert res is not None
        p = res.plan
        med_whole = statistics.median(whole)
        if name == "cabps":
            base = med_whole
        rows.append(
            (
                name,
                statistics.median(per_sub),
                float(np.max(res.seconds_per_subtask)) * 1e3,
                med_whole,
                p.delivered,
                len(p.failed),
                p.makespan,
                int(p.metrics["rides"]),
                res.counters.labels_expanded,
            )
        )
    lines = [
        f"### {label}",
        "",
        f"I = {space.n_interchanges} interchanges, {len(space.routes)} routes, "
        f"{space.ride_to.size} ride edges, K = {space.n_depots}, M = {space.n_packages}, "
        f"N = {space.n_uavs}, T̄ = {space.flight_budget:g} s ({space.budget_mode}), "
        f"C̄ = {space.capacity}. "
        f"Passage-time estimate (Layer 1 input): median {statistics.median(est):.3f} s.",
        "",
        "| planner | median ms / subtask | max ms | whole plan s | vs CABPS | delivered | failed "
        "| makespan s | rides | labels expanded |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, med, mx, whole_s, dlv, fl, mk, rides, lab in rows:
        ratio = whole_s / base if base else float("nan")
        lines.append(
            f"| {name} | {med:.2f} | {mx:.1f} | {whole_s:.3f} | {ratio:.2f}x | {dlv} | {fl} | "
            f"{mk:.0f} | {rides} | {lab} |"
        )
    lines.append("")
    return lines


def bench_city(reps: int) -> list[str]:
    try:
        from uavhitch.scenario import UavParams, build_network, make_scenario
    except ImportError as exc:  # pragma: no cover
        return [f"(bundled city skipped: {exc})", ""]
    net = build_network("coquimbo", n_interchanges=60, n_routes=60, seed=0)
    lines: list[str] = []
    for mode, cap, planners in (
        ("per_leg", 1, ("direct", "single_hop", "cabps", "cbs")),
        ("round_trip", 1, ("direct", "single_hop", "cabps")),
        ("per_leg", 2, ("cabps",)),
    ):
        sc = make_scenario(
            net,
            n_depots=5,
            n_packages=100,
            n_uavs=30,
            capacity=cap,
            uav=UavParams(speed=15.0, flight_budget=600.0, budget_mode=mode),
            seed=0,
        )
        lines += bench_space(
            f"Bundled city: Coquimbo main roads (uavhitch.scenario, seed 0), {mode}, C̄ = {cap}",
            SearchSpace.from_scenario(sc),
            reps,
            planners,
        )
    return lines


def bench_cabps_vs_cbs(n_cases: int) -> list[str]:
    gaps, ratios, mk_gaps, finished, total = [], [], [], 0, 0
    opts = PlannerOptions(cbs_time_limit=10.0)
    for seed in range(n_cases):
        space = synthetic_space(
            1000 + seed,
            n_interchanges=30,
            n_routes=20,
            n_depots=2,
            n_packages=12,
            n_uavs=6,
            size=10000.0,
            budget=500.0,
        )
        # one round: every UAV from depot 0 at t = 0 (maximal congestion)
        reqs = [SubtaskRequest(n, 0, n, 0, 0.0) for n in range(6)]
        t0 = time.perf_counter()
        a = plan_cabps(
            space,
            reqs,
            ReservationTable(space.n_interchanges, 1),
            options=opts,
            counters=SearchCounters(),
        )
        t1 = time.perf_counter()
        b = plan_cbs(
            space,
            reqs,
            ReservationTable(space.n_interchanges, 1),
            options=opts,
            counters=SearchCounters(),
        )
        t2 = time.perf_counter()
        total += 1
        if not all(isinstance(o, SubtaskPath) for o in b) and any(
            "limit" in getattr(o, "reason", "") for o in b
        ):
            continue
        finished += 1
        sa = sum(o.end for o in a if isinstance(o, SubtaskPath))
        sb = sum(o.end for o in b if isinstance(o, SubtaskPath))
        gaps.append((sa - sb) / sb if sb else 0.0)
        ratios.append((t2 - t1) / max(t1 - t0, 1e-9))
        # whole plans (several rounds) on the same space
        tours, _ = tours_for(space)
        pa = plan_tours(space, tours, planner="cabps").plan
        pb = plan_tours(space, tours, planner="cbs", options=opts).plan
        if pb.delivered == pa.delivered:
            mk_gaps.append((pa.makespan - pb.makespan) / pb.makespan if pb.makespan else 0.0)
    lines = [
        "### CABPS vs CBS (congested rounds where CBS finishes)",
        "",
        f"{n_cases} random spaces (10 km square, 30 interchanges, 20 routes, C̄ = 1), one round "
        "of 6 UAVs leaving depot 0 at t = 0. CBS finished (10 s limit) in "
        f"{finished}/{total} rounds.",
        "",
        "| quantity | median | max |",
        "|---|---|---|",
    ]
    if gaps:
        lines += [
            "| round sum of end times, (CABPS - CBS) / CBS | "
            f"{statistics.median(gaps) * 100:.2f} % "
            f"| {max(gaps) * 100:.2f} % |",
            f"| compute time CBS / CABPS (round) | {statistics.median(ratios):.1f}x "
            f"| {max(ratios):.1f}x |",
        ]
    if mk_gaps:
        lines.append(
            f"| whole-plan makespan, (CABPS - CBS) / CBS (same deliveries) | "
            f"{statistics.median(mk_gaps) * 100:.2f} % | {max(mk_gaps) * 100:.2f} % |"
        )
    lines += [
        "",
        "CBS minimises each round's sum of end times, not the plan makespan, and later rounds",
        "start from different times, so the whole-plan makespan gap can have either sign;",
        "the per-round gap is >= 0 by construction (tested in tests/planning).",
        "",
    ]
    return lines


def machine() -> list[str]:
    cpu, nproc = cpu_model(), n_cores()
    return [
        f"Machine: {cpu}, nproc = {nproc}, Python {platform.python_version()}, "
        f"numpy {np.__version__}."
    ]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", choices=("synthetic", "city", "cbs"), help="run one part")
    args = ap.parse_args()
    reps = 1 if args.quick else 3
    lines = [
        "# Layer 2 path finding: benchmark",
        "",
        "Command: `python benchmarks/bench_planning.py" + (" --quick`" if args.quick else "`"),
        "",
        *machine(),
        f"Medians over {reps} runs in one process (CBS: one run). Compute times are wall clock",
        "of the planner per subtask (CBS: its round's time divided by the round's subtasks).",
        "Tours come from `uavhitch.allocation.allocate` (MCT) on `estimate_passage_times`.",
        "",
    ]
    parts = {args.only} if args.only else {"synthetic", "city", "cbs"}
    for n_i in (60, 120, 200) if "synthetic" in parts else ():
        lines += bench_space(
            f"Synthetic city, I = {n_i}", synthetic_space(7, n_interchanges=n_i), reps
        )
    if "city" in parts:
        lines += bench_city(reps)
    if "cbs" in parts:
        lines += bench_cabps_vs_cbs(6 if args.quick else 12)
    out = OUT if not args.only else OUT.with_name(f"planning-{args.only}.md")
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
