"""Benchmark closed-loop execution (issue 13): policies on the default run, online mode.

Run: ``python benchmarks/bench_execute.py [--runs 200] [--online-seeds 3]`` (prints a
Markdown table and writes ``benchmarks/results/execute.md``).

1. The default run (Coquimbo, 10 UAVs, 5 depots, 100 packages, 60 + 60 network,
   seed 0): ``--runs`` paired executions per policy (same vehicles per run index),
   every executed run verified; realised makespan overrun against the plan, queueing,
   paired difference against ``open_loop``, wall clock per executed run.
2. Online mode at 1,000 packages released over 8 h (Poisson, 125 per hour) with 20
   UAVs: the slowest and median re-planning step (wall clock), mean and p95 release
   → delivery against the offline reference that knows every release, over seeds.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

from _machine import cpu_model
from _machine import nproc as n_cores
from uavhitch.execute import POLICIES, execution_context
from uavhitch.online import plan_offline, plan_online, poisson_releases
from uavhitch.scenario import UavParams, build_network, make_scenario
from uavhitch.simulate import alpha_by_interchange, paired_difference, simulate_plan
from uavhitch.solver import solve

OUT = Path(__file__).resolve().parent / "results" / "execute.md"


def bench_policies(runs: int) -> list[str]:
    net = build_network("coquimbo", n_interchanges=60, n_routes=60, seed=0)
    sc = make_scenario(
        net, n_depots=5, n_packages=100, n_uavs=10, uav=UavParams(15.0, 600.0), seed=0
    )
    plan = solve(sc).plan
    ctx = execution_context(plan)
    alpha = alpha_by_interchange(sc)
    res, wall = {}, {}
    for p in POLICIES:
        t = time.perf_counter()
        res[p] = simulate_plan(
            plan, alpha=alpha, pricing=sc.pricing, runs=runs, policy=p, context=ctx, verify=True
        )
        wall[p] = (time.perf_counter() - t) / runs
    planned = plan.makespan
    lines = [
        f"## Policies on the default run ({runs} paired runs, seed 0)",
        "",
        f"Planned makespan {planned:,.1f} s.",
        "",
        "| policy | makespan (s) [95 %] | overrun | queueing (s) | − open_loop (s) [95 %] "
        "| invalid runs | s per run |",
        "|---|---|---|---|---|---|---|",
    ]
    for p, r in res.items():
        m, lo, hi = r.mean_ci("makespan")
        q, _, _ = r.mean_ci("total_queue")
        d = paired_difference(res["open_loop"], r) if p != "open_loop" else None
        diff = f"{d[0]:+.1f} [{d[1]:+.1f}, {d[2]:+.1f}]" if d else ""
        lines.append(
            f"| {p} | {m:,.1f} [{lo:,.1f}, {hi:,.1f}] | {100 * (m / planned - 1):+.2f} % "
            f"| {q:,.1f} | {diff} | {r.invalid_runs} | {wall[p]:.3f} |"
        )
    o = res["open_loop"].makespan.mean() - planned
    rp = res["replan"].makespan.mean() - planned
    lines += ["", f"replan's overrun is {100 * rp / o:.0f} % of open_loop's.", ""]
    return lines


def bench_online(seeds: int) -> list[str]:
    net = build_network("coquimbo", n_interchanges=60, n_routes=60, seed=0)
    lines = [
        "## Online: 1,000 packages over 8 h (Poisson 125/h), 20 UAVs, 5 depots, Δ = 5 min",
        "",
        "| seed | steps | slowest step (s) | median step (s) | mean / p95 release → delivery "
        "online (s) | offline (s) | ratio | lower bound (s) | utilisation |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for seed in range(seeds):
        sc = make_scenario(
            net, n_depots=5, n_packages=1000, n_uavs=20, uav=UavParams(15.0, 600.0), seed=seed
        )
        rel = poisson_releases(1000, 125.0, seed=seed)
        on = plan_online(sc, rel, horizon=8 * 3600.0)
        off = plan_offline(sc, rel, horizon=8 * 3600.0)
        lines.append(
            f"| {seed} | {on.step_seconds.size} | {on.step_seconds.max():.3f} "
            f"| {np.median(on.step_seconds):.3f} | {on.mean_delivery:,.0f} / "
            f"{on.p95_delivery:,.0f} | {off.mean_delivery:,.0f} / {off.p95_delivery:,.0f} "
            f"| {on.mean_delivery / off.mean_delivery:.2f} | {on.lower_bound_delivery:,.0f} "
            f"| {on.utilisation:.0%} |"
        )
    return [*lines, ""]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--online-seeds", type=int, default=3)
    args = ap.parse_args()
    lines = [
        "# Closed-loop execution: benchmark",
        "",
        f"Command: `python benchmarks/bench_execute.py --runs {args.runs} "
        f"--online-seeds {args.online_seeds}`",
        "",
        f"Machine: {cpu_model()}, nproc = {n_cores()}, Python {platform.python_version()}, "
        f"numpy {np.__version__}.",
        "",
        *bench_policies(args.runs),
        *bench_online(args.online_seeds),
    ]
    OUT.write_text("\n".join(lines) + "\n", encoding="utf-8")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
