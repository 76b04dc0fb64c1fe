"""City-day scale: the whole ``uavhitch plan`` from 1,000 to 100,000 packages.

Usage::

    python benchmarks/bench_scale.py [--city coquimbo-full] [--runs 3]
        [--sizes 1000,10000,100000] [--compare 500x20,1000x30,5000x30]
        [--out benchmarks/results/scale.md]

Each size M runs ``uavhitch plan --city C --packages M --uavs M/10 --depots K --json``
(K = 10, 30, 50 for 1k, 10k, 100k: the issue's grid) in a fresh process, ``--runs``
times, and reports the median wall time, the stage times the CLI reports, the peak
RSS (``peak_rss_mb``), the makespan against Layer 1's lower bound and against the larger
of it and the congestion lower bound (one more run per size with ``--congestion-bound``,
not timed; ``--no-bound`` skips it), rides and holds.
The growth per ×10 in M (the issue's target: no faster than M log M, a ratio ≤ 13)
comes from the medians, and a log-log plot (``scale.png``) is written next to the
table.

The machine is shared, so every run is preceded by a fixed CPU-bound probe timed in
this process (:func:`probe`, about 0.3 s on an idle core): ``wall / probe`` is a
ratio against a baseline measured under the same load, and the load average before
each run is reported. The ``--compare`` sizes (M × K, N = M/10) run the same way for
the side-by-side table with the paper's Table 1 allocation times and Stanford's
published MergeSplitTours times; finally the former Layer 1 estimate
(``tests/planning/_estimate_reference``) and the current one run on one space in this
process (a same-process ratio, identical numbers checked).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import cpu_model, nproc

ROOT = Path(__file__).resolve().parents[1]
DEPOTS = {1000: 10, 10000: 30, 100000: 50}

#: The paper's Table 1 (allocation only, 846-node network, seconds) at K = 20 and
#: K = 10 for the M it has (10-600); Stanford's MergeSplitTours (Choudhury et al.)
#: published times as the issue quotes them (M × K, seconds). Neither was re-run here.
PAPER_TABLE1 = {(400, 20): 5.024, (600, 20): 5.989, (600, 10): 11.585, (200, 20): 3.790}
MERGE_SPLIT_TOURS = {(500, 20): 25.0, (1000, 30): 322.0, (5000, 30): 5275.0}


def probe() -> float:
    """Seconds of a fixed CPU-bound workload (numpy sort + a Python loop)."""
    import numpy as np

    rng = np.random.default_rng(0)
    x = rng.random(400_000)
    start = time.perf_counter()
    for _ in range(3):
        np.sort(x)
    acc = 0.0
    for i in range(300_000):
        acc += i * 0.5
    return time.perf_counter() - start


def run_plan(city: str, m: int, k: int, out_dir: Path, extra: tuple[str, ...] = ()) -> dict:
    """One ``uavhitch plan`` in a fresh process; its ``--json`` summary plus wall time."""
    out = out_dir / f"plan-{m}-{k}.json"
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
    load = os.getloadavg()[0]
    base = probe()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{proc.stderr[-2000:]}")
    summary = json.loads(proc.stdout)
    summary.update(wall_s=wall, cpu_s=cpu, probe_s=base, load=load, command=" ".join(cmd[1:]))
    out.unlink(missing_ok=True)
    return summary


def measure(city: str, m: int, k: int, runs: int, tmp: Path, bound: bool = True) -> dict:
    res = [run_plan(city, m, k, tmp) for _ in range(runs)]
    # one more run, not timed, for the congestion lower bound (uavhitch.congestion)
    cb = run_plan(city, m, k, tmp, ("--congestion-bound",)) if bound else None
    walls = [r["wall_s"] for r in res]
    med = sorted(range(runs), key=lambda i: walls[i])[runs // 2]
    row = {
        "m": m,
        "k": k,
        "n": max(1, m // 10),
        "walls": walls,
        "wall": statistics.median(walls),
        "ratio": statistics.median(r["wall_s"] / r["probe_s"] for r in res),
        "cpu": statistics.median(r["cpu_s"] for r in res),
        "probe": statistics.median(r["probe_s"] for r in res),
        "loads": [r["load"] for r in res],
        "stages": {
            s: statistics.median(r["compute_s"].get(s, math.nan) for r in res)
            for s in ("scenario", "estimate", "allocation", "planning", "solve", "total")
        },
        "rss": max(r["peak_rss_mb"] for r in res),
        "median_run": res[med],
        "congestion_bound": None if cb is None else cb["congestion_lower_bound_s"],
    }
    print(
        f"M={m:,} K={k}: median {row['wall']:.1f} s over "
        + ", ".join(f"{w:.1f}" for w in walls)
        + f" (load {', '.join(f'{x:.1f}' for x in row['loads'])})",
        flush=True,
    )
    return row


def estimate_ratio(city: str, m: int, k: int) -> tuple[float, float]:
    """Seconds of the former and the current estimate on one space (same process)."""
    sys.path.insert(0, str(ROOT / "tests" / "planning"))
    sys.path.insert(0, str(ROOT / "src"))
    import numpy as np
    from _estimate_reference import reference_passage_times

    import uavhitch as uh
    from uavhitch.planning import SearchSpace, passage_times

    net = uh.build_network(city, seed=0)
    space = SearchSpace.from_scenario(
        uh.make_scenario(net, n_depots=k, n_packages=m, n_uavs=max(1, m // 10), seed=0)
    )
    t = time.perf_counter()
    new = passage_times(space)
    t_new = time.perf_counter() - t
    t = time.perf_counter()
    old = reference_passage_times(space)
    t_old = time.perf_counter() - t
    if not np.array_equal(new.dense(), old):
        raise SystemExit("the current estimate differs from the former one")
    return t_old, t_new


def _row(r: dict) -> str:
    s, mr = r["stages"], r["median_run"]
    lb = mr["allocation_lower_bound_s"]
    cb = r.get("congestion_bound")
    both = f"{mr['makespan_s'] / max(lb, cb):.2f}" if cb else "—"
    return (
        f"| {r['m']:,} | {r['k']} | {r['n']:,} | {r['wall']:.1f} | "
        + ", ".join(f"{w:.1f}" for w in r["walls"])
        + f" | {r['cpu']:.1f} | {r['ratio']:.0f} | {s['scenario']:.1f} | {s['estimate']:.1f} | "
        f"{s['allocation']:.1f} | {s['planning']:.1f} | "
        f"{s['total'] - s['scenario'] - s['solve']:.1f} | {r['rss']:,.0f} | "
        f"{mr['delivered']:,} | {mr['makespan_s']:,.0f} | {mr['makespan_s'] / lb:.2f} | "
        f"{both} | {mr['rides']:,} | " + ", ".join(f"{x:.1f}" for x in r["loads"]) + " |"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--city", default="coquimbo-full")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--sizes", default="1000,10000,100000")
    parser.add_argument("--compare", default="500x20,1000x30,5000x30")
    parser.add_argument("--ratio-size", type=int, default=2000)
    parser.add_argument(
        "--no-bound", action="store_true", help="skip the congestion bound's extra run per size"
    )
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "scale.md")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",") if s]
    compare = [tuple(int(x) for x in c.split("x")) for c in args.compare.split(",") if c]
    tmp = Path(tempfile.mkdtemp(prefix="uavhitch-scale-"))
    os.environ["PYTHONPATH"] = str(ROOT / "src")
    t_old, t_new = estimate_ratio(args.city, args.ratio_size, 10)
    partial = args.out.with_suffix(".partial.json")
    partial.parent.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    side: list[dict] = []
    for m in sizes:
        rows.append(measure(args.city, m, DEPOTS.get(m, 30), args.runs, tmp, not args.no_bound))
        partial.write_text(json.dumps({"rows": rows}, indent=1), encoding="utf-8")
    for m, k in compare:
        side.append(measure(args.city, m, k, args.runs, tmp, False))
        partial.write_text(json.dumps({"rows": rows, "compare": side}, indent=1), "utf-8")
    partial.unlink(missing_ok=True)
    head = (
        "| M | K | N | wall median (s) | runs (s) | CPU median (s) | wall / probe | scenario | "
        "estimate | "
        "allocation | planning | verify + write | peak RSS (MB) | delivered | makespan (s) "
        "| / Layer 1 bound | / max(Layer 1, congestion bound) | rides | load before runs |"
    )
    rule = "|" + "---|" * 19
    lines = [
        "# City-day scale (`python benchmarks/bench_scale.py`)",
        "",
        f"Machine: {cpu_model()}, {nproc()} cores, Python {sys.version.split()[0]}; shared "
        "with other jobs while measuring (the load average before each run is given; "
        "CPU is the user + system time of the plan process, which the load inflates far "
        "less than the wall time; "
        "`wall / probe` divides each run's wall time by a fixed CPU-bound probe timed "
        "just before it in the same process, a ratio that the load distorts less).",
        "",
        f"City `{args.city}`, N = M/10 UAVs, 15 m/s, T̄ = 600 s per battery (per leg), "
        "capacity 1, planner `cabps`, allocation `mct`; the whole `uavhitch plan ... --json` "
        "in a fresh process (imports, scenario, Stage I, estimate, allocation, planning, "
        f"verification, JSON). Stage columns: medians (s) of {args.runs} runs.",
        "",
        head,
        rule,
        *[_row(r) for r in rows],
    ]
    if len(rows) >= 2:
        lines += ["", "Growth per ×10 in M (M log M gives ≤ 13):", ""]
        lines += [
            "| from → to | wall | CPU | wall / probe | estimate | allocation | planning |",
            "|---|---|---|---|---|---|---|",
        ]
        for a, b in itertools.pairwise(rows):
            sa, sb = a["stages"], b["stages"]
            lines.append(
                f"| {a['m']:,} → {b['m']:,} | × {b['wall'] / a['wall']:.1f} | "
                f"× {b['cpu'] / a['cpu']:.1f} | "
                f"× {b['ratio'] / a['ratio']:.1f} | × {sb['estimate'] / sa['estimate']:.1f} | "
                f"× {sb['allocation'] / sa['allocation']:.1f} | "
                f"× {sb['planning'] / sa['planning']:.1f} |"
            )
    lines += [
        "",
        "Side by side (seconds; M × K, N = M/10 for uavhitch). The paper's Table 1 is "
        "Layer 1 allocation only on an 846-node network (largest M there: 600); "
        "MergeSplitTours is Stanford's published time (not re-run here, other machine).",
        "",
        "| M × K | paper Table 1 (allocation) | MergeSplitTours | uavhitch allocation "
        "| uavhitch whole plan (median wall) | (median CPU) |",
        "|---|---|---|---|---|---|",
    ]
    for r in side + [r for r in rows if r["m"] >= 100_000]:
        key = (r["m"], r["k"])
        paper = PAPER_TABLE1.get(key)
        if paper is None and r["m"] <= 600:
            paper = PAPER_TABLE1.get((600, r["k"]))
        p_txt = f"{paper:g}" if paper is not None else "— (M ≤ 600 only)"
        if key == (500, 20):
            p_txt = "5.0 at 400 × 20, 6.0 at 600 × 20"
        mst = MERGE_SPLIT_TOURS.get(key)
        lines.append(
            f"| {r['m']:,} × {r['k']} | {p_txt} | {f'{mst:,.0f}' if mst else '—'} | "
            f"{r['stages']['allocation']:.2f} | {r['wall']:.1f} | {r['cpu']:.1f} |"
        )
    lines += [
        "",
        f"Layer 1 estimate at M = {args.ratio_size:,}, K = 10 on `{args.city}`, same "
        f"process: former implementation {t_old:.2f} s, current {t_new:.2f} s "
        f"(× {t_old / t_new:.1f}), identical numbers.",
        "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines), encoding="utf-8")
    (args.out.with_suffix(".json")).write_text(
        json.dumps({"rows": rows, "compare": side, "estimate_ratio": [t_old, t_new]}, indent=1),
        encoding="utf-8",
    )
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        ms = [r["m"] for r in rows]
        ws = [r["wall"] for r in rows]
        fig, ax = plt.subplots(figsize=(5.5, 3.8))
        ax.loglog(ms, ws, "o-", label="uavhitch plan (median wall)")
        for stage, style in (("estimate", "s--"), ("allocation", "^--"), ("planning", "v--")):
            ax.loglog(ms, [r["stages"][stage] for r in rows], style, label=stage, alpha=0.7)
        ref = [ws[0] * (m / ms[0]) * math.log(m) / math.log(ms[0]) for m in ms]
        ax.loglog(ms, ref, ":", color="k", label="M log M from the first point")
        ax.set_xlabel("packages M (N = M/10)")
        ax.set_ylabel("seconds")
        ax.set_title(f"{args.city}: whole plan and stages")
        ax.legend(fontsize=7)
        ax.grid(True, which="both", alpha=0.3)
        fig.tight_layout()
        fig.savefig(args.out.with_suffix(".png"), dpi=120)
    except ImportError:  # pragma: no cover
        pass
    print(f"wrote {args.out}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
