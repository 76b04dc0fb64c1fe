"""Benchmark of Layer 1 task allocation (paper, Table 1 and Sec. IV).

Run on purpose (not a test)::

    python benchmarks/bench_allocation.py            # full run, writes the results file
    python benchmarks/bench_allocation.py --quick    # fewer repetitions, smaller grid

Instances
---------
* ``road``: the bundled Coquimbo main-road network (``uavhitch.network.load_city``,
  1,226 nodes, one-way streets, vehicle travel times): ``K + M`` distinct random nodes,
  times = shortest road travel times (scipy Dijkstra from and to the depots; the
  package-to-package entries, never used by Layer 1, are left ``inf``).
* ``euclid``: ``K + M`` random points in a 10 km square, times = distance / 15 m/s.

Timings are wall clock of the whole :func:`uavhitch.allocation.allocate` call
(validation, circulation, tour, split, local search, lower bound), medians over the
seeds / repetitions, on one core.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from _machine import cpu_model
from _machine import nproc as n_cores
from uavhitch.allocation import allocate

RESULTS = Path(__file__).resolve().parent / "results" / "allocation.md"

M_GRID = (10, 20, 50, 100, 200, 400, 600)
K_GRID = (2, 3, 4, 5, 10, 15, 20)
PAPER_TABLE1 = {
    10: (0.010, 0.016, 0.037, 0.088, 0.258, 0.923, 1.875),
    20: (0.013, 0.019, 0.041, 0.100, 0.294, 0.975, 2.192),
    50: (0.013, 0.024, 0.048, 0.133, 0.350, 1.182, 2.646),
    100: (0.015, 0.021, 0.051, 0.128, 0.360, 1.203, 2.685),
    200: (0.019, 0.034, 0.082, 0.216, 0.533, 1.802, 3.790),
    400: (0.029, 0.047, 0.123, 0.263, 0.735, 2.644, 5.024),
    600: (0.036, 0.057, 0.152, 0.403, 11.585, 2.880, 5.989),
}
N_TABLE1 = 10  # the paper does not state N for Table 1


def _road_graph() -> csr_matrix:
    from uavhitch.network.cities import load_city

    road = load_city("coquimbo").road
    nodes = sorted(road.nodes)
    pos = {v: i for i, v in enumerate(nodes)}
    best: dict[tuple[int, int], float] = {}
    for u, v, d in road.edges(data=True):
        key = (pos[u], pos[v])
        best[key] = min(best.get(key, np.inf), float(d["travel_time"]))
    rows, cols = zip(*best, strict=True)
    return csr_matrix((list(best.values()), (rows, cols)), shape=(len(nodes), len(nodes)))


def road_instance(graph: csr_matrix, m: int, k: int, seed: int):
    rng = np.random.default_rng(seed)
    pick = rng.choice(graph.shape[0], size=m + k, replace=False)
    fwd = dijkstra(graph, directed=True, indices=pick[:k])[:, pick]  # (K, K+M)
    bwd = dijkstra(graph.T.tocsr(), directed=True, indices=pick[:k])[:, pick]  # to depots
    t = np.full((m + k, m + k), np.inf)
    t[:k, :] = fwd
    t[:, :k] = bwd.T
    np.fill_diagonal(t, 0.0)
    return t, list(range(k)), list(range(k, k + m))


def euclid_instance(m: int, k: int, seed: int):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 10_000, (m + k, 2))
    t = np.linalg.norm(xy[:, None] - xy[None], axis=2) / 15.0
    return t, list(range(k)), list(range(k, k + m))


def timed(fn, reps: int):
    out = None
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def machine() -> str:
    cpu, nproc = cpu_model(), n_cores()
    import ortools

    return (
        f"{cpu}, nproc = {nproc}, Python {platform.python_version()}, "
        f"numpy {np.__version__}, OR-Tools {ortools.__version__}"
    )


def table1(graph, seeds: int, lines: list[str]) -> None:
    lines += [
        "## Table 1 grid on the road network (Coquimbo, 1,226 nodes)",
        "",
        f"N = {N_TABLE1} UAVs; {seeds} random instances per cell; median seconds of the",
        "whole `allocate` call. Cell: `mct` time / `mct_paper` time (paper's time).",
        "",
        "| M | " + " | ".join(f"K={k}" for k in K_GRID) + " |",
        "|---|" + "---|" * len(K_GRID),
    ]
    gaps: dict[tuple[int, int], tuple[float, float, float]] = {}
    speedups: list[float] = []
    speedups_paper: list[float] = []
    for m in M_GRID:
        cells = []
        for ki, k in enumerate(K_GRID):
            tm, tp, g_m, g_p, imp = [], [], [], [], []
            for s in range(seeds):
                t, d, p = road_instance(graph, m, k, seed=1000 * m + 10 * k + s)
                a_t, a = timed(lambda t=t, d=d, p=p: allocate(t, d, p, N_TABLE1), 1)
                b_t, b = timed(
                    lambda t=t, d=d, p=p: allocate(t, d, p, N_TABLE1, method="mct_paper"), 1
                )
                tm.append(a_t)
                tp.append(b_t)
                g_m.append(a.gap)
                g_p.append(b.gap)
                imp.append(1 - a.makespan / b.makespan)
            gaps[(m, k)] = (
                statistics.median(g_m),
                statistics.median(g_p),
                statistics.median(imp),
            )
            speedups.append(PAPER_TABLE1[m][ki] / statistics.median(tm))
            speedups_paper.append(PAPER_TABLE1[m][ki] / statistics.median(tp))
            cells.append(
                f"{statistics.median(tm):.4f} / {statistics.median(tp):.4f} "
                f"({PAPER_TABLE1[m][ki]:.3f})"
            )
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
        print(lines[-1], file=sys.stderr)
    lines += [
        "",
        "Paper's time / our time over the 49 cells: `mct_paper` (the same algorithm) median "
        f"{statistics.median(speedups_paper):.0f}x, smallest {min(speedups_paper):.1f}x;",
        f"`mct` median {statistics.median(speedups):.0f}x, smallest {min(speedups):.1f}x",
        "(`mct` spends a fixed, deterministic budget of perturbation rounds on instances",
        "with M <= 200). Different machines and an unstated N in the paper: this only",
        "places the orders of magnitude.",
        "",
        "Makespan: median gap to the lower bound of `mct` / of `mct_paper`, and median",
        "improvement of `mct` over the paper's split (same instances).",
        "",
        "| M | " + " | ".join(f"K={k}" for k in K_GRID) + " |",
        "|---|" + "---|" * len(K_GRID),
    ]
    for m in M_GRID:
        row = [
            f"{100 * gaps[(m, k)][0]:.1f}% / {100 * gaps[(m, k)][1]:.1f}% "
            f"(-{100 * gaps[(m, k)][2]:.1f}%)"
            for k in K_GRID
        ]
        lines.append(f"| {m} | " + " | ".join(row) + " |")
    lines.append("")


def large(reps: int, lines: list[str]) -> None:
    lines += [
        "## Large random instances (10 km square, Euclidean / 15 m/s)",
        "",
        f"Median of {reps} runs of the same instance (seed 1).",
        "",
        "| M | K | N | method | time (s) | makespan (s) | lower bound (s) | gap |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for m, k, n in ((600, 20, 10), (600, 20, 20), (2000, 30, 30), (5000, 30, 30)):
        t, d, p = euclid_instance(m, k, seed=1)
        for method in ("mct", "mct_paper"):
            sec, a = timed(
                lambda t=t, d=d, p=p, n=n, mt=method: allocate(t, d, p, n, method=mt), reps
            )
            lines.append(
                f"| {m} | {k} | {n} | {method} | {sec:.4f} | {a.makespan:.1f} | "
                f"{a.lower_bound:.1f} | {100 * a.gap:.2f}% |"
            )
            print(lines[-1], file=sys.stderr)
    lines.append("")


def improvement_by_n(graph, seeds: int, lines: list[str]) -> None:
    lines += [
        "## Improvement over the paper's split, by fleet size (road network, M = 200, K = 5)",
        "",
        "| N | makespan mct_paper | makespan mct | improvement | gap mct_paper | gap mct |",
        "|---|---|---|---|---|---|",
    ]
    for n in (2, 5, 10, 20, 40):
        mp, mm, gp, gm = [], [], [], []
        for s in range(seeds):
            t, d, p = road_instance(graph, 200, 5, seed=77 + s)
            a = allocate(t, d, p, n)
            b = allocate(t, d, p, n, method="mct_paper")
            mp.append(b.makespan)
            mm.append(a.makespan)
            gp.append(b.gap)
            gm.append(a.gap)
        med = statistics.median
        lines.append(
            f"| {n} | {med(mp):.0f} | {med(mm):.0f} | "
            f"{100 * med([1 - x / y for x, y in zip(mm, mp, strict=True)]):.1f}% | "
            f"{100 * med(gp):.1f}% | {100 * med(gm):.1f}% |"
        )
    lines.append("")


def routing_baseline(graph, lines: list[str], limits: tuple[float, ...]) -> None:
    lines += [
        "## OR-Tools routing baseline (global span) vs MCT (road network)",
        "",
        "One instance per row (seed 5); routing time is its time limit plus model building.",
        "",
        "| M | K | N | method | time (s) | makespan (s) | gap to lower bound |",
        "|---|---|---|---|---|---|---|",
    ]
    for m, k, n in ((20, 3, 3), (50, 5, 5), (100, 5, 10), (200, 10, 10)):
        t, d, p = road_instance(graph, m, k, seed=5)
        runs = [("mct", None), ("mct_paper", None)] + [("routing", x) for x in limits]
        for method, lim in runs:
            t0 = time.perf_counter()
            a = allocate(t, d, p, n, method=method, time_limit=lim)
            sec = time.perf_counter() - t0
            name = method if lim is None else f"routing {lim:g} s"
            lines.append(
                f"| {m} | {k} | {n} | {name} | {sec:.3f} | {a.makespan:.0f} | {100 * a.gap:.1f}% |"
            )
            print(lines[-1], file=sys.stderr)
    lines.append("")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer seeds and repetitions")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    seeds = 2 if args.quick else 5
    reps = 3 if args.quick else 7
    limits = (1.0,) if args.quick else (1.0, 10.0)
    graph = _road_graph()
    allocate(*euclid_instance(50, 3, seed=0), 3)  # warm up imports and OR-Tools
    lines = [
        "# Layer 1 task allocation: benchmark results",
        "",
        f"Command: `python benchmarks/bench_allocation.py{' --quick' if args.quick else ''}`",
        "",
        f"Machine: {machine()}. Single process (one core used).",
        "",
        "Methods: `mct` = Algorithm 2 + optimal cyclic split + depot re-choice + local",
        "search; `mct_paper` = Algorithm 2 with the paper's split (fill to |T|/N). The",
        "lower bound is max(hub relaxation of P1 / N, longest cheapest round trip); gap =",
        "(makespan - lb) / lb. Reference timings quoted from the paper (Table 1, 846-node",
        "network) and, for Stanford's MergeSplitTours, 25 s for 500 x 20 and 5275 s for",
        "5000 x 30 (from the task brief, not re-run here).",
        "",
    ]
    t0 = time.perf_counter()
    load0 = os.getloadavg()
    large(reps, lines)
    table1(graph, seeds, lines)
    improvement_by_n(graph, seeds, lines)
    routing_baseline(graph, lines, limits)
    load1 = os.getloadavg()
    lines.append(
        f"Total benchmark wall time: {time.perf_counter() - t0:.0f} s. Load average "
        f"(1 min) at start {load0[0]:.2f}, at end {load1[0]:.2f}: the machine is shared, "
        "so single timings can be inflated by other processes."
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
