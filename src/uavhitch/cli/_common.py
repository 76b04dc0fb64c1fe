"""Checks shared by the subcommands (a private module: no command of its own)."""

from __future__ import annotations

import argparse
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from uavhitch import _limits as lim
from uavhitch._io import check_output_path
from uavhitch.errors import InvalidInputError
from uavhitch.types import BUS_TIMES, BUS_WAITS

__all__ = [
    "PLOT_SUFFIXES",
    "add_transit_arguments",
    "check_distinct",
    "check_input_file",
    "check_plot_path",
    "transit_kwargs",
]

#: Figure formats the commands write (matplotlib's raster and vector formats).
PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")


def check_plot_path(
    path: str | Path | None,
    option: str = "--plot",
    *,
    inputs: Iterable[str | os.PathLike[str] | None] = (),
) -> None:
    """Refuse a figure path before any work is done.

    A directory, an unknown format, an input of the same command, a read-only file or
    a folder that cannot be written is refused (:func:`uavhitch._io.check_output_path`).
    """
    check_output_path(path, option=option, inputs=inputs, suffixes=PLOT_SUFFIXES, what="figure")


def check_input_file(path: Path | None) -> None:
    """Refuse an input that is missing or a directory, naming it."""
    if path is not None and not path.is_file():
        what = "is a directory, not a file" if path.is_dir() else "no such file"
        raise InvalidInputError(f"{path}: {what}")


def check_distinct(outputs: Iterable[tuple[str, Path | None]]) -> None:
    """Refuse two outputs of one command that are the same file."""
    seen: dict[str, str] = {}
    for option, path in outputs:
        if path is None:
            continue
        key = os.path.realpath(path)
        if key in seen:
            raise InvalidInputError(
                f"{option} {path}: the same file as {seen[key]}; give each output its own name"
            )
        seen[key] = f"{option} {path}"


def add_transit_arguments(parser: argparse.ArgumentParser) -> None:
    """The options that read a user's own GTFS feed (``network`` and ``plan``)."""
    group = parser.add_argument_group("transit (a GTFS feed)")
    group.add_argument(
        "--gtfs",
        type=Path,
        metavar="FEED",
        help="GTFS feed (zip or folder) whose routes the UAVs may ride; clipped to the roads",
    )
    group.add_argument(
        "--gtfs-date",
        metavar="YYYY-MM-DD",
        help="service day (default: the feed's busiest weekday)",
    )
    group.add_argument(
        "--gtfs-window",
        metavar="HH:MM-HH:MM",
        help="trips running in this window, plan time 0 at its start (default 07:00-10:00)",
    )
    group.add_argument(
        "--gtfs-route-types",
        default="bus,trolleybus",
        metavar="TYPES",
        help="GTFS route types to ride: names or numbers, comma-separated, or 'all' "
        "(default bus,trolleybus)",
    )
    group.add_argument(
        "--max-bus-snap-m",
        type=float,
        default=500.0,
        metavar="M",
        help="skip (and count) transit stops farther than M metres from every road (500)",
    )
    group.add_argument("--no-bus", action="store_true", help="leave out transit routes")
    group.add_argument(
        "--bus-times",
        choices=BUS_TIMES,
        default="road",
        help="transit time between stops: shortest road time (default) or the schedule",
    )
    group.add_argument(
        "--bus-wait",
        choices=BUS_WAITS,
        default="timetable",
        help="wait for a scheduled vehicle: from its timetable (default) or Stage I",
    )


def transit_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The :func:`uavhitch.scenario.build_network` options of :func:`add_transit_arguments`."""
    if args.gtfs is None:
        for name in ("gtfs_date", "gtfs_window"):
            if getattr(args, name) is not None:
                raise InvalidInputError(f"--{name.replace('_', '-')} needs --gtfs FEED")
    elif not args.gtfs.exists():
        raise InvalidInputError(f"--gtfs {args.gtfs}: no such file or folder")
    if not (args.max_bus_snap_m > 0 and args.max_bus_snap_m < float("inf")):
        raise InvalidInputError(f"--max-bus-snap-m {args.max_bus_snap_m} must be > 0")
    return {
        "gtfs": args.gtfs,
        "gtfs_date": args.gtfs_date,
        "gtfs_window": args.gtfs_window,
        "gtfs_route_types": args.gtfs_route_types,
        "bus": not args.no_bus,
        "bus_times": args.bus_times,
        "bus_wait": args.bus_wait,
        "max_bus_snap_m": args.max_bus_snap_m,
    }


def check_network_arguments(args: argparse.Namespace) -> None:
    """Refuse out-of-range ``--interchanges`` and ``--routes`` (``network`` and ``plan``)."""
    lim.check_count("--interchanges", args.interchanges, minimum=1)
    lim.check_count(
        "--routes",
        args.routes,
        minimum=0,
        maximum=lim.MAX_ROUTES,
        why="generating routes grows about quadratically: 10,000 take 32 s here",
    )
