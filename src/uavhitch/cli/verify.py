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
    parser.add_argument(
        "--queues",
        type=_count,
        default=0,
        metavar="K",
        help="of a valid plan, also list the K busiest interchanges: boardings, occupied "
        "seconds, first boarding to last departure, saturation (the share of that span "
        "the capacity is in use) and the holds before them (uavhitch.queues; --json: "
        "busiest_interchanges)",
    )
    parser.set_defaults(func=run)


def _count(text: str) -> int:
    try:
        k = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if k < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {k}")
    return k


def run(args: argparse.Namespace) -> int:
    """Verify the plan file; 0 when valid, 1 when it breaks a rule."""
    from uavhitch.verify import verify_report

    report = verify_report(Path(args.plan))
    queues = []
    if report.valid and args.queues:
        from uavhitch.plan import read_plan
        from uavhitch.queues import interchange_load

        queues = interchange_load(read_plan(Path(args.plan)))[: args.queues]
    if args.json:
        out: dict[str, object] = {"valid": report.valid, "violations": list(report.violations)}
        if args.queues:
            out["busiest_interchanges"] = [q.to_dict() for q in queues]
        print(json.dumps(out, indent=1))
    elif report.valid:
        print(report.summary())
        if args.queues:
            print(f"queues: the {len(queues)} busiest interchanges" if queues else "queues: none")
        for q in queues:
            print(
                f"  {q.interchange:<8} {q.boardings:>5} boardings {q.occupied_s:>10,.1f} s occupied"
                f" in [{q.first_board_s:,.1f}, {q.last_depart_s:,.1f}] s"
                f" {q.saturation:>6.1%} busy {q.held_s:>10,.1f} s held before it"
            )
    else:
        n = len(report.violations)
        print(f"invalid: {n} violation{'s' if n != 1 else ''} in {args.plan}")
        for violation in report.violations:
            print(f"  - {violation}")
    return 0 if report.valid else 1
