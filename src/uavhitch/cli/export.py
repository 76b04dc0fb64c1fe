"""``uavhitch export``: a plan file to GeoJSON, kepler.gl, CSV, GeoPackage or GeoParquet."""

from __future__ import annotations

import argparse
from pathlib import Path

from uavhitch._io import check_output_path

__all__ = ["default_out", "register", "run"]

_DESCRIPTION = """\
Write a plan for GIS tools, in WGS 84 lon/lat from the plan's own geometry (its crs,
node lon/lat, road network and ride road paths):

  geojson  RFC 7946: one Feature per leg (fly, ride, hold) with uav, subtask, package,
           kind, route, depart/arrive in s and ISO time, plus depots, packages
           (delivered or failed with the reason), interchanges and routes
  kepler   kepler.gl Trip layer: one LineString per UAV, [lon, lat, 0, unix time]
  csv      one row per leg (properties, endpoint lon/lat, WKT geometry)
  gpkg     GeoPackage, one layer per feature kind       (needs uavhitch[gis])
  parquet  GeoParquet 1.1, every feature in one table   (needs uavhitch[gis])

Times: the plan's t = 0 is --start (default 2025-01-01T00:00:00+00:00; a plan has no
date of its own).
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``export`` subcommand."""
    from uavhitch.export import DEFAULT_START, FORMATS

    parser = subparsers.add_parser(
        "export",
        help="write a plan as GeoJSON, kepler.gl trips, CSV, GeoPackage or GeoParquet",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("plan", type=Path, metavar="PLAN.json", help="the plan file")
    parser.add_argument("--format", required=True, choices=sorted(FORMATS), help="output format")
    parser.add_argument(
        "--out", type=Path, help="output file (default: the plan's name with the format's suffix)"
    )
    parser.add_argument(
        "--start",
        default=DEFAULT_START,
        metavar="ISO",
        help="calendar time of the plan's t = 0, ISO 8601 (no zone: UTC)",
    )
    parser.add_argument(
        "--crs",
        help="CRS of x/y for a plan that records none (a UTM zone such as EPSG:32719)",
    )
    parser.set_defaults(func=run)


def default_out(plan: Path, fmt: str) -> Path:
    """``plan.json`` → ``plan.geojson`` (the format's suffix, beside the plan)."""
    from uavhitch.export import FORMATS

    return plan.with_name(plan.stem + FORMATS[fmt])


def run(args: argparse.Namespace) -> int:
    """Export the plan; print where it went."""
    from uavhitch.errors import InvalidInputError
    from uavhitch.export import export_plan, parse_start
    from uavhitch.plan import read_plan

    if not args.plan.is_file():
        what = "is a directory, not a file" if args.plan.is_dir() else "no such file"
        raise InvalidInputError(f"{args.plan}: {what}")
    out = args.out if args.out is not None else default_out(args.plan, args.format)
    check_output_path(out, option="--out", inputs=[args.plan])
    parse_start(args.start)  # a bad --start fails before any work
    plan = read_plan(args.plan)
    export_plan(plan, args.format, out, start=args.start, crs=args.crs)
    print(f"{args.format:<8} {out}")
    return 0
