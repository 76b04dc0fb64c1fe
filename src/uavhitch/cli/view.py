"""``uavhitch view``: one offline HTML file that animates a plan (beside an executed run)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from uavhitch._io import check_output_path

if TYPE_CHECKING:
    from uavhitch.plan import Plan

__all__ = ["register", "run"]

_DESCRIPTION = """\
Write a self-contained HTML page (no server, no internet: the roads come from the plan
itself) that animates every UAV of a plan: time slider, play/pause, colours for
idle / flying / waiting for a vehicle / riding / holding; click a UAV for its legs, an
interchange for its occupancy over time, a package for its delivery or failure reason.
Open it at a moment with #t=SECONDS in the address.

--compare EXECUTED.json draws an executed run of the plan (uavhitch simulate
--executed-out, or uavhitch plan --simulate 1 --view) beside it on the same clock.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``view`` subcommand."""
    parser = subparsers.add_parser(
        "view",
        help="write an interactive offline HTML view of a plan",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("plan", type=Path, metavar="PLAN.json", help="the plan file")
    parser.add_argument(
        "--out", type=Path, metavar="FILE.html", help="output (default: the plan's name, .html)"
    )
    parser.add_argument(
        "--compare", type=Path, metavar="EXECUTED.json", help="an executed run to draw beside it"
    )
    parser.add_argument("--title", help="page title (default: planner and fleet)")
    parser.set_defaults(func=run)


def _read(path: Path, option: str) -> Plan:
    from uavhitch.errors import InvalidInputError
    from uavhitch.plan import read_plan

    if not path.is_file():
        what = "is a directory, not a file" if path.is_dir() else "no such file"
        raise InvalidInputError(f"{option}{path}: {what}")
    return read_plan(path)


def run(args: argparse.Namespace) -> int:
    """Write the view; print where it went."""
    from uavhitch.viewer import write_view

    out = args.out if args.out is not None else args.plan.with_suffix(".html")
    inputs = [args.plan, args.compare]
    check_output_path(out, option="--out", inputs=inputs, suffixes=(".html", ".htm"), what="page")
    plan = _read(args.plan, "")
    compare = _read(args.compare, "--compare ") if args.compare is not None else None
    write_view(plan, out, compare=compare, title=args.title)
    print(f"view     {out}")
    return 0
