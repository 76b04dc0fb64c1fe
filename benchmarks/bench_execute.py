"""Benchmark closed-loop execution (issue 13): policies on the default run, online mode.

Run: ``python benchmarks/bench_execute.py [--runs 200] [--online-seeds 3]
[--ablation-runs 100]`` (prints Markdown tables and writes
``benchmarks/results/execute.md``), or
``python benchmarks/bench_execute.py --verify-runs 5000 [--workers 2]`` for the check
below (writes ``benchmarks/results/execute_verify.md``).

1. The default run (Coquimbo, 10 UAVs, 5 depots, 100 packages, 60 + 60 network,
   seed 0): ``--runs`` paired executions per policy (same vehicles per run index),
   every executed run verified; realised makespan overrun against the plan, queueing
   at interchanges, ground holds at depots, paired differences against
   ``open_loop``, wall clock per executed run; optionally ``replan`` with each of its
   mechanisms off (``--ablation-runs``).
2. Online mode at 1,000 packages released over 8 h (Poisson, 125 per hour) with 20
   UAVs: the slowest and median re-planning step (wall clock), mean and p95 release
   → delivery against the offline reference that knows every release, over seeds.
3. ``--verify-runs N``: the target "``ordered`` and ``replan`` never exceed capacity or
   the flight budget in 10,000 executed runs". ``N`` executed runs per policy (so
   ``2 N`` in all; ``open_loop`` is not part of the target and not run), spread over
   the scenarios of :data:`VERIFY_SCENARIOS` — the default run, the same city with
   capacity 2, small congested networks with capacity 1 and 2 on several scenario
   seeds, and the GTFS timetable scenario (Coquimbo's bus feed on the lon/lat road
   graph, timetable waits on the bus routes). Every executed run goes through
   :func:`uavhitch.verify.verify_plan`; the table counts runs, verified, invalid, and
   among the invalid ones those breaking the capacity or the flight-budget rule. An
   invalid run is written to ``benchmarks/results/invalid/`` for debugging.
"""

from __future__ import annotations

import argparse
import functools
import json
import multiprocessing
import os
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from _machine import cpu_model
from _machine import nproc as n_cores
from uavhitch.execute import (
    POLICIES,
    ReplanOptions,
    StageIWaits,
    TimetableWaits,
    WaitSource,
    execute_plan,
    execution_context,
)
from uavhitch.online import plan_offline, plan_online, poisson_releases
from uavhitch.scenario import UavParams, build_network, make_scenario
from uavhitch.simulate import alpha_by_interchange, paired_difference, simulate_plan
from uavhitch.solver import solve
from uavhitch.verify import verify_plan

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "execute.md"
VERIFY_OUT = ROOT / "benchmarks" / "results" / "execute_verify.md"
INVALID_DIR = ROOT / "benchmarks" / "results" / "invalid"
GTFS_FEED = ROOT / "tests" / "data" / "gtfs" / "coquimbo.zip"
GTFS_GRAPH = ROOT / "tests" / "data" / "graphml" / "coquimbo_lonlat.graphml"


_NEW = ("reroute_queued", "reroute_at_package", "ground_hold", "swaps", "critical_first")


def _default_run():
    net = build_network("coquimbo", n_interchanges=60, n_routes=60, seed=0)
    sc = make_scenario(
        net, n_depots=5, n_packages=100, n_uavs=10, uav=UavParams(15.0, 600.0), seed=0
    )
    return sc, solve(sc).plan


def bench_policies(runs: int, ablation_runs: int) -> list[str]:
    sc, plan = _default_run()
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
        f"Planned makespan {planned:,.1f} s; planned holds "
        f"{plan.metrics['total_hold_time']:.1f} s.",
        "",
        "| policy | makespan (s) [95 %] | overrun | queueing at interchanges (s) [95 %] "
        "| ground holds at depots (s) | makespan − open_loop (s) [95 %] "
        "| queueing − open_loop (s) [95 %] | invalid runs | s per run |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for p, r in res.items():
        lines.append(_row(p, r, res["open_loop"], planned, wall[p]))
    o = res["open_loop"].makespan.mean() - planned
    rp = res["replan"].makespan.mean() - planned
    qo = res["open_loop"].total_queue.mean()
    qr = res["replan"].total_queue.mean()
    gr = float(np.mean(res["replan"].ground_hold))
    lines += [
        "",
        f"replan's overrun is {100 * rp / o:.0f} % of open_loop's; its queueing at "
        f"interchanges {100 * qr / qo:.0f} % (with its ground holds counted as queueing, "
        f"{100 * (qr + gr) / qo:.0f} %).",
        "",
    ]
    if ablation_runs:
        lines += _ablation(plan, sc, ctx, ablation_runs)
    return lines


def _row(name, r, base, planned, wall) -> str:
    m, lo, hi = r.mean_ci("makespan")
    q, qlo, qhi = r.mean_ci("total_queue")
    g = float(np.mean(r.ground_hold)) if r.ground_hold is not None else 0.0
    if r is base:
        dm = dq = ""
    else:
        d = paired_difference(base, r)
        e = paired_difference(base, r, "total_queue")
        dm = f"{d[0]:+.1f} [{d[1]:+.1f}, {d[2]:+.1f}]"
        dq = f"{e[0]:+.1f} [{e[1]:+.1f}, {e[2]:+.1f}]"
    return (
        f"| {name} | {m:,.1f} [{lo:,.1f}, {hi:,.1f}] | {100 * (m / planned - 1):+.2f} % "
        f"| {q:,.1f} [{qlo:,.1f}, {qhi:,.1f}] | {g:.1f} | {dm} | {dq} | {r.invalid_runs} "
        f"| {wall:.3f} |"
    )


def _ablation(plan, sc, ctx, runs: int) -> list[str]:
    """replan with each of this session's mechanisms off, and with all of them off."""
    alpha = alpha_by_interchange(sc)
    variants = {"replan (all on)": ReplanOptions()}
    for name in _NEW:
        variants[f"without {name}"] = ReplanOptions(**{name: False})
    variants["without all five"] = ReplanOptions(**dict.fromkeys(_NEW, False))
    base = simulate_plan(plan, alpha=alpha, pricing=sc.pricing, runs=runs, verify=True)
    lines = [
        f"### replan ablation ({runs} paired runs; differences against open_loop)",
        "",
        "| variant | makespan (s) [95 %] | overrun | queueing at interchanges (s) [95 %] "
        "| ground holds at depots (s) | makespan − open_loop (s) [95 %] "
        "| queueing − open_loop (s) [95 %] | invalid runs | s per run |",
        "|---|---|---|---|---|---|---|---|---|",
        _row("open_loop", base, base, plan.makespan, 0.0),
    ]
    for name, options in variants.items():
        t = time.perf_counter()
        r = simulate_plan(
            plan,
            alpha=alpha,
            pricing=sc.pricing,
            runs=runs,
            policy="replan",
            options=options,
            context=ctx,
            verify=True,
        )
        lines.append(_row(name, r, base, plan.makespan, (time.perf_counter() - t) / runs))
    return [*lines, ""]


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


@dataclass(frozen=True)
class VerifyScenario:
    """One scenario of the verification check and its share of the runs."""

    name: str
    weight: float
    """Share of the runs (the shares are normalised)."""
    network: dict[str, Any]
    """``build_network`` keywords (``gtfs=True``: the GTFS timetable scenario)."""
    K: int
    M: int
    N: int
    capacity: int
    flight_budget: float
    seed: int


def _verify_scenarios() -> list[VerifyScenario]:
    default = {"city": "coquimbo", "n_interchanges": 60, "n_routes": 60, "seed": 0}
    out = [
        VerifyScenario("default run (capacity 1)", 1.0, default, 5, 100, 10, 1, 600.0, 0),
        VerifyScenario("default run, capacity 2", 1.0, default, 5, 100, 10, 2, 600.0, 0),
        VerifyScenario(
            "GTFS timetable (Coquimbo buses)", 1.0, {"gtfs": True}, 5, 100, 10, 1, 600.0, 0
        ),
    ]
    for seed in range(1, 5):
        small = {"city": "coquimbo", "n_interchanges": 20, "n_routes": 20, "seed": seed}
        out.append(
            VerifyScenario(
                f"congested, capacity 1, seed {seed}", 3.0, small, 3, 40, 12, 1, 400.0, seed
            )
        )
        out.append(
            VerifyScenario(
                f"congested, capacity 2, seed {seed}", 3.0, small, 3, 40, 12, 2, 400.0, seed
            )
        )
    return out


#: Scenarios of ``--verify-runs``: the three 100-package ones take a twelfth of the runs
#: each (``replan`` costs about 1 s per run there), the eight congested small ones (20
#: interchanges, 40 packages, 12 UAVs, per-leg budget 200 s) the rest.
VERIFY_SCENARIOS = _verify_scenarios()

_VERIFY_POLICIES = ("ordered", "replan")


@functools.cache
def _verify_setup(index: int) -> tuple[Any, Any, WaitSource, Any]:
    """Scenario, plan, wait model and execution context (built once per process)."""
    sc_def = VERIFY_SCENARIOS[index]
    net_kw = dict(sc_def.network)
    if net_kw.pop("gtfs", False):
        net = build_network(graphml=GTFS_GRAPH, gtfs=GTFS_FEED, use_cache=False)
    else:
        net = build_network(net_kw.pop("city"), **net_kw)
    sc = make_scenario(
        net,
        n_depots=sc_def.K,
        n_packages=sc_def.M,
        n_uavs=sc_def.N,
        uav=UavParams(15.0, sc_def.flight_budget, "per_leg"),
        capacity=sc_def.capacity,
        seed=sc_def.seed,
    )
    plan = solve(sc).plan
    stage1 = StageIWaits(alpha_by_interchange(sc), sc.pricing)
    waits: WaitSource = stage1
    if any(r.departures is not None for r in plan.routes.values()):
        waits = TimetableWaits(plan, stage1)
    return sc, plan, waits, execution_context(plan)


def _classify(violations: list[str]) -> tuple[bool, bool]:
    capacity = any("more than capacity" in v for v in violations)
    budget = any("flight_budget" in v for v in violations)
    return capacity, budget


def _verify_job(job: tuple[int, str, int, int]) -> dict[str, Any]:
    """Execute and verify runs ``[start, stop)`` of one scenario under one policy."""
    index, policy, start, stop = job
    t0 = time.perf_counter()
    _, plan, waits, ctx = _verify_setup(index)
    plan_violations = verify_plan(plan)
    setup = time.perf_counter() - t0
    counts = {"runs": 0, "verified": 0, "invalid": 0, "capacity": 0, "budget": 0}
    first: list[str] = []
    t0 = time.perf_counter()
    for r in range(start, stop):
        ex = execute_plan(plan, policy=policy, waits=waits, seed=0, run=r, context=ctx)
        violations = verify_plan(ex)
        counts["runs"] += 1
        counts["verified"] += 1
        if violations:
            counts["invalid"] += 1
            cap, bud = _classify(violations)
            counts["capacity"] += cap
            counts["budget"] += bud
            if not first:
                first = violations[:5]
                INVALID_DIR.mkdir(parents=True, exist_ok=True)
                name = f"s{index}-{policy}-run{r}.json"
                (INVALID_DIR / name).write_text(json.dumps(ex.to_dict(), indent=1))
    return {
        "index": index,
        "policy": policy,
        "start": start,
        "stop": stop,
        "nice": os.nice(0),
        "counts": counts,
        "first": first,
        "plan_invalid": len(plan_violations),
        "planned_makespan": plan.makespan,
        "failed": len(plan.failed),
        "setup_s": setup,
        "run_s": time.perf_counter() - t0,
    }


def _split(total: int, weights: list[float]) -> list[int]:
    """``total`` split in proportion to ``weights`` (largest remainders)."""
    raw = [total * w / sum(weights) for w in weights]
    out = [int(x) for x in raw]
    for i in sorted(range(len(raw)), key=lambda i: raw[i] - out[i], reverse=True)[
        : total - sum(out)
    ]:
        out[i] += 1
    return out


def bench_verify(
    runs_per_policy: int,
    workers: int,
    chunk: int,
    log: Callable[[str], None],
    *,
    journal: Path,
    run_jobs: bool = True,
) -> list[str]:
    """The ``--verify-runs`` check; returns the Markdown lines.

    Each finished job (a chunk of runs of one scenario under one policy) is appended to
    ``journal`` (JSON Lines) at once; jobs already there are not run again, so a killed
    check resumes. ``run_jobs=False`` only reports what the journal holds.
    """
    shares = _split(runs_per_policy, [s.weight for s in VERIFY_SCENARIOS])
    # chunk-major, so that a partial check covers every scenario and both policies
    jobs = [
        (i, p, a, min(a + chunk, n))
        for a in range(0, max(shares), chunk)
        for i, n in enumerate(shares)
        if a < n
        for p in _VERIFY_POLICIES
    ]
    done: dict[tuple[int, str, int, int], dict[str, Any]] = {}
    if journal.exists():
        for line in journal.read_text(encoding="utf-8").splitlines():
            res = json.loads(line)
            done[(res["index"], res["policy"], res["start"], res["stop"])] = res
    pending = [j for j in jobs if j not in done]
    t0 = time.perf_counter()
    if run_jobs and pending:
        ctx = multiprocessing.get_context("fork")
        journal.parent.mkdir(parents=True, exist_ok=True)
        with ctx.Pool(workers) as pool, journal.open("a", encoding="utf-8") as out:
            for n_done, res in enumerate(pool.imap_unordered(_verify_job, pending), start=1):
                out.write(json.dumps(res) + "\n")
                out.flush()
                done[(res["index"], res["policy"], res["start"], res["stop"])] = res
                c = res["counts"]
                log(
                    f"{n_done}/{len(pending)} {VERIFY_SCENARIOS[res['index']].name} "
                    f"{res['policy']}: {c['runs']} runs, {c['invalid']} invalid, "
                    f"{res['run_s']:.0f} s"
                )
    wall = time.perf_counter() - t0
    results = [done[j] for j in jobs if j in done]
    missing = len(jobs) - len(results)
    rows: dict[tuple[int, str], dict[str, Any]] = {}
    for res in results:
        key = (res["index"], res["policy"])
        row = rows.setdefault(
            key,
            {
                "runs": 0,
                "verified": 0,
                "invalid": 0,
                "capacity": 0,
                "budget": 0,
                "run_s": 0.0,
                "first": [],
                "plan_invalid": res["plan_invalid"],
                "planned": res["planned_makespan"],
                "failed": res["failed"],
            },
        )
        for k, v in res["counts"].items():
            row[k] += v
        row["run_s"] += res["run_s"]
        row["first"] = row["first"] or res["first"]
    lines = [
        f"## Verification: {2 * runs_per_policy:,} executed runs of `ordered` and `replan`",
        "",
        "Every executed run (a plan file with realised times) checked by "
        "`uavhitch.verify.verify_plan`: every rule of the format, capacity at every "
        "interchange and the flight budget of every subtask included. Seed 0, run "
        "indices 0.. per scenario (the same vehicles for both policies).",
        "",
        "| scenario | K / M / N | capacity | plan makespan (s) | plan failures | policy "
        "| runs | verified | invalid | capacity broken | budget broken | s per run |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    totals = {
        p: {"runs": 0, "verified": 0, "invalid": 0, "capacity": 0, "budget": 0}
        for p in _VERIFY_POLICIES
    }
    for (i, p), row in sorted(rows.items()):
        d = VERIFY_SCENARIOS[i]
        for k in totals[p]:
            totals[p][k] += row[k]
        lines.append(
            f"| {d.name} | {d.K} / {d.M} / {d.N} | {d.capacity} | {row['planned']:,.0f} "
            f"| {row['failed']} | {p} | {row['runs']:,} | {row['verified']:,} "
            f"| {row['invalid']} | {row['capacity']} | {row['budget']} "
            f"| {row['run_s'] / max(1, row['runs']):.3f} |"
        )
    lines.append("")
    for p, t in totals.items():
        lines.append(
            f"- `{p}`: {t['runs']:,} runs, {t['verified']:,} verified, {t['invalid']} invalid "
            f"({t['capacity']} over capacity, {t['budget']} over the flight budget)."
        )
    every = sum(t["runs"] for t in totals.values())
    bad = sum(t["invalid"] for t in totals.values())
    cpu = sum(r["run_s"] for r in results)
    lines += [
        f"- In all: {every:,} executed runs, {bad} invalid; {cpu / 60:.1f} min of run "
        f"time in the workers (nice {max(r['nice'] for r in results) if results else 0}; "
        f"this session's wall clock {wall / 60:.1f} min with {workers} worker(s)).",
        "",
    ]
    if missing:
        lines += [
            f"**Partial:** {missing} of {len(jobs)} jobs ({chunk} runs each) not run yet; "
            "rerun the command to resume.",
            "",
        ]
    bad_plans = [
        (VERIFY_SCENARIOS[i].name, r["plan_invalid"])
        for (i, _), r in rows.items()
        if r["plan_invalid"]
    ]
    if bad_plans:
        lines += [f"Plans that break a rule before execution: {bad_plans}", ""]
    for (i, p), row in sorted(rows.items()):
        if row["first"]:
            lines += [f"First violations, {VERIFY_SCENARIOS[i].name}, {p}:", ""]
            lines += [f"    {v}" for v in row["first"]] + [""]
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--online-seeds", type=int, default=3)
    ap.add_argument(
        "--verify-runs",
        type=int,
        default=None,
        help="run only the verification check: this many executed runs per policy",
    )
    ap.add_argument("--workers", type=int, default=1, help="processes for --verify-runs")
    ap.add_argument("--chunk", type=int, default=50, help="runs per job of --verify-runs")
    ap.add_argument(
        "--journal",
        type=Path,
        default=None,
        help="JSON Lines of finished --verify-runs jobs, resumed from "
        "(default benchmarks/results/execute_verify-N.jsonl)",
    )
    ap.add_argument(
        "--report-only", action="store_true", help="--verify-runs: only report the journal"
    )
    ap.add_argument(
        "--ablation-runs",
        type=int,
        default=0,
        help="also run replan with each new mechanism off, this many paired runs (0: skip)",
    )
    args = ap.parse_args()
    machine = (
        f"Machine: {cpu_model()}, nproc = {n_cores()}, Python {platform.python_version()}, "
        f"numpy {np.__version__}."
    )
    if args.verify_runs is not None:
        if args.verify_runs < 1:
            ap.error("--verify-runs must be >= 1")

        def log(msg: str) -> None:
            sys.stderr.write(msg + "\n")
            sys.stderr.flush()

        lines = [
            "# Closed-loop execution: verification of executed runs",
            "",
            f"Command: `python benchmarks/bench_execute.py --verify-runs {args.verify_runs} "
            f"--workers {args.workers}`",
            "",
            machine,
            "",
            *bench_verify(
                args.verify_runs,
                args.workers,
                args.chunk,
                log,
                journal=args.journal
                or VERIFY_OUT.with_name(f"execute_verify-{args.verify_runs}.jsonl"),
                run_jobs=not args.report_only,
            ),
        ]
        VERIFY_OUT.write_text("\n".join(lines) + "\n", encoding="utf-8")
        sys.stdout.write("\n".join(lines) + "\n")
        invalid = sum(1 for line in lines if line.startswith("First violations"))
        return 1 if invalid else 0
    lines = [
        "# Closed-loop execution: benchmark",
        "",
        f"Command: `python benchmarks/bench_execute.py --runs {args.runs} "
        f"--online-seeds {args.online_seeds}"
        + (f" --ablation-runs {args.ablation_runs}`" if args.ablation_runs else "`"),
        "",
        machine,
        "",
        *bench_policies(args.runs, args.ablation_runs),
        *bench_online(args.online_seeds),
    ]
    OUT.write_text("\n".join(lines) + "\n", encoding="utf-8")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
