"""City-day scale: the whole ``uavhitch plan`` from 1,000 to 100,000 packages.

Usage::

    python benchmarks/bench_scale.py [--city coquimbo] [--runs 3] [--sizes 1000,10000,100000]
        [--big-runs 1] [--out benchmarks/results/scale.md]

Each size M runs ``uavhitch plan --city C --packages M --uavs M/10 --depots K --json``
(K = 10, 30, 50 for 1k, 10k, 100k; the issue's grid) in a fresh process, ``--runs``
times (``--big-runs`` for M >= 100,000), and reports the median wall time, the stage
times the CLI reports, the process's peak RSS (``peak_rss_mb``), the makespan against
Layer 1's lower bound, rides and holds. Then, in one process, the former Layer 1
estimate (per-depot searches over every point; ``tests/planning/_estimate_reference``)
against the vectorised one on the same space: a ratio that the machine's load does not
distort much. Writes a Markdown table and a log-log plot (``scale.png``) next to it.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import cpu_model, nproc

ROOT = Path(__file__).resolve().parents[1]
DEPOTS = {1000: 10, 10000: 30, 100000: 50}


def run_plan(city: str, m: int, k: int, out_dir: Path, extra: list[str]) -> dict:
    out = out_dir / f"plan-{m}.json"
    cmd = [
        sys.executable,
        "-m",
        "uavhitch",
        "plan",
        "--city",
        city,
        "--packages",
        str(m),
        "--uavs",
        str(max(1, m // 10)),
        "--depots",
        str(k),
        "--json",
        "--out",
        str(out),
        *extra,
    ]
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{proc.stderr[-2000:]}")
    summary = json.loads(proc.stdout)
    summary["wall_s"] = wall
    return summary


def estimate_ratio(city: str, m: int, k: int) -> tuple[float, float]:
    """Seconds of the former and the vectorised estimate on one space (same process)."""
    sys.path.insert(0, str(ROOT / "tests" / "planning"))
    from _estimate_reference import reference_passage_times

    import uavhitch as uh
    from uavhitch.planning import SearchSpace, passage_times

    net = uh.build_network(city, n_interchanges=60, n_routes=60, seed=0)
    space = SearchSpace.from_scenario(
        uh.make_scenario(net, n_depots=k, n_packages=m, n_uavs=m // 10, seed=0)
    )
    t = time.perf_counter()
    new = passage_times(space)
    t_new = time.perf_counter() - t
    t = time.perf_counter()
    old = reference_passage_times(space)
    t_old = time.perf_counter() - t
    dense = new.dense()
    fin = [bool(x) for x in (dense == old).ravel()]
    if not all(fin):
        raise SystemExit("the vectorised estimate differs from the former one")
    return t_old, t_new


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--city", default="coquimbo")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--big-runs", type=int, default=1)
    parser.add_argument("--sizes", default="1000,10000,100000")
    parser.add_argument("--ratio-size", type=int, default=2000)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "scale.md")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    tmp = Path(tempfile.mkdtemp(prefix="uavhitch-scale-"))
    os.environ.setdefault("PYTHONPATH", str(ROOT / "src"))
    rows = []
    for m in sizes:
        k = DEPOTS.get(m, 30)
        runs = args.big_runs if m >= 100_000 else args.runs
        res = [run_plan(args.city, m, k, tmp, []) for _ in range(runs)]
        walls = [r["wall_s"] for r in res]
        med = res[walls.index(sorted(walls)[len(walls) // 2])]
        rows.append((m, k, runs, statistics.median(walls), walls, med))
        print(f"M={m:,} K={k}: median {statistics.median(walls):.1f} s over {walls}", flush=True)
    t_old, t_new = estimate_ratio(args.city, args.ratio_size, 10)
    lines = [
        "# City-day scale (`python benchmarks/bench_scale.py`)",
        "",
        f"Machine: {cpu_model()}, {nproc()} cores, Python {sys.version.split()[0]}; shared "
        "with other jobs while measuring (wall times are noisy: medians; the estimate "
        "comparison is a same-process ratio).",
        "",
        f"City `{args.city}` (60 interchanges + 60 generated routes + the real bus line), "
        "N = M/10 UAVs, 15 m/s, T̄ = 600 s per battery (per leg), capacity 1, planner "
        "`cabps`, allocation `mct`; the whole `uavhitch plan` in a fresh process "
        "(scenario, Stage I, estimate, allocation, planning, verification, JSON).",
        "",
        "| M | K | N | runs | wall median (s) | runs (s) | estimate | allocation | planning "
        "| peak RSS (MB) | makespan (s) | / Layer 1 bound | rides | holds (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for m, k, runs, wall, walls, r in rows:
        c = r["compute_s"]
        lb = r["allocation_lower_bound_s"]
        lines.append(
            f"| {m:,} | {k} | {m // 10:,} | {runs} | {wall:.1f} | "
            + ", ".join(f"{w:.1f}" for w in walls)
            + f" | {c.get('estimate', math.nan):.1f} | {c.get('allocation', math.nan):.1f} | "
            f"{c.get('planning', math.nan):.1f} | {r['peak_rss_mb']:,.0f} | "
            f"{r['makespan_s']:,.0f} | {r['makespan_s'] / lb:.3f} | {r['rides']:,} | "
            f"{r['hold_time_s']:,.0f} |"
        )
    if len(rows) >= 2:
        lines += ["", "Growth per ×10 in M (the issue's bound: M log M gives ≤ 13):", ""]
        for (m0, *_, w0, _w, _r), (m1, *_, w1, _w1, _r1) in itertools.pairwise(rows):
            lines.append(f"- {m0:,} → {m1:,}: × {w1 / w0:.1f} wall")
    lines += [
        "",
        f"Layer 1 estimate at M = {args.ratio_size:,}, K = 10, same process: former "
        f"implementation {t_old:.2f} s, vectorised {t_new:.2f} s (× {t_old / t_new:.1f}), "
        "identical numbers.",
        "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines), encoding="utf-8")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        ms = [r[0] for r in rows]
        ws = [r[3] for r in rows]
        fig, ax = plt.subplots(figsize=(5, 3.5))
        ax.loglog(ms, ws, "o-", label="uavhitch plan (median wall)")
        ref = [ws[0] * (m / ms[0]) * math.log(m) / math.log(ms[0]) for m in ms]
        ax.loglog(ms, ref, "--", label="M log M from the first point")
        ax.set_xlabel("packages M (N = M/10)")
        ax.set_ylabel("seconds")
        ax.legend()
        ax.grid(True, which="both", alpha=0.3)
        fig.tight_layout()
        fig.savefig(args.out.with_suffix(".png"), dpi=120)
    except ImportError:  # pragma: no cover
        pass
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
