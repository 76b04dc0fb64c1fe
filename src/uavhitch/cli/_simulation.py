"""Options and report of executed runs, shared by ``uavhitch simulate`` and ``plan``."""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from uavhitch.errors import InvalidInputError

__all__ = ["add_policy_options", "paired_report", "run_policies"]


def add_policy_options(group: Any) -> None:
    """``--policy`` (repeatable), ``--replan-interval``, ``--late-after``, ``--executed-out``."""
    from uavhitch.types import POLICIES  # not uavhitch.execute: a plan need not load it

    names = ", ".join(f"{k} ({v})" for k, v in POLICIES.items())
    group.add_argument(
        "--policy",
        action="append",
        metavar="P",
        help=f"execution policy; repeat to compare policies on the same draws: {names}"
        " (default open_loop)",
    )
    group.add_argument(
        "--replan-interval",
        type=float,
        metavar="S",
        help="replan: re-run Layer 1 every S seconds besides whenever a UAV runs out of "
        "work (default 300; 0: only then)",
    )
    group.add_argument(
        "--late-after",
        type=float,
        metavar="S",
        help="replan: also re-run Layer 1 when a ride is S seconds later than its "
        "expected wait (default: off)",
    )
    group.add_argument(
        "--executed-out",
        type=Path,
        metavar="FILE",
        help="write run 0 of the (first) policy as an executed-run plan file",
    )


def policies_of(args: argparse.Namespace) -> list[str]:
    """The policies asked for, in order, without repeats; refuse unknown names."""
    from uavhitch.types import POLICIES

    out: list[str] = []
    for p in args.policy or ["open_loop"]:
        if p not in POLICIES:
            raise InvalidInputError(f"--policy {p!r} is not a policy; known: {', '.join(POLICIES)}")
        if p not in out:
            out.append(p)
    return out


def run_policies(
    plan: Any,
    args: argparse.Namespace,
    *,
    runs: int,
    seed: int,
    alpha: Mapping[str, float],
    pricing: Any,
) -> dict[str, Any]:
    """Simulate every policy on the same draws; verify every executed run."""
    from uavhitch.execute import ReplanOptions, execution_context
    from uavhitch.plan import write_plan
    from uavhitch.simulate import simulate_plan

    policies = policies_of(args)
    interval = 300.0 if args.replan_interval is None else args.replan_interval
    options = ReplanOptions(interval=interval or None, late_after=args.late_after)
    context = execution_context(plan) if "replan" in policies else None
    results = {
        p: simulate_plan(
            plan,
            alpha=alpha,
            pricing=pricing,
            runs=runs,
            seed=seed,
            policy=p,
            options=options,
            context=context,
            verify=True,
        )
        for p in policies
    }
    if args.executed_out is not None:
        first = results[policies[0]].executed
        if first is not None:
            write_plan(first, args.executed_out)
    return results


def paired_report(results: Mapping[str, Any]) -> dict[str, Any]:
    """Each policy against the first, run by run: mean difference and 95 % interval."""
    from uavhitch.simulate import paired_difference

    names: Sequence[str] = list(results)
    base = results[names[0]]
    out: dict[str, Any] = {}
    for name in names[1:]:
        row: dict[str, Any] = {"against": names[0]}
        for metric in ("makespan", "mean_delivery_time", "total_queue", "total_wait"):
            mean, lo, hi = paired_difference(base, results[name], metric)
            row[metric] = {"mean": mean, "ci95": [lo, hi]}
        out[name] = row
    return out


def print_results(results: Mapping[str, Any]) -> None:
    """Text report: every policy's summary, then the paired differences."""
    for res in results.values():
        print(res.summary())
    paired = paired_report(results)
    for name, row in paired.items():
        m, q = row["makespan"], row["total_queue"]
        print(
            f"paired     {name} − {row['against']}: makespan {m['mean']:+.1f} s "
            f"[{m['ci95'][0]:+.1f}, {m['ci95'][1]:+.1f}], queueing {q['mean']:+.1f} s "
            f"[{q['ci95'][0]:+.1f}, {q['ci95'][1]:+.1f}]"
        )
