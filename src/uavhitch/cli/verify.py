"""``uavhitch verify``: check a plan file against every rule of the plan format."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

__all__ = ["register", "run"]

_DESCRIPTION = """\
Check a plan file (format uavhitch-plan, version 1) independently of the planner that
made it: every package delivered or failed once, UAV timelines, leg chains, flight
times (distance / speed), holds, rides (waits and timetables), the flight budget
(per_leg or round_trip), interchange capacity and the metrics.

Exit status: 0 valid, 1 invalid (the violations are listed, one per line), 2 when the
file is not JSON or not a plan at all.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``verify`` subcommand."""
    parser = subparsers.add_parser(
        "verify",
        help="check a plan file against every rule of the plan format",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("plan", type=Path, metavar="PLAN.json", help="the plan file")
    parser.add_argument(
        "--json",
        action="store_true",
        help='print {"valid": bool, "violations": [...]} instead of text',
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Verify the plan file; 0 when valid, 1 when it breaks a rule."""
    from uavhitch.verify import verify_report

    report = verify_report(Path(args.plan))
    if args.json:
        print(json.dumps({"valid": report.valid, "violations": list(report.violations)}, indent=1))
    elif report.valid:
        print(report.summary())
    else:
        n = len(report.violations)
        print(f"invalid: {n} violation{'s' if n != 1 else ''} in {args.plan}")
        for violation in report.violations:
            print(f"  - {violation}")
    return 0 if report.valid else 1
