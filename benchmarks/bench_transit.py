"""Dense transit (issue 12, item 5): Layer 1's estimate and the whole plan with many
interchanges and routes.

Usage::

    python benchmarks/bench_transit.py [--runs 3] [--ratio 600x400x200]
        [--full 1226x1000x500] [--out benchmarks/results/transit.md]

Sizes are ``interchanges x routes x packages`` on the bundled city (seed 0, 5 depots,
10 UAVs, the CLI's defaults otherwise).

1. Same process, one space of the ``--ratio`` size: the label searches of the former
   estimate (rounds of rides, ``planning.estimate._label_search``) against the
   bucketed ones (``_bucket_search``), for two depots, forward and reversed, medians
   of ``--runs``; the arrivals are checked equal bit for bit.
2. The ``--full`` size: the search space's construction and the whole estimate
   (bucketed) in this process, medians of ``--runs``; then the whole ``uavhitch plan``
   in fresh processes, ``--runs`` times: wall time, the stage times the CLI reports,
   peak RSS, and the plan's sha256 (the same every run). The former estimate is not
   run at this size: it did not finish in 15 minutes here.

The machine is shared: each timing is preceded by the load average, and the ratio of
part 1 is the number to compare across machines.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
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


def scenario(n_i: int, n_r: int, n_m: int):  # a Scenario
    net = build_network("coquimbo", n_interchanges=n_i, n_routes=n_r, seed=0)
    return make_scenario(net, n_depots=5, n_packages=n_m, n_uavs=10, seed=0)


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


def full_part(text: str, runs: int) -> list[str]:
    n_i, n_r, n_m = size(text)
    sc = scenario(n_i, n_r, n_m)
    build, estimate = [], []
    la = load()
    for _ in range(runs):
        t0 = time.perf_counter()
        space = SearchSpace.from_scenario(sc)
        build.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        est.passage_times(space)
        estimate.append(time.perf_counter() - t0)
    lines = [
        f"### {text}: in one process",
        "",
        f"{n_i:,} interchanges, {len(space.routes):,} routes ({space.ride_to.size:,} ride "
        f"edges), {n_m:,} packages, 5 depots; load average before: {la}; {runs} runs.",
        "",
        "| stage | median (s) | runs (s) |",
        "|---|---|---|",
        f"| `SearchSpace` (ride table, I × I static bounds) | {statistics.median(build):.2f} "
        f"| {', '.join(f'{x:.2f}' for x in build)} |",
        f"| Layer 1 estimate (bucketed) | {statistics.median(estimate):.2f} "
        f"| {', '.join(f'{x:.2f}' for x in estimate)} |",
        "",
    ]
    walls, shas, rows = [], set(), []
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), UAVHITCH_NO_TIME_LIMITS="1")
    with tempfile.TemporaryDirectory() as tmp:
        plan = Path(tmp) / "plan.json"
        cmd = [
            sys.executable, "-m", "uavhitch", "plan", "--interchanges", str(n_i),
            "--routes", str(n_r), "--packages", str(n_m), "--out", str(plan), "--json",
        ]  # fmt: skip
        for _ in range(runs):
            la = load()
            t0 = time.perf_counter()
            out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
            walls.append(time.perf_counter() - t0)
            summary = json.loads(out.stdout)
            shas.add(hashlib.sha256(plan.read_bytes()).hexdigest())
            st = summary["compute_s"]
            rows.append(
                f"| {walls[-1]:.1f} | {st['estimate']:.1f} | {st['planning']:.1f} "
                f"| {summary['peak_rss_mb']:.0f} | {summary['makespan_s']:,.0f} | {la} |"
            )
    lines += [
        f"### {text}: the whole `uavhitch plan`, fresh processes",
        "",
        "`UAVHITCH_NO_TIME_LIMITS=1 python -m uavhitch plan --interchanges "
        f"{n_i} --routes {n_r} --packages {n_m} --json`",
        "",
        "| wall (s) | estimate (s) | Layer 2 (s) | peak RSS (MB) | makespan (s) | load |",
        "|---|---|---|---|---|---|",
        *rows,
        "",
        f"Median wall {statistics.median(walls):.1f} s; plan sha256 the same in every run: "
        f"{len(shas) == 1} (`{sorted(shas)[0][:16]}…`).",
        "",
    ]
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--ratio", default="600x400x200")
    ap.add_argument("--full", default="1226x1000x500")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/transit.md")
    args = ap.parse_args()
    lines = [
        "## Dense transit (issue 12, item 5)",
        "",
        f"Machine: {cpu_model()}, {nproc()} cores (shared). Command: "
        f"`python benchmarks/bench_transit.py --runs {args.runs} --ratio {args.ratio} "
        f"--full {args.full}`.",
        "",
    ]
    for part in (
        lambda: ratio_part(args.ratio, args.runs),
        lambda: full_part(args.full, args.runs),
    ):
        lines += part()
        print("\n".join(lines), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
