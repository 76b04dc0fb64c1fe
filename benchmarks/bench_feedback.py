"""Benchmark: the Layer 1 ↔ Layer 2 feedback (``uavhitch.feedback``) against congestion.

For each case the scenario is solved once without feedback (the paper's Algorithm 1:
Stage I, Layer 1, Layer 2), then :func:`uavhitch.feedback.improve_plan` runs on that
plan ``--runs`` times with ``--rounds`` rounds, in the same process, with its ride stage
(:mod:`uavhitch.rides`) and, as the ablation, without it (``ride_stage=False``: the
LNS alone). The plan it returns is the same every time (asserted: the search is
deterministic for a number of rounds), so its quality is measured once; its seconds
are the median of the runs. Every plan is verified. The makespans are compared with
Layer 1's lower bound and with the congestion lower bound
(:func:`uavhitch.congestion.congestion_bound`, which counts the interchanges' capacity).

Cases (T̄ = 600 s per leg, 15 m/s, capacity 1, seed 0, CABPS, ``mct``):

* ``default``: ``uavhitch plan`` with no options (bundled Coquimbo, 60 interchanges,
  60 routes + the bus line, 5 depots, 100 packages, 10 UAVs);
* ``full-1k``: ``uavhitch plan --city coquimbo-full --uavs 100 --depots 10
  --packages 1000``;
* ``full-10k``: ``uavhitch plan --city coquimbo-full --uavs 1000 --depots 30
  --packages 10000``;
* ``full-100k`` (not in the default ``--cases``): ``--uavs 10000 --depots 50
  --packages 100000``.

The ``full-*`` cases need aequilibrae (skipped with a note when it is absent).

Usage::

    python benchmarks/bench_feedback.py [--cases default,full-1k,full-10k] [--rounds 50]
        [--runs 3] [--ride-cp DTIME] [--out benchmarks/results/feedback.md]

``--ride-cp``: the ride stage's runs also search the exact model of the ride schedule
after its LNS (:func:`uavhitch.rides_cp.optimise_rides`, CP-SAT deterministic time).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from pathlib import Path
from typing import Any

from _machine import cpu_model, nproc
from uavhitch.congestion import congestion_bound
from uavhitch.errors import UavHitchError
from uavhitch.feedback import improve_plan
from uavhitch.planning import SearchSpace, plan_tours, resolve_planner
from uavhitch.planning import passage_times as planning_passage_times
from uavhitch.scenario import UavParams, build_network, make_scenario
from uavhitch.solver import solve
from uavhitch.verify import verify_plan

ROOT = Path(__file__).resolve().parents[1]

CASES: dict[str, dict[str, Any]] = {
    "default": {"city": "coquimbo", "depots": 5, "packages": 100, "uavs": 10},
    "full-1k": {"city": "coquimbo-full", "depots": 10, "packages": 1_000, "uavs": 100},
    "full-10k": {"city": "coquimbo-full", "depots": 30, "packages": 10_000, "uavs": 1_000},
    "full-100k": {"city": "coquimbo-full", "depots": 50, "packages": 100_000, "uavs": 10_000},
}


def run_case(name: str, rounds: int, runs: int, ride_cp: float = 0.0) -> dict[str, Any]:
    c = CASES[name]
    net = build_network(c["city"], n_interchanges=60, n_routes=60, seed=0)
    scenario = make_scenario(
        net,
        n_depots=c["depots"],
        n_packages=c["packages"],
        n_uavs=c["uavs"],
        uav=UavParams(speed=15.0, flight_budget=600.0, budget_mode="per_leg"),
        capacity=1,
        seed=0,
    )
    t = time.perf_counter()
    sol = solve(scenario)  # no feedback: the paper's Algorithm 1
    solve_s = time.perf_counter() - t
    assert sol.allocation is not None
    assert verify_plan(sol.plan) == [], "the first plan must verify"
    space = SearchSpace.from_scenario(scenario)
    spec = resolve_planner("cabps")
    tours = sol.allocation.tours
    # the PlanningResult (with its paths) of the same tours: the same plan as solve's
    first = plan_tours(space, tours, planner=spec, payment=sol.payment)
    m0 = float(first.plan.metrics["makespan"])
    assert m0 == sol.plan.metrics["makespan"]
    out: dict[bool, Any] = {}
    for with_rides in (False, True):
        seconds, cpu, plans, report = [], [], [], None
        for _ in range(runs):
            t, c0 = time.perf_counter(), time.process_time()
            best, report = improve_plan(
                space,
                tours,
                first,
                sol.times,
                planner=spec,
                payment=sol.payment,
                rounds=rounds,
                ride_stage=with_rides,
                ride_cp=ride_cp if with_rides else 0.0,
            )
            seconds.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c0)
            plans.append(best.plan.to_json())
        assert report is not None
        assert len(set(plans)) == 1, "the feedback must be deterministic"
        assert verify_plan(best.plan) == [], "the improved plan must verify"
        assert best.plan.delivered >= first.plan.delivered
        out[with_rides] = (best, report, seconds, cpu)
    best, report, seconds, cpu = out[True]
    lns_best, lns_report, lns_seconds, lns_cpu = out[False]
    m1 = float(best.plan.metrics["makespan"])
    lb = sol.allocation_lower_bound
    t = time.perf_counter()
    cb = congestion_bound(space, planning_passage_times(space), upper=m0)
    bound_s = time.perf_counter() - t
    rides = report.rides.to_dict() if report.rides is not None else {}
    return {
        "case": name,
        "M": scenario.n_packages,
        "N": scenario.n_uavs,
        "K": scenario.n_depots,
        "interchanges": len(net.interchange_nodes),
        "solve_s": solve_s,
        "estimate_layer1_s": sol.allocation_makespan,
        "lower_bound_s": lb,
        "makespan_before_s": m0,
        "makespan_after_s": m1,
        "ratio_before": m0 / lb,
        "ratio_after": m1 / lb,
        "hold_before_s": report.hold_before,
        "hold_after_s": report.hold_after,
        "rides": int(best.plan.metrics["rides"]),
        "rounds": report.rounds,
        "accepted": report.accepted,
        "moved": report.moved_packages,
        "stopped": report.stopped,
        "feedback_s": seconds,
        "feedback_cpu_s": cpu,
        "lns_makespan_s": float(lns_best.plan.metrics["makespan"]),
        "lns_rounds": lns_report.rounds,
        "lns_stopped": lns_report.stopped,
        "lns_s": lns_seconds,
        "lns_cpu_s": lns_cpu,
        "ride_stage": rides,
        "congestion_bound_s": cb.bound_s,
        "congestion_bound_seconds": bound_s,
        "load": os.getloadavg()[0],
    }


def _med(xs: list[float]) -> str:
    return f"{statistics.median(xs):.1f} ({min(xs):.1f}-{max(xs):.1f})"


def ride_table(rows: list[dict[str, Any]]) -> str:
    """The ride stage and the ablation (the LNS alone), against both bounds."""
    lines = [
        "| case | Layer 1 bound | congestion bound | makespan, no feedback "
        "| LNS alone (× L1, × cong.) | ride stage + LNS (× L1, × cong.) "
        "| ride packages | rides end: construction → search (iterations) | stage "
        "| LNS alone CPU s | with ride stage CPU s |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        rs = r["ride_stage"]
        lb, cb = r["lower_bound_s"], r["congestion_bound_s"]
        lns, m1 = r["lns_makespan_s"], r["makespan_after_s"]
        if rs and rs.get("ride_makespan_s") is not None:
            ends = (
                f"{rs['ride_makespan_first_s']:,.1f} → {rs['ride_makespan_s']:,.1f} s "
                f"({rs['iterations']:,})"
            )
            cp = rs.get("cp")
            if cp:  # the exact model after the LNS (--ride-cp)
                ends += (
                    f"; CP-SAT {cp['makespan_before_s']:,.1f} → {cp['makespan_after_s']:,.1f} s"
                    f" ({cp['ways']} ways, {cp['solver_status']}, {cp['status']})"
                )
        else:
            ends = "—"
        stage = "—"
        if rs:
            stage = rs["status"] + (f": {rs['reason']}" if rs["reason"] else "")
        lines.append(
            f"| {r['case']} | {lb:,.1f} | {cb:,.1f} | {r['makespan_before_s']:,.1f} "
            f"| {lns:,.1f} ({lns / lb:.3f}, {lns / cb:.3f}) "
            f"| {m1:,.1f} ({m1 / lb:.3f}, {m1 / cb:.3f}) "
            f"| {rs.get('ride_packages', 0) if rs else 0} | {ends} | {stage} "
            f"| {_med(r['lns_cpu_s'])} | {_med(r['feedback_cpu_s'])} |"
        )
    return "\n".join(lines) + "\n"


def table(rows: list[dict[str, Any]], rounds: int, runs: int) -> str:
    lines = [
        f"Feedback with `--rounds {rounds}`, seconds = median of {runs} runs "
        f"(min-max; CPU: process time, which the machine's load disturbs less); "
        f"{cpu_model()}, nproc {nproc()}, Python {platform.python_version()}; load = "
        "1-minute load average at the end of the case.",
        "",
        "| case | M × N × K | Layer 1 bound | Layer 1 estimate | makespan before "
        "| ratio | makespan after | ratio | holds before → after | rounds (moves, moved) "
        "| feedback wall s | feedback CPU s | solve s | load |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        s = r["feedback_s"]
        lines.append(
            f"| {r['case']} | {r['M']:,} × {r['N']:,} × {r['K']} | {r['lower_bound_s']:,.1f} "
            f"| {r['estimate_layer1_s']:,.1f} | {r['makespan_before_s']:,.1f} "
            f"| {r['ratio_before']:.3f} | {r['makespan_after_s']:,.1f} | {r['ratio_after']:.3f} "
            f"| {r['hold_before_s']:,.0f} → {r['hold_after_s']:,.0f} s "
            f"| {r['rounds']} ({r['accepted']}, {r['moved']}), {r['stopped']} "
            f"| {statistics.median(s):.1f} ({min(s):.1f}-{max(s):.1f}) "
            f"| {statistics.median(r['feedback_cpu_s']):.1f} | {r['solve_s']:.1f} "
            f"| {r['load']:.1f} |"
        )
    return "\n".join(lines) + "\n\n" + ride_table(rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--cases", default="default,full-1k,full-10k")
    ap.add_argument("--rounds", type=int, default=50)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument(
        "--ride-cp",
        type=float,
        default=0.0,
        metavar="DTIME",
        help="the ride stage's exact-model search (improve_plan's ride_cp; 0: off)",
    )
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "feedback.md")
    args = ap.parse_args()
    rows = []
    for name in args.cases.split(","):
        try:
            rows.append(run_case(name, args.rounds, args.runs, args.ride_cp))
        except UavHitchError as exc:  # e.g. coquimbo-full without aequilibrae
            print(f"{name}: skipped ({exc})")
            continue
        print(table(rows[-1:], args.rounds, args.runs), flush=True)
    text = "# Layer 1 ↔ Layer 2 feedback\n\n" + table(rows, args.rounds, args.runs)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
