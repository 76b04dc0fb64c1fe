"""A capacity lower bound on a plan's makespan, for judging plan quality under congestion.

Usage::

    python benchmarks/capacity_bound.py PLAN.json [uavhitch plan options of that plan]

e.g. ``python -m uavhitch plan --city coquimbo-full --packages 100000 --uavs 10000
--depots 50 --out p.json`` then ``python benchmarks/capacity_bound.py p.json --city
coquimbo-full --packages 100000 --uavs 10000 --depots 50``.

Layer 1's lower bound ignores interchange capacity, so on congested plans it says little.
This one does not: for an interchange ``i`` with wait ``W_i``, count the plan's
delivered packages whose out leg (from every depot) or back leg (to every depot) has no
way within the leg budget unless it boards at ``i`` (Layer 1's exact estimate, re-run
with boarding at ``i`` made useless: ``W_i = 1e9``; riding through ``i`` stays
allowed). Each such leg boards at ``i`` at least once; a boarding occupies ``i`` during
``[board, depart)`` with ``depart - board >= W_i`` (plan rule 6) and at most ``C`` UAVs
occupy it at once (rule 8), so any plan that delivers those packages has makespan
``>= ceil(n_i / C) * W_i``. The bound is the largest over the interchanges the plan
boards at (the others are not examined). Valid for Stage I waits; a ride on a scheduled
route waits its own timetable wait, which ``W_i`` does not change, so such packages are
not counted as forced (the bound stays valid, only weaker).
"""

from __future__ import annotations

import collections
import dataclasses
import json
import math
import sys
import time

import numpy as np

from uavhitch.cli import build_parser
from uavhitch.cli.plan import _scenario
from uavhitch.planning.estimate import passage_times
from uavhitch.planning.space import SearchSpace

FORBIDDEN = 1e9


def main(argv: list[str]) -> int:
    if not argv or argv[0].startswith("-"):
        print(__doc__)
        return 2
    plan_path, options = argv[0], argv[1:]
    args = build_parser().parse_args(["plan", *options])
    scenario = _scenario(args)
    space = SearchSpace.from_scenario(scenario)
    with open(plan_path, encoding="utf-8") as handle:
        plan = json.load(handle)
    legs = [leg for u in plan["uavs"] for s in u["subtasks"] for leg in s["legs"]]
    boards = collections.Counter(leg["from"] for leg in legs if leg["kind"] == "ride")
    delivered = np.zeros(space.n_packages, dtype=bool)
    for u in plan["uavs"]:
        for s in u["subtasks"]:
            if s["package"] is not None:
                delivered[int(s["package"][1:])] = True
    cap = int(plan["params"]["capacity"])
    makespan = float(plan["metrics"]["makespan"])
    print(f"plan {plan_path}: makespan {makespan:,.1f} s, {int(delivered.sum()):,} delivered,")
    print(f"capacity {cap}, boardings at {len(boards)} interchanges")
    print(
        "| interchange | W_i (s) | boardings in the plan | forced out | forced back | bound (s) |"
    )
    print("|---|---|---|---|---|---|")
    best = 0.0
    start = time.perf_counter()
    for name, n_plan in sorted(boards.items(), key=lambda kv: (-kv[1], kv[0])):
        i = int(name[1:])
        wait = np.array(space.wait, dtype=float)
        w_i = float(wait[i])
        wait[i] = FORBIDDEN
        times = passage_times(dataclasses.replace(space, wait=wait))
        out = (np.asarray(times.dg).min(axis=0) >= FORBIDDEN / 10) & delivered
        back = (np.asarray(times.gd).min(axis=1) >= FORBIDDEN / 10) & delivered
        bound = math.ceil(int(out.sum() + back.sum()) / cap) * w_i
        best = max(best, bound)
        print(
            f"| {name} | {w_i:.1f} | {n_plan} | {int(out.sum())} | {int(back.sum())}"
            f" | {bound:,.0f} |"
        )
    print()
    ratio = f"{makespan / best:.3f}" if best > 0 else "n/a (no interchange is forced)"
    print(
        f"capacity bound {best:,.1f} s; makespan / bound {ratio}; "
        f"{time.perf_counter() - start:.1f} s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
