"""How large a problem each planner handles on this machine (the README's Limits table).

Run on purpose (not a test)::

    python benchmarks/bench_limits.py            # writes benchmarks/results/limits.md
    python benchmarks/bench_limits.py --budget 30 --max-packages 3200

On the bundled city (Coquimbo – La Serena, 60 interchanges, 60 routes, 5 depots, 600 s
of flight per battery), each planner is run end to end (``uavhitch.solver.solve``:
Stage I, Layer 1, Layer 2, as ``uavhitch plan`` does) for M = 100, 200, 400, ...
packages with N = M / 10 UAVs, until one run takes longer than the budget (default
60 s) or M reaches ``--max-packages``. Reported per planner: the largest M within the
budget, its wall time and peak memory (``ru_maxrss``), and the first M past the
budget. One run per size: this measures where the planners stop being usable, not
their speed (BENCHMARKS.md has medians of repeated runs). The memory limit of
``uavhitch._limits`` is printed too.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from _machine import cpu_model  # noqa: E402
from _machine import nproc as n_cores  # noqa: E402

CHILD = """
import json, resource, sys, time
from uavhitch.scenario import UavParams, build_network, make_scenario
from uavhitch.solver import solve
planner, m = sys.argv[1], int(sys.argv[2])
net = build_network("coquimbo", n_interchanges=60, n_routes=60, seed=0)
sc = make_scenario(net, n_depots=5, n_packages=m, n_uavs=max(1, m // 10),
                   uav=UavParams(speed=15.0, flight_budget=600.0), seed=0)
t = time.perf_counter()
sol = solve(sc, planner=planner)
wall = time.perf_counter() - t
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"wall": wall, "rss_mb": rss, "delivered": sol.plan.delivered}))
"""


def run(planner: str, m: int, budget: float) -> dict | None:
    """One run in a fresh interpreter, killed past the budget (None then)."""
    import json
    import os

    env = dict(os.environ, UAVHITCH_NO_TIME_LIMITS="1")
    try:
        out = subprocess.run(
            [sys.executable, "-c", CHILD, planner, str(m)],
            capture_output=True,
            text=True,
            timeout=budget + 30.0,  # + scenario building
            env=env,
            check=False,
        )
    except subprocess.TimeoutExpired:
        return None
    if out.returncode != 0:
        return {"error": out.stderr.strip().splitlines()[-1] if out.stderr else "failed"}
    row = json.loads(out.stdout.strip().splitlines()[-1])
    return row if row["wall"] <= budget else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--budget", type=float, default=60.0, help="seconds per run")
    parser.add_argument("--max-packages", type=int, default=6400)
    parser.add_argument("--planners", default="direct,single_hop,cabps,cbs")
    parser.add_argument("--out", type=Path, default=HERE / "results" / "limits.md")
    args = parser.parse_args()
    from uavhitch._limits import max_points, memory_budget

    lines = [
        "# Largest problems per planner (benchmarks/bench_limits.py)",
        "",
        f"Machine: {cpu_model()}, {n_cores()} cores; memory limit "
        f"{memory_budget() / 2**30:.1f} GiB (K + M <= {max_points():,}); budget "
        f"{args.budget:g} s per run (solve only), N = M / 10 UAVs, K = 5, Coquimbo, "
        "60 interchanges, 60 routes.",
        "",
        "| planner | largest M within budget | wall (s) | peak RSS (MB) | delivered "
        "| first M past budget |",
        "|---|---|---|---|---|---|",
    ]
    for planner in args.planners.split(","):
        best, past = None, None
        m = 100
        while m <= args.max_packages:
            t0 = time.perf_counter()
            row = run(planner, m, args.budget)
            print(f"{planner} M={m}: {row} ({time.perf_counter() - t0:.0f} s)", flush=True)
            if row is None or "error" in row:
                past = m
                break
            best = (m, row)
            m *= 2
        if best is None:
            lines.append(f"| {planner} | < 100 | | | | {past} |")
        else:
            bm, row = best
            lines.append(
                f"| {planner} | {bm:,} | {row['wall']:.1f} | {row['rss_mb']:.0f} | "
                f"{row['delivered']:,} | {past if past else f'> {args.max_packages:,}'} |"
            )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))
    _ = resource  # imported for the child's measurement note


if __name__ == "__main__":
    main()
