"""Benchmark of the CBS planner: the old high level (reference) against the new one.

Run on purpose (not a test)::

    python benchmarks/bench_cbs.py            # writes benchmarks/results/cbs.md
    python benchmarks/bench_cbs.py --quick    # one run each, fewer congested cases

The reference is the CBS of commit 468d9e0 (best-first on the sum of end times,
binary branching on the first conflict), kept as
:func:`uavhitch.planning.cbs_basic.plan_cbs_basic`. The new CBS
(:mod:`uavhitch.planning.cbs`) is A* on g + clique bound, cardinal-first conflicts,
bypass and dropping duplicate constraint sets; the ablations switch one of these off
(``PlannerOptions(cbs_heuristic=False, ...)``). Measured per scenario, in one process:
rounds finished within the 10 s limit, packages delivered, median per-round wall time,
high-level nodes expanded (all rounds), and whether the round costs agree on rounds
where both finish (they must: both are optimal).
"""

from __future__ import annotations

import argparse
import pickle
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from _machine import cpu_model  # noqa: E402
from _machine import nproc as n_cores  # noqa: E402
from bench_planning import synthetic_space, tours_for  # noqa: E402
from uavhitch.planning import (  # noqa: E402
    PlannerOptions,
    ReservationTable,
    SearchCounters,
    SearchSpace,
    SubtaskFailure,
    SubtaskPath,
    SubtaskRequest,
    plan_tours,
)
from uavhitch.planning import cbs as cbs_mod  # noqa: E402
from uavhitch.planning.cbs_basic import plan_cbs_basic as _reference_cbs  # noqa: E402

OUT = HERE / "results" / "cbs.md"
TIMEOUT = "CBS found no conflict-free round"


VARIANTS: dict[str, tuple[Callable, dict[str, bool]]] = {
    "reference (old)": (_reference_cbs, {}),
    "new": (cbs_mod.plan_cbs, {}),
    "new, no heuristic": (cbs_mod.plan_cbs, {"heuristic": False}),
    "new, no cardinal": (cbs_mod.plan_cbs, {"cardinal": False}),
    "new, no bypass": (cbs_mod.plan_cbs, {"bypass": False}),
    "new, no dedupe": (cbs_mod.plan_cbs, {"dedupe": False}),
    "new, none (g only)": (
        cbs_mod.plan_cbs,
        {"heuristic": False, "cardinal": False, "bypass": False, "dedupe": False},
    ),
}


def run_tours(
    space: SearchSpace, tours, fn: Callable, limit: float, feats: dict[str, bool]
) -> dict:
    rounds: list[tuple[bool, float, int, float]] = []

    def planner(space, reqs, table, *, options, counters):
        n0, t = counters.cbs_nodes, time.perf_counter()
        out = fn(space, reqs, table, options=options, counters=counters)
        dt = time.perf_counter() - t
        timed_out = any(isinstance(o, SubtaskFailure) and TIMEOUT in o.reason for o in out)
        cost = sum(o.end for o in out if isinstance(o, SubtaskPath))
        rounds.append((not timed_out, dt, counters.cbs_nodes - n0, cost))
        return out

    options = PlannerOptions(cbs_time_limit=limit, **{f"cbs_{k}": v for k, v in feats.items()})
    res = plan_tours(space, tours, planner=planner, options=options)
    return {
        "finished": sum(r[0] for r in rounds),
        "rounds": len(rounds),
        "delivered": res.plan.delivered,
        "round_s": statistics.median(r[1] for r in rounds) if rounds else 0.0,
        "max_round_s": max((r[1] for r in rounds), default=0.0),
        "nodes": sum(r[2] for r in rounds),
        "costs": [r[3] if r[0] else None for r in rounds],
    }


def bench_tours(label: str, space: SearchSpace, tours, reps: int, variants) -> list[str]:
    rows = []
    costs: dict[str, list] = {}
    for name in variants:
        fn, feats = VARIANTS[name]
        runs = []
        for _ in range(reps if name == "new" else 1):
            runs.append(run_tours(space, tours, fn, 10.0, feats))
        med = {k: statistics.median(r[k] for r in runs) for k in ("round_s", "max_round_s")}
        last = runs[-1]
        costs[name] = last["costs"]
        rows.append(
            f"| {name} | {last['finished']}/{last['rounds']} | {last['delivered']} | "
            f"{med['round_s']:.3f} | {med['max_round_s']:.2f} | {last['nodes']} |"
        )
    # rounds finished by both reference and new, before the first divergence
    agree = "n/a"
    if "reference (old)" in costs and "new" in costs:
        ref, new = costs["reference (old)"], costs["new"]
        same = diff = 0
        for a, b in zip(ref, new, strict=True):
            if a is None or b is None:
                break  # later rounds start from different states
            if abs(a - b) <= 1e-6 * max(1.0, abs(a)):
                same += 1
            else:
                diff += 1
        agree = f"{same} rounds equal, {diff} differ (rounds up to the first timeout)"
    return [
        f"### {label}",
        "",
        f"I = {space.n_interchanges}, routes = {len(space.routes)}, K = {space.n_depots}, "
        f"M = {space.n_packages}, N = {space.n_uavs}, T̄ = {space.flight_budget:g} s "
        f"({space.budget_mode}), C̄ = {space.capacity}. Round costs, reference vs new: {agree}.",
        "",
        "| variant | rounds finished | delivered | median s / round | max s / round "
        "| HL nodes expanded |",
        "|---|---|---|---|---|---|",
        *rows,
        "",
    ]


def bench_one_round(n_cases: int, n_uavs: int, capacity: int, reps: int) -> list[str]:
    """One round, every UAV from depot 0 at t = 0, on small congested spaces."""
    stats: dict[str, list] = {n: [] for n in ("reference (old)", "new")}
    equal = both = 0
    for seed in range(n_cases):
        space = synthetic_space(
            1000 + seed,
            n_interchanges=30,
            n_routes=20,
            n_depots=2,
            n_packages=max(12, n_uavs),
            n_uavs=n_uavs,
            size=10000.0,
            budget=500.0,
            capacity=capacity,
        )
        reqs = [SubtaskRequest(n, 0, n, 0, 0.0) for n in range(n_uavs)]
        got = {}
        for name in stats:
            fn, _ = VARIANTS[name]
            times = []
            for _ in range(reps):
                c = SearchCounters()
                t0 = time.perf_counter()
                out = fn(
                    space,
                    reqs,
                    ReservationTable(space.n_interchanges, capacity),
                    options=PlannerOptions(cbs_time_limit=10.0),
                    counters=c,
                )
                times.append(time.perf_counter() - t0)
            ok = not any(isinstance(o, SubtaskFailure) and TIMEOUT in o.reason for o in out)
            cost = sum(o.end for o in out if isinstance(o, SubtaskPath))
            stats[name].append((ok, statistics.median(times), c.cbs_nodes))
            got[name] = cost if ok else None
        a, b = got["reference (old)"], got["new"]
        if a is not None and b is not None:
            both += 1
            equal += abs(a - b) <= 1e-6 * max(1.0, a)
    lines = [
        f"### One congested round: {n_uavs} UAVs from depot 0 at t = 0, C̄ = {capacity}",
        "",
        f"{n_cases} random spaces (10 km square, 30 interchanges, 20 routes). "
        f"Both finished {both} cases; equal optimal round cost in {equal}/{both}.",
        "",
        "| variant | rounds finished | median s / round | max s | median HL nodes |",
        "|---|---|---|---|---|",
    ]
    for name, st in stats.items():
        lines.append(
            f"| {name} | {sum(s[0] for s in st)}/{len(st)} | "
            f"{statistics.median(s[1] for s in st):.3f} | {max(s[1] for s in st):.2f} | "
            f"{statistics.median(s[2] for s in st):.0f} |"
        )
    lines.append("")
    return lines


def city(capacity: int) -> tuple[SearchSpace, tuple]:
    from uavhitch.scenario import UavParams, build_network, make_scenario

    cache = Path("/tmp") / f"uavhitch-bench-cbs-city-{capacity}.pkl"
    if cache.exists():
        return pickle.loads(cache.read_bytes())
    net = build_network("coquimbo", n_interchanges=60, n_routes=60, seed=0)
    sc = make_scenario(
        net,
        n_depots=5,
        n_packages=100,
        n_uavs=30,
        capacity=capacity,
        uav=UavParams(speed=15.0, flight_budget=600.0, budget_mode="per_leg"),
        seed=0,
    )
    space = SearchSpace.from_scenario(sc)
    tours, _ = tours_for(space)
    cache.write_bytes(pickle.dumps((space, tours)))
    return space, tours


def machine() -> str:
    cpu, nproc = cpu_model(), n_cores()
    return (
        f"Machine: {cpu}, nproc = {nproc} (shared with other jobs), "
        f"Python {platform.python_version()}, numpy {np.__version__}."
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    reps = 1 if args.quick else 3
    allv = list(VARIANTS)
    lines = [
        "# CBS: old (reference) vs new high level",
        "",
        "Command: `python benchmarks/bench_cbs.py" + (" --quick`" if args.quick else "`"),
        "",
        machine(),
        f"Times of the new CBS are medians of {reps} runs in one process; the reference and "
        "the ablations run once (their rounds mostly run into the limit). Node counts and "
        "rounds are from the last run. 10 s limit per round (PlannerOptions default).",
        "",
    ]
    space, tours = city(1)
    lines += bench_tours(
        "Bundled city (Coquimbo, seed 0), per_leg, C̄ = 1 (bench_planning --only city)",
        space,
        tours,
        reps,
        allv,
    )
    space, tours = city(2)
    lines += bench_tours(
        "Bundled city (Coquimbo, seed 0), per_leg, C̄ = 2",
        space,
        tours,
        reps,
        ["reference (old)", "new"],
    )
    for n_i in (60, 200):
        sp = synthetic_space(7, n_interchanges=n_i)
        tr, _ = tours_for(sp)
        lines += bench_tours(
            f"Synthetic city, I = {n_i} (bench_planning)", sp, tr, reps, ["reference (old)", "new"]
        )
    n_cases = 4 if args.quick else 8
    for n_uavs, cap in ((6, 1), (10, 1), (10, 2), (16, 1)):
        lines += bench_one_round(n_cases, n_uavs, cap, 1)
    # where it stops scaling: 24-30 UAVs leaving one depot at once
    for n_uavs, cap in ((24, 1), (24, 2), (30, 1), (30, 2)):
        lines += bench_one_round(3 if args.quick else 6, n_uavs, cap, 1)
    OUT.write_text("\n".join(lines) + "\n", encoding="utf-8")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
