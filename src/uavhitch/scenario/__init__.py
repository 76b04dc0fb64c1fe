"""Delivery scenarios: a multimodal network, depots, packages, a UAV fleet.

:func:`build_network` is the one-call entry point to a multimodal network (bundled
city, GraphML or OSM XML file); :func:`make_scenario` places depots and packages on
road nodes (seeded); :func:`load_packages_csv` snaps lon/lat points to road nodes;
:func:`save_scenario` / :func:`load_scenario` write and read TOML files::

    seed = 0
    [network]               # city = "coquimbo" | graphml = "FILE" | osm = "FILE"
    city = "coquimbo"
    n_interchanges = 60     # or interchange_nodes = [...]
    n_routes = 60
    seed = 0
    bus = true
    bus_times = "road"      # or "gtfs"
    vehicle_share = 0.05
    gtfs = "FEED.zip"       # optional: a GTFS feed (zip or folder) replacing the city's bus
    gtfs_date = "2024-03-05"        # default: the feed's busiest weekday ("any": no calendar)
    gtfs_window = "07:00-10:00"     # the default ("any": the whole day)
    gtfs_route_types = "bus,trolleybus"  # the default; or "all", "tram,3", [3, 0]
    bus_wait = "timetable"  # or "stage1"
    max_bus_snap_m = 500.0  # stops farther from every road are skipped
    [depots]
    nodes = [...]           # road node ids, or lonlat = [[lon, lat], ...]
    [packages]
    nodes = [...]           # or lonlat = [[lon, lat], ...] or csv = "FILE"
    xy = [[x, y], ...]      # optional: exact positions (m) when not at the node
    release = [0, 600, "08:45"]     # optional: release times, s from the start or HH:MM[:SS]
    day_start = "08:00"     # optional: the clock time of plan time 0 (needed for HH:MM)
    [fleet]
    n_uavs = 4
    capacity = 1
    [uav]
    speed = 15.0
    flight_budget = 1200.0
    budget_mode = "per_leg" # or "round_trip"
    [pricing]               # uavhitch.pricing.PricingParams fields
    b = 2.0

Relative file names in ``[network]`` and ``[packages]`` are relative to the TOML
file. Release times may also come from a ``release`` column of the packages' CSV
(:mod:`~uavhitch.scenario.release`); ``save_scenario`` writes them as seconds.
A bad scenario raises one :class:`~uavhitch.errors.InvalidScenarioError`
whose ``problems`` list every problem found, each naming its field.

The subpackage has one module per job: :mod:`~uavhitch.scenario.data` (the
:class:`Scenario` and :class:`UavParams` values), :mod:`~uavhitch.scenario.build`
(networks and placement) and :mod:`~uavhitch.scenario.files` (TOML in and out).

Examples
--------
>>> from uavhitch.errors import InvalidScenarioError
>>> try:
...     UavParams(speed=-1.0, flight_budget=0.0)
... except InvalidScenarioError as exc:
...     print(len(exc.problems), exc.problems[0])
2 uav.speed: must be a finite number > 0, got -1.0
"""

from __future__ import annotations

from uavhitch.scenario.build import build_network, load_packages_csv, make_scenario, snap_to_nodes
from uavhitch.scenario.data import BudgetMode, Scenario, UavParams
from uavhitch.scenario.files import load_scenario, save_scenario, scenario_to_dict
from uavhitch.scenario.release import load_release_csv, parse_clock, parse_release

__all__ = [
    "BudgetMode",
    "Scenario",
    "UavParams",
    "build_network",
    "load_packages_csv",
    "load_release_csv",
    "load_scenario",
    "make_scenario",
    "parse_clock",
    "parse_release",
    "save_scenario",
    "scenario_to_dict",
    "snap_to_nodes",
]
