"""A/B benchmark of the multimodal search: another checkout's against this one.

Run on purpose (not a test)::

    python benchmarks/bench_search_ab.py --old OTHER/src/uavhitch/planning/search.py

Records every ``multimodal_search`` and ``earliest_arrivals`` call of real runs (the
Layer 1 passage-time estimate and a CABPS plan of N = 30, K = 5, M = 100 on the
bundled Coquimbo city in ``per_leg`` and ``round_trip`` mode, and on the synthetic
I = 200 city of ``bench_planning.py``), then replays the same calls on both
implementations in one process, alternating call by call, and reports the CPU time
(``time.process_time``: steadier than wall clock on a shared machine) of each, their
ratio per repetition, and whether every result is identical (``repr``). The old file
must be a ``search.py`` whose imports resolve in this checkout's package (same
``space`` and ``reservations`` modules). Writes ``benchmarks/results/search_ab.md``.
"""

from __future__ import annotations

import argparse
import copy
import importlib.util
import platform
import statistics
import sys
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

import uavhitch.planning._subtask as subtask_module
import uavhitch.planning.estimate as estimate_module
import uavhitch.planning.search as new_search
from _machine import cpu_model
from _machine import nproc as n_cores
from bench_planning import synthetic_space, tours_for
from uavhitch.planning import SearchSpace, plan_tours
from uavhitch.scenario import UavParams, build_network, make_scenario

OUT = Path(__file__).resolve().parent / "results" / "search_ab.md"

Call = tuple[str, SearchSpace, int, Any, float, float, Any, dict[str, Any]]


def load_old(path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location("uavhitch_search_old", path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def record(spaces: dict[str, SearchSpace]) -> dict[str, list[Call]]:
    """Every search call of a Layer 1 estimate + CABPS plan on each space."""
    calls: list[Call] = []

    def multimodal(space, start, stages, t0, budget, table=None, **kw):
        calls.append(("ms", space, start, stages, t0, budget, copy.deepcopy(table), kw))
        return new_search.multimodal_search(space, start, stages, t0, budget, table, **kw)

    def arrivals(space, start, targets, t0, budget, **kw):
        calls.append(("ea", space, start, targets, t0, budget, None, kw))
        return new_search.earliest_arrivals(space, start, targets, t0, budget, **kw)

    subtask_module.multimodal_search = multimodal  # type: ignore[assignment]
    estimate_module.earliest_arrivals = arrivals  # type: ignore[assignment]
    groups: dict[str, list[Call]] = {}
    try:
        for name, space in spaces.items():
            first = len(calls)
            tours, _ = tours_for(space)
            plan_tours(space, tours, planner="cabps")
            groups[f"{name}, multimodal_search"] = [c for c in calls[first:] if c[0] == "ms"]
            groups[f"{name}, earliest_arrivals"] = [c for c in calls[first:] if c[0] == "ea"]
    finally:
        subtask_module.multimodal_search = new_search.multimodal_search
        estimate_module.earliest_arrivals = new_search.earliest_arrivals
    return groups


def run_call(module: ModuleType, call: Call) -> object:
    kind, space, start, stages, t0, budget, table, kw = call
    if kind == "ms":
        return module.multimodal_search(space, start, stages, t0, budget, table, **kw)
    return module.earliest_arrivals(space, start, stages, t0, budget, **kw)


def compare(old: ModuleType, calls: list[Call], reps: int) -> tuple[list[float], list[float], bool]:
    t_old, t_new, same = [], [], True
    clock = time.process_time
    for rep in range(reps):
        s_old = s_new = 0.0
        for j, call in enumerate(calls):
            order = (old, new_search) if (j + rep) % 2 == 0 else (new_search, old)
            results = {}
            for module in order:
                t = clock()
                results[module.__name__] = run_call(module, call)
                dt = clock() - t
                if module is old:
                    s_old += dt
                else:
                    s_new += dt
            same &= repr(results[old.__name__]) == repr(results[new_search.__name__])
        t_old.append(s_old)
        t_new.append(s_new)
    return t_old, t_new, same


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--old", type=Path, required=True, help="the other checkout's search.py")
    ap.add_argument("--reps", type=int, default=5)
    args = ap.parse_args()
    old = load_old(args.old)
    net = build_network("coquimbo", n_interchanges=60, n_routes=60, seed=0)
    spaces = {}
    for mode in ("per_leg", "round_trip"):
        uav = UavParams(speed=15.0, flight_budget=600.0, budget_mode=mode)  # type: ignore[arg-type]
        sc = make_scenario(net, n_depots=5, n_packages=100, n_uavs=30, uav=uav, seed=0)
        spaces[f"Coquimbo {mode}"] = SearchSpace.from_scenario(sc)
    spaces["synthetic I = 200"] = synthetic_space(7, n_interchanges=200)
    lines = [
        "# Multimodal search: A/B against another checkout",
        "",
        f"Command: `python benchmarks/bench_search_ab.py --old {args.old} --reps {args.reps}`",
        "",
        f"Machine: {cpu_model()}, {n_cores()} cores, Python {platform.python_version()}, "
        f"numpy {np.__version__}. CPU seconds (`time.process_time`) summed over the calls, "
        f"median of {args.reps} repetitions, old and new alternating call by call.",
        "",
        "| calls | n | old s | new s | new / old (median) | per repetition | identical |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, calls in record(spaces).items():
        t_old, t_new, same = compare(old, calls, args.reps)
        ratios = [n / o for o, n in zip(t_old, t_new, strict=True)]
        lines.append(
            f"| {name} | {len(calls)} | {statistics.median(t_old):.3f} | "
            f"{statistics.median(t_new):.3f} | {statistics.median(ratios):.3f} | "
            f"{min(ratios):.3f}–{max(ratios):.3f} | {'yes' if same else 'NO'} |"
        )
    OUT.write_text("\n".join(lines) + "\n", encoding="utf-8")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
