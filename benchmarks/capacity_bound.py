"""The congestion lower bound on the makespan (``uavhitch.congestion``) on a real plan.

Usage::

    python benchmarks/capacity_bound.py [--runs 3] [--lp] [--improve-rounds R]
        -- [uavhitch plan options]

e.g. ``python benchmarks/capacity_bound.py -- --city coquimbo-full --packages 10000
--uavs 1000 --depots 30``. Plans the scenario with :func:`uavhitch.solve` (with the
Layer 1 ↔ Layer 2 feedback if ``--improve-rounds`` is given), verifies the plan, then
computes :meth:`uavhitch.Solution.congestion_bound` ``--runs`` times (the median of its
wall time is reported; the bound is deterministic, checked) and prints a Markdown block:
the makespan, Layer 1's bound, the capacity LP's bound, the integral (MILP) bound, the
ratios, the forced legs, the
binding interchanges with their waits, the LP solves and the time. ``--lp`` also solves
with HiGHS (``solver="lp"``: each timetable route's own wait; minutes at 10,000
packages) as a cross-check of the max-flow solver.

This replaces the former one-interchange-at-a-time capacity bound (``ceil(n_i / C)
W_i`` over the packages that cannot be served without boarding at interchange ``i``,
found by re-running Layer 1's estimate with boarding at ``i`` made useless). The LP
counts only first boardings, so it does not contain that bound in general (a leg
forced to board at ``i`` second is not counted there); on the instances measured it is
above it (100,000 packages: 17,897 s against 16,280 s).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from _machine import cpu_model, nproc
from uavhitch import verify_plan
from uavhitch.cli import build_parser
from uavhitch.cli.plan import _scenario
from uavhitch.solver import solve


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--lp", action="store_true", help="also solve with HiGHS")
    parser.add_argument("--improve-rounds", type=int, default=0)
    cut = argv.index("--") if "--" in argv else len(argv)
    args = parser.parse_args(argv[:cut])
    plan_argv = argv[cut + 1 :]
    plan_args = build_parser().parse_args(["plan", *plan_argv])
    scenario = _scenario(plan_args)
    t0 = time.perf_counter()
    solution = solve(
        scenario,
        planner=plan_args.planner,
        allocation=plan_args.allocation,
        estimate=plan_args.estimate,
        improve_rounds=args.improve_rounds,
    )
    t_plan = time.perf_counter() - t0
    violations = verify_plan(solution.plan)
    if violations:
        raise SystemExit(f"the plan is invalid: {violations[:3]}")
    bounds = []
    for _ in range(args.runs):
        bounds.append(solution.congestion_bound())
    if len({b.bound_s for b in bounds}) != 1:
        raise SystemExit(f"the bound is not deterministic: {[b.bound_s for b in bounds]}")
    b = bounds[0]
    secs = statistics.median(x.seconds for x in bounds)
    makespan = float(solution.plan.metrics["makespan"])
    wait = scenario.network.wait
    print(
        f"command: uavhitch plan {' '.join(plan_argv)}"
        + (f" --improve-rounds {args.improve_rounds}" if args.improve_rounds else "")
    )
    print(f"machine: {cpu_model()}, {nproc()} cores, Python {sys.version.split()[0]}")
    print()
    print("| quantity | value |")
    print("|---|---|")
    print(f"| plan makespan (verified) | {makespan:,.1f} s (planned in {t_plan:.1f} s) |")
    print(f"| delivered | {solution.plan.delivered:,} of {scenario.n_packages:,} |")
    print(f"| Layer 1's lower bound | {b.layer1_bound_s:,.1f} s |")
    print(f"| capacity LP bound | {b.lp_bound_s:,.1f} s (feasible at {b.lp_feasible_s:,.1f} s) |")
    print(f"| integral bound (MILP) | {b.integral_bound_s:,.1f} s |")
    print(f"| lower bound (the largest) | {b.bound_s:,.1f} s |")
    print(f"| makespan / Layer 1's bound | {makespan / b.layer1_bound_s:.3f} |")
    print(f"| makespan / lower bound | {makespan / b.bound_s:.3f} |")
    print(f"| 1.30 × Layer 1's bound | {1.3 * b.layer1_bound_s:,.1f} s |")
    print(f"| forced boardings (legs) / packages | {b.forced_legs} / {b.forced_packages} |")
    binding = ", ".join(f"i{i} (W {wait[i]:.1f} s)" for i in b.binding[:8]) or "none"
    print(f"| binding interchanges | {binding} |")
    print(
        f"| bound compute | {secs:.2f} s median of {args.runs} ({b.lp_solves} max flows and "
        "MILPs; space, estimates from the interchanges and Layer 1's bound included) |"
    )
    if args.lp:
        t1 = time.perf_counter()
        lp = solution.congestion_bound(solver="lp")
        print(
            f"| HiGHS LP (cross-check) | {lp.lp_bound_s:,.1f} s in {time.perf_counter() - t1:.1f} s"
            f" ({lp.lp_solves} LPs) |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
