"""``uavhitch simulate``: execute a plan file many times with random vehicles and a policy."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from uavhitch.cli._simulation import add_policy_options, paired_report, print_results, run_policies
from uavhitch.errors import InvalidInputError

__all__ = ["register", "run"]

_DESCRIPTION = """\
Execute a plan file RUNS times against random vehicles (the Stage I model: in every slot
a vehicle passes with probability alpha and accepts when its private cost, uniform on
[0, b], is at most the posted price) under one or more policies, and report realised
against planned makespan, delivery time, waits, queueing and payment with 95 %
confidence intervals. Run r sees the same vehicles under every policy (paired).
Every executed run is checked by the verifier.

The plan stores each interchange's expected wait W_i, not its alpha: alpha is recovered
from W_i with the Stage I parameters the plan was made under (--b, --rho,
--slot-seconds; the defaults are uavhitch's).

Exit status: 0, 1 when an executed run breaks a rule of the plan format, 2 on bad input.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` subcommand."""
    from uavhitch.pricing import PricingParams

    d = PricingParams()
    parser = subparsers.add_parser(
        "simulate",
        help="execute a plan file with random vehicles under a policy (open_loop, ordered, replan)",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("plan", type=Path, metavar="PLAN.json", help="the plan file")
    parser.add_argument("--runs", type=int, default=200, help="executions per policy")
    parser.add_argument("--seed", type=int, default=0)
    stage1 = parser.add_argument_group("Stage I parameters the plan was made under")
    stage1.add_argument("--b", type=float, default=d.b, help="private costs U[0, b]")
    stage1.add_argument("--rho", type=float, default=d.rho, help="discount factor")
    stage1.add_argument("--slot-seconds", type=float, default=d.slot_seconds)
    add_policy_options(parser)
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Simulate, verify every executed run, report."""
    from uavhitch import _limits as lim
    from uavhitch.execute.waits import alpha_from_wait
    from uavhitch.plan import read_plan
    from uavhitch.pricing import PricingParams
    from uavhitch.verify import verify_plan

    lim.check_count(
        "--runs",
        args.runs,
        minimum=1,
        maximum=lim.MAX_RUNS,
        why="about 23 ms per run for 100 packages here: 10,000 runs take 4 minutes",
    )
    lim.check_seed(args.seed, "--seed")
    if not args.plan.is_file():
        what = "is a directory, not a file" if args.plan.is_dir() else "no such file"
        raise InvalidInputError(f"{args.plan}: {what}")
    if args.executed_out is not None:
        from uavhitch._io import check_output_path

        check_output_path(args.executed_out, option="--executed-out", inputs=[args.plan])
    plan = read_plan(args.plan)
    violations = verify_plan(plan)
    if violations:
        raise InvalidInputError(f"{args.plan} is not a valid plan: {violations[0]}")
    if plan.execution is not None:
        raise InvalidInputError(f"{args.plan} is an executed run, not a plan")
    pricing = PricingParams(b=args.b, rho=args.rho, slot_seconds=args.slot_seconds)
    alpha = {
        k: alpha_from_wait(float(n.wait), pricing)
        for k, n in plan.nodes.items()
        if n.kind == "interchange" and n.wait is not None and math.isfinite(n.wait)
    }
    results = run_policies(plan, args, runs=args.runs, seed=args.seed, alpha=alpha, pricing=pricing)
    invalid = sum(r.invalid_runs or 0 for r in results.values())
    if args.json:
        first = next(iter(results.values()))
        out = {
            "plan_file": str(args.plan),
            "simulation": first.to_dict(),
            "simulations": {k: r.to_dict() for k, r in results.items()},
            "paired": paired_report(results),
        }
        if args.executed_out is not None:
            out["executed_file"] = str(args.executed_out)
        print(json.dumps(out, indent=1, allow_nan=False))
    else:
        print_results(results)
        if args.executed_out is not None:
            print(f"executed   {args.executed_out}")
    return 1 if invalid else 0
