"""Benchmark: reading a large GTFS feed and building a network on it.

No HSL-sized feed (10+ MB of stop_times) ships with the project, so one is built
honestly from a real one: Coquimbo's bus feed (tests/data/gtfs/coquimbo.zip, 1,007
trips, 2 MB of stop_times) replicated ``--copies`` times — every copy a new route
with new trip ids, its times shifted by ``23 s × copy`` — which keeps the real
stops, patterns, calendar and time profiles and multiplies the rows. Measured
(medians of ``--runs``, one process, the 2-core machine), against the original feed
read in the same process:

1. ``read_gtfs`` with the defaults (busiest weekday, 07:00-10:00, bus);
2. ``read_gtfs`` of every trip (``date="any"``, ``window="any"``);
3. ``build_network`` on the unprojected Coquimbo GraphML with ``--gtfs`` (road graph,
   clipping, snapping, 60 interchanges, 60 routes, timetable waits).

Usage::

    python benchmarks/bench_gtfs.py [--copies 12] [--runs 3] [--out benchmarks/results/gtfs.md]
"""

from __future__ import annotations

import argparse
import csv
import io
import os
import platform
import statistics
import tempfile
import time
import zipfile
from collections.abc import Callable
from pathlib import Path

from _machine import cpu_model, nproc
from uavhitch.network.gtfs import read_gtfs
from uavhitch.scenario import build_network

ROOT = Path(__file__).resolve().parents[1]
FEED = ROOT / "tests" / "data" / "gtfs" / "coquimbo.zip"
GRAPH = ROOT / "tests" / "data" / "graphml" / "coquimbo_lonlat.graphml"


def _rows(text: str) -> tuple[list[str], list[list[str]]]:
    reader = csv.reader(io.StringIO(text))
    header = next(reader)
    return header, list(reader)


def _csv(header: list[str], rows: list[list[str]]) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return out.getvalue()


def _shift(value: str, seconds: int) -> str:
    if not value:
        return value
    h, m, s = (int(p) for p in value.split(":"))
    total = h * 3600 + m * 60 + s + seconds
    return f"{total // 3600:02d}:{total % 3600 // 60:02d}:{total % 60:02d}"


def build_large_feed(copies: int, path: Path) -> dict[str, int]:
    """Write the replicated feed to ``path``; return its sizes."""
    with zipfile.ZipFile(FEED) as source:
        tables = {n: source.read(n).decode("utf-8-sig") for n in source.namelist()}
    rh, routes = _rows(tables["routes.txt"])
    th, trips = _rows(tables["trips.txt"])
    sh, times = _rows(tables["stop_times.txt"])
    r_id, r_short = rh.index("route_id"), rh.index("route_short_name")
    t_route, t_trip = th.index("route_id"), th.index("trip_id")
    s_trip, s_arr, s_dep = sh.index("trip_id"), sh.index("arrival_time"), sh.index("departure_time")
    new_routes, new_trips, new_times = [], [], []
    for k in range(copies):
        for row in routes:
            row = list(row)
            row[r_id] = f"{row[r_id]}x{k}"
            row[r_short] = f"{row[r_short]}x{k}"
            new_routes.append(row)
        for row in trips:
            row = list(row)
            row[t_route] = f"{row[t_route]}x{k}"
            row[t_trip] = f"{row[t_trip]}x{k}"
            new_trips.append(row)
        for row in times:
            row = list(row)
            row[s_trip] = f"{row[s_trip]}x{k}"
            row[s_arr] = _shift(row[s_arr], 23 * k)
            row[s_dep] = _shift(row[s_dep], 23 * k)
            new_times.append(row)
    tables["routes.txt"] = _csv(rh, new_routes)
    tables["trips.txt"] = _csv(th, new_trips)
    tables["stop_times.txt"] = _csv(sh, new_times)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as out:
        for name, text in tables.items():
            out.writestr(name, text)
    return {
        "routes": len(new_routes),
        "trips": len(new_trips),
        "stop_times_rows": len(new_times),
        "stop_times_mb": round(len(tables["stop_times.txt"].encode()) / 2**20, 1),
        "zip_mb": round(path.stat().st_size / 2**20, 1),
    }


def median_time(fn: Callable[[], object], runs: int) -> float:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--copies", type=int, default=12)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "gtfs.md")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="uavhitch-bench-gtfs-"))
    large = work / "large.zip"
    sizes = build_large_feed(args.copies, large)
    cases: list[tuple[str, Callable[[], object]]] = []
    for label, feed in (("original", FEED), (f"x{args.copies}", large)):
        cases += [
            (f"{label}: read_gtfs, busiest weekday 07:00-10:00", lambda f=feed: read_gtfs(f)),
            (
                f"{label}: read_gtfs, every trip (date and window 'any')",
                lambda f=feed: read_gtfs(f, date="any", window="any"),
            ),
            (
                f"{label}: build_network --graphml (lon/lat) --gtfs, 60+60",
                lambda f=feed: build_network(graphml=GRAPH, gtfs=f, use_cache=False),
            ),
        ]
    load_before = os.getloadavg()[0]
    results = [(name, median_time(fn, args.runs)) for name, fn in cases]
    load_after = os.getloadavg()[0]
    kept = read_gtfs(large).report
    lines = [
        "# GTFS reading (benchmarks/bench_gtfs.py)",
        "",
        f"Machine: {cpu_model()}, {nproc()} cores, Python {platform.python_version()}; "
        f"medians of {args.runs} runs; load average {load_before:.1f} before, "
        f"{load_after:.1f} after (the machine is shared).",
        "",
        f"Large feed: Coquimbo's real feed replicated {args.copies} times (new routes and "
        f"trip ids, times shifted 23 s per copy): {sizes['routes']} routes, "
        f"{sizes['trips']:,} trips, {sizes['stop_times_rows']:,} stop_times rows "
        f"({sizes['stop_times_mb']} MB; zip {sizes['zip_mb']} MB). Default day and window "
        f"keep: {kept.summary()}.",
        "",
        "| case | median (s) |",
        "|---|---|",
        *(f"| {name} | {t:.2f} |" for name, t in results),
        "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines), encoding="utf-8")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
