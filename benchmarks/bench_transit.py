"""Dense transit (issue 12, item 5): Layer 1's estimate and the whole plan with many
interchanges and routes.

Usage::

    python benchmarks/bench_transit.py [--runs 3] [--ratio 600x400x200]
        [--full 1226x1000x500] [--baseline DIR] [--depots 5]
        [--out benchmarks/results/transit.md]

Sizes are ``interchanges x routes x packages`` on the bundled city (seed 0, 5 depots,
10 UAVs, the CLI's defaults otherwise).

1. Same process, one space of the ``--ratio`` size: the label searches of the former
   estimate (rounds of rides, ``planning.estimate._label_search``) against the
   bucketed ones (``_bucket_search``), for two depots, forward and reversed, medians
   of ``--runs``; the arrivals are checked equal bit for bit.
2. The ``--full`` size: the search space's construction, its static bounds to every
   target (per target, against the former two all-pairs Dijkstras, same process) and
   the whole estimate (bucketed) in this process, medians of ``--runs``; then the whole
   ``uavhitch plan`` in fresh processes, ``--runs`` times: wall and CPU time, the stage
   times the CLI reports, peak RSS, and the plan's sha256 (the same every run). With
   ``--baseline DIR`` (a ``src`` directory of another checkout, e.g. from ``git archive
   <commit> src``) the same plan runs with that code too, interleaved, and the ratio
   of the medians is reported (the plans must be byte-identical). ``--ratio ""``
   skips part 1. ``--depots K``: the number of depots of part 2.

The machine is shared: each timing is preceded by the load average, and the ratio of
part 1 is the number to compare across machines.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from _machine import cpu_model, nproc

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from uavhitch.planning import estimate as est  # noqa: E402
from uavhitch.planning.space import SearchSpace  # noqa: E402
from uavhitch.scenario import build_network, make_scenario  # noqa: E402


def size(text: str) -> tuple[int, int, int]:
    """``"IxLxM"`` as three integers."""
    i, r, m = (int(x) for x in text.lower().split("x"))
    return i, r, m


def _runs(xs: list[float]) -> str:
    return ", ".join(f"{x:.2f}" for x in xs)


def load() -> str:
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def scenario(n_i: int, n_r: int, n_m: int, n_depots: int = 5):  # a Scenario
    net = build_network("coquimbo", n_interchanges=n_i, n_routes=n_r, seed=0)
    return make_scenario(net, n_depots=n_depots, n_packages=n_m, n_uavs=10, seed=0)


def ratio_part(text: str, runs: int) -> list[str]:
    n_i, n_r, n_m = size(text)
    space = SearchSpace.from_scenario(scenario(n_i, n_r, n_m))
    k = space.n_depots
    lim = [est._limit(space.flight_budget / 2.0)]
    tg = est._Targets(space, np.arange(k, space.n_points), lim[0])
    starts = np.arange(2)
    times: dict[str, list[float]] = {"rounds": [], "bucket": []}
    results: dict[str, list[np.ndarray]] = {}
    la = load()
    for _ in range(runs):
        for name, fn in (("rounds", est._label_search), ("bucket", est._bucket_search)):
            t0 = time.perf_counter()
            out = [fn(space, starts, lim, None, rev, tg, None)[0] for rev in (False, True)]
            times[name].append(time.perf_counter() - t0)
            results[name] = out
    same = all(
        np.array_equal(a, b) for a, b in zip(results["rounds"], results["bucket"], strict=True)
    )
    r, b = statistics.median(times["rounds"]), statistics.median(times["bucket"])
    return [
        f"### Same process: label searches of 2 depots, forward and reversed ({text})",
        "",
        f"{n_i:,} interchanges, {len(space.routes):,} routes, {n_m:,} packages; "
        f"load average before: {la}; {runs} runs each, interleaved.",
        "",
        "| search | median (s) | runs (s) |",
        "|---|---|---|",
        f"| rounds of rides (former) | {r:.2f} | {_runs(times['rounds'])} |",
        f"| time buckets | {b:.2f} | {_runs(times['bucket'])} |",
        "",
        f"Ratio: × {r / b:.1f}; arrivals identical bit for bit: {same}.",
        "",
    ]


def _bounds_all_pairs(space: SearchSpace) -> None:
    """The former static bounds: two all-pairs Dijkstras, then every target's column."""
    space._cache.clear()
    lb_t, lb_f = space.lb_time_ii, space.lb_flight_ii
    for p in range(space.n_points):
        col = space.fly_pi[p]
        for lb in (lb_t, lb_f):
            np.minimum(col, (lb + col[None, :]).min(axis=1))


def _bounds_per_target(space: SearchSpace) -> None:
    """The static bounds of every target as the searches get them now."""
    space._cache.clear()
    for p in range(space.n_points):
        space.lb_to_point(p)


def _plan(src: Path, cmd: list[str], plan: Path) -> tuple[float, float, dict, str]:
    """One ``uavhitch plan`` with ``src`` on the path: wall, CPU, summary, sha256."""
    env = dict(os.environ, PYTHONPATH=str(src), UAVHITCH_NO_TIME_LIMITS="1")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, json.loads(out.stdout), hashlib.sha256(plan.read_bytes()).hexdigest()


def full_part(text: str, runs: int, baseline: Path | None, n_depots: int) -> list[str]:
    n_i, n_r, n_m = size(text)
    med = statistics.median
    # the fresh processes first: Linux keeps a parent's peak RSS at fork in the child's
    # ru_maxrss, so they must not start from a process that has planned this size
    srcs = {"now": ROOT / "src"}
    if baseline is not None:
        srcs["baseline"] = baseline
    walls: dict[str, list[float]] = {k: [] for k in srcs}
    cpus: dict[str, list[float]] = {k: [] for k in srcs}
    shas: set[str] = set()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        plan = Path(tmp) / "plan.json"
        cmd = [
            sys.executable, "-m", "uavhitch", "plan", "--interchanges", str(n_i),
            "--routes", str(n_r), "--packages", str(n_m), "--depots", str(n_depots),
            "--out", str(plan), "--json",
        ]  # fmt: skip
        for _ in range(runs):
            for name, src in srcs.items():
                la = load()
                wall, cpu, summary, sha = _plan(src, cmd, plan)
                walls[name].append(wall)
                cpus[name].append(cpu)
                shas.add(sha)
                st = summary["compute_s"]
                rows.append(
                    f"| {name} | {wall:.1f} | {cpu:.1f} | {st['estimate']:.1f} "
                    f"| {st['planning']:.1f} | {summary['peak_rss_mb']:.0f} "
                    f"| {summary['makespan_s']:,.0f} | {sha[:16]} | {la} |"
                )
    plan_lines = [
        f"### {text}, {n_depots} depots: the whole `uavhitch plan`, fresh processes",
        "",
        "`UAVHITCH_NO_TIME_LIMITS=1 python -m uavhitch plan --interchanges "
        f"{n_i} --routes {n_r} --packages {n_m} --depots {n_depots} --json`"
        + (f"; baseline: `{baseline}`, interleaved" if baseline is not None else ""),
        "",
        "| code | wall (s) | CPU (s) | estimate (s) | Layer 2 (s) | peak RSS (MB) "
        "| makespan (s) | sha256 | load |",
        "|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        f"Median wall {med(walls['now']):.1f} s, CPU {med(cpus['now']):.1f} s; plan "
        f"sha256 the same in every run: {len(shas) == 1} (`{sorted(shas)[0][:16]}…`).",
        "",
    ]
    sc = scenario(n_i, n_r, n_m, n_depots)
    build, estimate, former, per_target = [], [], [], []
    la = load()
    for _ in range(runs):
        t0 = time.perf_counter()
        space = SearchSpace.from_scenario(sc)
        build.append(time.perf_counter() - t0)
        for fn, out in ((_bounds_all_pairs, former), (_bounds_per_target, per_target)):
            t0 = time.perf_counter()
            fn(space)
            out.append(time.perf_counter() - t0)
        space._cache.clear()
        t0 = time.perf_counter()
        est.passage_times(space)
        estimate.append(time.perf_counter() - t0)
    lines = [
        f"### {text}, {n_depots} depots: in one process",
        "",
        f"{n_i:,} interchanges, {len(space.routes):,} routes ({space.ride_to.size:,} ride "
        f"edges), {n_m:,} packages, {n_depots} depots; load average before: {la}; "
        f"{runs} runs.",
        "",
        "| stage | median (s) | runs (s) |",
        "|---|---|---|",
        f"| `SearchSpace` (ride table) | {med(build):.2f} | {_runs(build)} |",
        f"| static bounds to all {space.n_points:,} points: former two I × I all-pairs "
        f"Dijkstras | {med(former):.2f} | {_runs(former)} |",
        f"| the same, per target (now) | {med(per_target):.2f} | {_runs(per_target)} |",
        f"| Layer 1 estimate (bucketed, bounds included) | {med(estimate):.2f} "
        f"| {_runs(estimate)} |",
        "",
        f"Static bounds, same process: × {med(former) / med(per_target):.0f}.",
        "",
    ]
    lines += plan_lines
    if baseline is not None:
        bw, bc = med(walls["baseline"]), med(cpus["baseline"])
        lines += [
            f"Baseline: median wall {bw:.1f} s, CPU {bc:.1f} s; ratio "
            f"× {bw / med(walls['now']):.2f} (wall), × {bc / med(cpus['now']):.2f} (CPU).",
            "",
        ]
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--ratio", default="600x400x200")
    ap.add_argument("--full", default="1226x1000x500")
    ap.add_argument("--baseline", type=Path, default=None)
    ap.add_argument("--depots", type=int, default=5)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/transit.md")
    args = ap.parse_args()
    lines = [
        "## Dense transit (issue 12, item 5)",
        "",
        f"Machine: {cpu_model()}, {nproc()} cores (shared). Command: "
        f"`python benchmarks/bench_transit.py --runs {args.runs} --ratio '{args.ratio}' "
        f"--full {args.full} --depots {args.depots}"
        + (f" --baseline {args.baseline}" if args.baseline is not None else "")
        + "`.",
        "",
    ]
    parts = [lambda: full_part(args.full, args.runs, args.baseline, args.depots)]
    if args.ratio:
        parts.insert(0, lambda: ratio_part(args.ratio, args.runs))
    for part in parts:
        lines += part()
        print("\n".join(lines), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
