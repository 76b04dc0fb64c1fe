"""Benchmark: building the multimodal network of the bundled cities.

Measures (medians of several runs, one process, 2-core machine):

1. the default network (Coquimbo main roads, 60 interchanges, 60 routes + bus):
   road graph from the cache, from the bundled file (no cache), and from scratch
   (AequilibraE's coquimbo.zip: SQLite + SpatiaLite decoding + simplification);
2. the full car network (15k nodes): from scratch and from the cache;
3. vehicle-only road times from 50 sources: scipy csgraph vs networkx Dijkstra.

Usage::

    python benchmarks/bench_network.py [--runs 7] [--out benchmarks/results/network.md]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import networkx as nx
import numpy as np

from _machine import cpu_model
from uavhitch.network import build_multimodal_network, load_city
from uavhitch.network._coquimbo import find_coquimbo_zip, read_coquimbo
from uavhitch.network.cities import City, build_coquimbo_graph
from uavhitch.network.gtfs import read_gtfs_patterns


def median_time(fn: Callable[[], object], runs: int) -> tuple[float, list[float]]:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), times


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument(
        "--out", type=Path, default=Path(__file__).parent / "results" / "network.md"
    )
    args = parser.parse_args()
    runs = args.runs
    os.environ["UAVHITCH_CACHE"] = tempfile.mkdtemp(prefix="uavhitch-bench-")
    rows: list[tuple[str, float, str]] = []

    def multimodal(city: City) -> object:
        return build_multimodal_network(city, n_interchanges=60, n_routes=60, seed=0)

    def from_scratch_main() -> object:
        raw = read_coquimbo(find_coquimbo_zip())
        city = City(
            name="coquimbo",
            road=build_coquimbo_graph(raw, main_roads=True),
            bus_patterns=read_gtfs_patterns(raw.gtfs_zip),
            source="bench",
        )
        return multimodal(city)

    load_city("coquimbo")  # fill the cache
    t_cache, _ = median_time(lambda: multimodal(load_city("coquimbo")), runs)
    t_city_cache, _ = median_time(lambda: load_city("coquimbo"), runs)
    t_bundled, _ = median_time(lambda: multimodal(load_city("coquimbo", use_cache=False)), runs)
    t_scratch, _ = median_time(from_scratch_main, runs)
    city = load_city("coquimbo")
    t_multi, _ = median_time(lambda: multimodal(city), runs)
    rows += [
        ("default network, road graph from cache (load_city + build)", t_cache, "1.00x"),
        ("  of which load_city from cache", t_city_cache, ""),
        ("  of which build_multimodal_network (60 interchanges, 60 routes, bus)", t_multi, ""),
        (
            "default network, road graph from bundled file (no cache)",
            t_bundled,
            f"{t_bundled / t_cache:.2f}x",
        ),
        ("default network from scratch (coquimbo.zip)", t_scratch, f"{t_scratch / t_cache:.2f}x"),
    ]

    full_runs = max(3, runs // 2)

    def full_scratch() -> object:
        return load_city("coquimbo-full", use_cache=False)

    t_full_scratch, _ = median_time(full_scratch, full_runs)
    load_city("coquimbo-full")
    t_full_cache, _ = median_time(lambda: load_city("coquimbo-full"), full_runs)
    full = load_city("coquimbo-full")
    t_full_multi, _ = median_time(lambda: multimodal(full), full_runs)
    rows += [
        ("full car network (15k nodes) from cache", t_full_cache, "1.00x"),
        (
            "full car network from scratch (coquimbo.zip)",
            t_full_scratch,
            f"{t_full_scratch / t_full_cache:.2f}x",
        ),
        ("multimodal network on the full car network", t_full_multi, ""),
    ]

    net = multimodal(full)
    rng = np.random.default_rng(0)
    nodes = list(net.node_order)
    sources = [nodes[i] for i in rng.choice(len(nodes), 50, replace=False)]
    t_scipy, _ = median_time(lambda: net.road_times(sources, sources), runs)

    def networkx_times() -> object:
        return [
            nx.single_source_dijkstra_path_length(net.road, s, weight="travel_time")
            for s in sources
        ]

    t_nx, _ = median_time(networkx_times, max(3, runs // 2))
    rows += [
        ("road_times 50 x 50 on the full network (scipy csgraph)", t_scipy, "1.00x"),
        ("same with networkx single_source_dijkstra", t_nx, f"{t_nx / t_scipy:.1f}x"),
    ]

    lines = [
        "# Network benchmark",
        "",
        f"Command: `python benchmarks/bench_network.py --runs {runs}`  ",
        f"Machine: {os.cpu_count()} cores (`nproc`), {cpu_model()}, "
        f"Python {platform.python_version()}  ",
        f"Medians of {runs} runs ({full_runs} for the full network); ratios against the first row "
        "of each block, same process. Other engineers' jobs shared the 2 cores.",
        "",
        "| what | median (s) | ratio |",
        "|---|---:|---:|",
    ]
    lines += [f"| {name} | {t:.4f} | {ratio} |" for name, t, ratio in rows]
    lines.append("")
    text = "\n".join(lines)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
