"""Scenario files: TOML in and out, with every problem of a bad file reported at once.

:func:`load_scenario` reads a file in two passes: first every table on its own (unknown
keys, types, ranges; nothing is built), then, when ``[network]`` is sound, the network
is built and the depots and packages are placed on it (nodes that are not road nodes,
points too far from every road). All problems of both passes are raised together in
one :class:`~uavhitch.errors.InvalidScenarioError`. :func:`scenario_to_dict` /
:func:`save_scenario` write the same format.
"""

from __future__ import annotations

import dataclasses
import os
import tomllib
from collections.abc import Hashable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from uavhitch._io import atomic_write
from uavhitch.errors import InvalidInputError, InvalidScenarioError, UavHitchError
from uavhitch.network import MultimodalNetwork
from uavhitch.network.readers import write_road_graphml
from uavhitch.pricing import PricingParams
from uavhitch.scenario._problems import Problems
from uavhitch.scenario.build import (
    _lonlat_to_xy,
    build_network,
    load_packages_csv,
    make_scenario,
    snap_to_nodes,
)
from uavhitch.scenario.data import Scenario, UavParams, _fleet_size, _integer, _positive
from uavhitch.scenario.release import load_release_csv, parse_clock, parse_releases
from uavhitch.types import BUS_TIMES, BUS_WAITS

__all__ = ["load_scenario", "save_scenario", "scenario_to_dict"]

_NETWORK_KEYS = {
    "city",
    "graphml",
    "osm",
    "n_interchanges",
    "interchange_nodes",
    "n_routes",
    "seed",
    "bus",
    "bus_times",
    "bus_wait",
    "vehicle_share",
    "gtfs",
    "gtfs_date",
    "gtfs_window",
    "gtfs_route_types",
    "max_bus_snap_m",
}


def _node_list(network: MultimodalNetwork, nodes: Sequence[Hashable]) -> list:
    return [int(n) if isinstance(n, int | np.integer) else str(n) for n in nodes]


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """The TOML-ready mapping of a scenario (see the module docstring)."""
    options = dict(scenario.network.options)
    not_in_files = options.pop("not_in_files", None)
    if not_in_files:
        raise InvalidScenarioError(
            "network: built with options a scenario file cannot hold: "
            + ", ".join(str(n) for n in not_in_files)  # type: ignore[attr-defined]
        )
    if not any(k in options for k in ("city", "graphml", "osm")):
        raise InvalidScenarioError(
            "network: built from an in-memory graph; save_scenario writes it as GraphML "
            "beside the TOML file (scenario_to_dict cannot)"
        )
    network: dict[str, Any] = {}
    for key, value in options.items():
        if key == "interchange_nodes" and isinstance(value, list | tuple):
            network[key] = _node_list(scenario.network, value)
        else:
            network[key] = value
    packages: dict[str, Any] = {"nodes": _node_list(scenario.network, scenario.package_nodes)}
    at_nodes = scenario.network.node_xy(list(scenario.package_nodes))
    if not np.array_equal(at_nodes, scenario.package_xy):
        packages["xy"] = scenario.package_xy.tolist()
    if scenario.package_release is not None:
        packages["release"] = [float(r) for r in scenario.package_release]
    return {
        "seed": scenario.seed,
        "network": network,
        "depots": {"nodes": _node_list(scenario.network, scenario.depot_nodes)},
        "packages": packages,
        "fleet": {"n_uavs": scenario.n_uavs, "capacity": scenario.capacity},
        "uav": dataclasses.asdict(scenario.uav),
        "pricing": dataclasses.asdict(scenario.pricing),
    }


def save_scenario(scenario: Scenario, path: str | Path) -> None:
    """Write a scenario to a TOML file (``tomli_w``).

    Files named in ``[network]`` (``graphml``, ``osm``, ``gtfs``) are written relative
    to the TOML file's folder (absolute when on another drive), so the file loads
    back from anywhere. A network built on an in-memory road graph has its (prepared)
    graph written beside the file as ``<name>-roads.graphml``
    (:func:`uavhitch.network.readers.write_road_graphml`).
    """
    path = Path(path)
    network = scenario.network
    if not any(k in network.options for k in ("city", "graphml", "osm")):
        # an in-memory road graph: written beside the TOML file, named in it
        roads = path.with_name(f"{path.stem}-roads.graphml")
        write_road_graphml(network.road, roads)
        network = dataclasses.replace(network, options={**network.options, "graphml": str(roads)})
        scenario = dataclasses.replace(scenario, network=network)
    data = scenario_to_dict(scenario)
    folder = path.resolve().parent
    for key in ("graphml", "osm", "gtfs"):
        if key in data["network"]:
            target = Path(data["network"][key]).resolve()
            try:
                data["network"][key] = os.path.relpath(target, folder)
            except ValueError:
                data["network"][key] = str(target)
    atomic_write(path, tomli_w.dumps(data))


#: The tables of a scenario file and the keys each may hold.
_TOP_KEYS = {"seed", "network", "depots", "packages", "fleet", "uav", "pricing"}
_PRICING_KEYS = {"b", "rho", "horizon", "slot_seconds", "wait_model"}
_UAV_KEYS = {"speed", "flight_budget", "budget_mode"}
_FLEET_KEYS = {"n_uavs", "capacity"}
_DEPOT_KEYS = {"nodes", "lonlat"}
_PACKAGE_KEYS = {"nodes", "lonlat", "csv", "xy", "max_snap_m", "release", "day_start"}
#: ``[network]`` keys passed on to :func:`build_network`, with their TOML types.
_NETWORK_TYPES: tuple[tuple[str, type | tuple[type, ...]], ...] = (
    ("n_interchanges", int),
    ("n_routes", int),
    ("seed", int),
    ("bus", bool),
    ("bus_times", str),
    ("bus_wait", str),
    ("vehicle_share", (int, float)),
    ("gtfs_date", str),
    ("gtfs_window", str),
    ("gtfs_route_types", (str, list)),
    ("max_bus_snap_m", (int, float)),
)


# ------------------------------------------------------------ checks of one value


def _lonlat(field: str, value: object) -> np.ndarray:
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidScenarioError(f"{field}: must be a list of [lon, lat] pairs") from exc
    if array.ndim != 2 or array.shape[1] != 2 or not np.all(np.isfinite(array)):
        raise InvalidScenarioError(f"{field}: must be a list of [lon, lat] pairs")
    if np.any(np.abs(array[:, 0]) > 180) or np.any(np.abs(array[:, 1]) > 90):
        raise InvalidScenarioError(f"{field}: lon must be in [-180, 180], lat in [-90, 90]")
    return array


def _nodes(field: str, value: object) -> list:
    if not isinstance(value, list) or not value:
        raise InvalidScenarioError(f"{field}: must be a non-empty list of road node ids")
    for node in value:
        if isinstance(node, bool) or not isinstance(node, int | str):
            raise InvalidScenarioError(
                f"{field}: node ids must be integers or strings, got {node!r}"
            )
    return value


def _typed(field: str, value: object, kind: type | tuple[type, ...]) -> Any:
    if isinstance(value, bool) and kind is not bool:
        raise InvalidScenarioError(f"{field}: wrong type {type(value).__name__}")
    if not isinstance(value, kind):
        raise InvalidScenarioError(f"{field}: wrong type {type(value).__name__}")
    return value


def _package_xy(value: object) -> np.ndarray:
    try:
        return np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidScenarioError("packages.xy: must be a list of [x, y] pairs") from exc


def _day_start(value: object) -> float:
    try:
        return parse_clock(value)
    except ValueError as exc:
        raise InvalidScenarioError(f"packages.day_start: {exc}") from None


def _release_list(value: object, day_start: float | None) -> np.ndarray:
    if not isinstance(value, list):
        raise InvalidScenarioError(
            "packages.release: must be a list with one release time per package "
            "(seconds from the plan's start, or HH:MM[:SS] with day_start)"
        )
    return parse_releases(value, where=lambda i: f"packages.release[{i}]", day_start=day_start)


def _relative(base: Path, name: str) -> Path:
    file = Path(name)
    return file if file.is_absolute() else base / file


# ------------------------------------------------------- first pass: each table


def _read_toml(path: Path) -> dict[str, Any]:
    """The parsed file; an unreadable or non-TOML file is one problem and ends the read."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise InvalidScenarioError(f"{path}: not a UTF-8 text file") from None
    except OSError as exc:
        raise InvalidScenarioError(f"cannot read {path}: {exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise InvalidScenarioError(f"{path}: not valid TOML: {exc}") from exc


def _table(
    data: Mapping[str, Any], key: str, allowed: set[str], *, required: bool, problems: Problems
) -> dict | None:
    """The known keys of table ``[key]``, or ``None`` when it is missing or not a table."""
    if key not in data:
        if required:
            problems.add(f"{key}: missing table [{key}]")
            return None
        return {}
    table = data[key]
    if not isinstance(table, dict):
        problems.add(f"{key}: must be a table, got {type(table).__name__}")
        return None
    unknown = sorted(set(table) - allowed)
    if unknown:
        problems.add(f"{key}: unknown key(s) {', '.join(unknown)}")
    return {k: v for k, v in table.items() if k in allowed}


def _network_options(table: dict | None, base: Path, problems: Problems) -> dict | None:
    """Keyword arguments of :func:`build_network`, or ``None`` if ``[network]`` is unsound."""
    if table is None:
        return None
    before = len(problems)
    kwargs: dict[str, Any] = {}
    sources = [k for k in ("city", "graphml", "osm") if k in table]
    if len(sources) != 1:
        problems.add("network: give exactly one of city, graphml, osm")
    else:
        source = sources[0]
        value = problems.check(_typed, f"network.{source}", table[source], str)
        if value is not None:
            kwargs[source] = value if source == "city" else _relative(base, value)
    for key, kind in _NETWORK_TYPES:
        if key in table:
            value = problems.check(_typed, f"network.{key}", table[key], kind)
            if value is not None:
                kwargs[key] = value
    for key, minimum in (("n_interchanges", 1), ("n_routes", 0), ("seed", 0)):
        if key in kwargs:
            problems.check(_integer, f"network.{key}", kwargs[key], minimum=minimum)
    if kwargs.get("bus_times", "road") not in BUS_TIMES:
        problems.add("network.bus_times: must be 'road' or 'gtfs'")
    if kwargs.get("bus_wait", "timetable") not in BUS_WAITS:
        problems.add("network.bus_wait: must be 'timetable' or 'stage1'")
    if "max_bus_snap_m" in kwargs:
        problems.check(_positive, "network.max_bus_snap_m", kwargs["max_bus_snap_m"])
    if "gtfs" in table:
        value = problems.check(_typed, "network.gtfs", table["gtfs"], str)
        if value is not None:
            kwargs["gtfs"] = _relative(base, value)
    if "interchange_nodes" in table:
        nodes = problems.check(_nodes, "network.interchange_nodes", table["interchange_nodes"])
        if nodes is not None:
            kwargs["interchange_nodes"] = nodes
    return kwargs if len(problems) == before else None


def _pricing_params(table: dict | None, problems: Problems) -> PricingParams | None:
    """``[pricing]``: each field checked alone (so all bad ones are named), then together."""
    if table is None:
        return None
    before = len(problems)
    for key, value in table.items():
        try:
            PricingParams(**{key: value})
        except (InvalidInputError, TypeError) as exc:
            problems.add(f"pricing: {exc}")
    if len(problems) > before:
        return None
    try:
        return PricingParams.from_mapping(table)
    except (InvalidInputError, TypeError) as exc:
        problems.add(f"pricing: {exc}")
        return None


def _uav_params(table: dict | None, problems: Problems) -> UavParams | None:
    """``[uav]``: each field checked alone (so all bad ones are named), then together."""
    if table is None:
        return None
    before = len(problems)
    for key, value in table.items():
        problems.check(UavParams, **{key: value})
    return problems.check(UavParams, **table) if len(problems) == before else None


def _fleet(table: dict | None, problems: Problems) -> tuple[int | None, int | None]:
    """``n_uavs`` and ``capacity`` of ``[fleet]`` (``None`` where unsound)."""
    if table is None:
        return None, None
    if "n_uavs" in table:
        n_uavs = problems.check(_fleet_size, table["n_uavs"])
    else:
        problems.add("fleet.n_uavs: missing")
        n_uavs = None
    capacity = problems.check(_integer, "fleet.capacity", table.get("capacity", 1), minimum=1)
    return n_uavs, capacity


@dataclasses.dataclass(frozen=True)
class _Points:
    """How ``[depots]`` or ``[packages]`` gives its points (exactly one way)."""

    field: str
    nodes: list | None = None
    lonlat: np.ndarray | None = None
    csv: Path | None = None


def _count(points: _Points | None) -> int | None:
    """Number of points, when known without reading a file or the network."""
    if points is None or points.csv is not None:
        return None
    if points.nodes is not None:
        return len(points.nodes)
    return None if points.lonlat is None else len(points.lonlat)


def _points(
    name: str, table: dict | None, ways: tuple[str, ...], base: Path, problems: Problems
) -> _Points | None:
    if table is None:
        return None
    given = [k for k in ways if k in table]
    if len(given) != 1:
        problems.add(f"{name}: give exactly one of {', '.join(ways)}")
        return None
    field = f"{name}.{given[0]}"
    if given[0] == "nodes":
        nodes = problems.check(_nodes, field, table["nodes"])
        return None if nodes is None else _Points(field, nodes=nodes)
    if given[0] == "csv":
        csv = problems.check(_typed, field, table["csv"], str)
        return None if csv is None else _Points(field, csv=_relative(base, csv))
    lonlat = problems.check(_lonlat, field, table["lonlat"])
    return None if lonlat is None else _Points(field, lonlat=lonlat)


# ------------------------------------------------ second pass: on the network


def _build(kwargs: dict, pricing: PricingParams | None, use_cache: bool) -> MultimodalNetwork:
    try:
        return build_network(pricing=pricing, use_cache=use_cache, **kwargs)
    except InvalidScenarioError:
        raise
    except InvalidInputError as exc:
        raise InvalidScenarioError(f"network: {exc}") from exc


def _place(
    points: _Points, network: MultimodalNetwork, max_snap: float | None
) -> tuple[tuple, np.ndarray | None] | None:
    """Road nodes (and exact positions, if not at the nodes) of the points."""
    if points.nodes is not None:
        missing = [n for n in points.nodes if n not in network.road]
        if missing:
            raise InvalidScenarioError(
                f"{points.field}: not road nodes of the network: {missing[:5]}"
            )
        return tuple(points.nodes), None
    if max_snap is None:  # packages.max_snap_m is unsound (already reported)
        return None
    if points.csv is not None:
        return load_packages_csv(points.csv, network, max_snap_m=max_snap)
    assert points.lonlat is not None
    xy = _lonlat_to_xy(network, points.lonlat, points.field)
    nodes, _ = snap_to_nodes(network, xy, max_snap_m=max_snap, field=points.field)
    return nodes, xy


def load_scenario(path: str | Path, *, use_cache: bool = True) -> Scenario:
    """Read a scenario TOML file and build its network and placement.

    Every problem of the file is reported at once: the tables are checked first
    (unknown keys, wrong types, negative speeds, capacity 0, an unknown budget
    mode, ...); then, when ``[network]`` is sound, the network is built and the
    depots and packages are placed on it (nodes not in the graph, points too far
    from roads, ...).

    Raises
    ------
    InvalidScenarioError
        With ``problems``: one sentence per problem, each naming its field.
    """
    path = Path(path)
    data = _read_toml(path)
    base = path.parent
    problems = Problems()
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        problems.add(f"unknown top-level key(s) {', '.join(unknown)}")
    seed = problems.check(_integer, "seed", data.get("seed", 0), minimum=0)

    def table(key: str, allowed: set[str], *, required: bool) -> dict | None:
        return _table(data, key, allowed, required=required, problems=problems)

    net_kwargs = _network_options(table("network", _NETWORK_KEYS, required=True), base, problems)
    pricing = _pricing_params(table("pricing", _PRICING_KEYS, required=False), problems)
    uav = _uav_params(table("uav", _UAV_KEYS, required=False), problems)
    n_uavs, capacity = _fleet(table("fleet", _FLEET_KEYS, required=True), problems)
    depot_table = table("depots", _DEPOT_KEYS, required=True)
    package_table = table("packages", _PACKAGE_KEYS, required=True)
    depot_points = _points("depots", depot_table, ("nodes", "lonlat"), base, problems)
    package_points = _points("packages", package_table, ("nodes", "lonlat", "csv"), base, problems)
    package_table = package_table or {}
    snap = package_table.get("max_snap_m", 500.0)
    max_snap = problems.check(_positive, "packages.max_snap_m", snap)
    given_xy = problems.check(_package_xy, package_table["xy"]) if "xy" in package_table else None
    day_start = None
    if "day_start" in package_table:
        day_start = problems.check(_day_start, package_table["day_start"])
    day_start_ok = "day_start" not in package_table or day_start is not None
    release = None
    if "release" in package_table and day_start_ok:
        release = problems.check(_release_list, package_table["release"], day_start)
    if package_points is not None and package_points.csv is not None and day_start_ok:
        in_csv = problems.check(load_release_csv, package_points.csv, day_start=day_start)
        if in_csv is not None and "release" in package_table:
            problems.add(
                f"packages.release: {package_points.csv} has a release column too; give the "
                "release times in one place"
            )
        elif in_csv is not None:
            release = in_csv

    network = None
    if net_kwargs is not None:
        try:
            network = problems.check(_build, net_kwargs, pricing, use_cache)
        except UavHitchError as exc:  # e.g. data not installed: report the file's own problems
            if not problems:
                raise
            problems.add(f"network: cannot be built to check the depots and packages: {exc}")
    depots = packages = None
    if network is not None:
        if depot_points is not None:
            depots = problems.check(_place, depot_points, network, max_snap)
        if package_points is not None:
            packages = problems.check(_place, package_points, network, max_snap)
    package_xy = None if packages is None else packages[1]
    if given_xy is not None:
        count = len(packages[0]) if packages is not None else _count(package_points)
        if count is not None and given_xy.shape != (count, 2):
            problems.add(f"packages.xy: need {count} [x, y] pairs")
        package_xy = given_xy
    if release is not None:
        count = len(packages[0]) if packages is not None else _count(package_points)
        if count is not None and release.shape != (count,):
            problems.add(f"packages.release: need {count} release times, got {release.size}")
    problems.raise_if_any(source=str(path))
    # invariant, not a check: each value left unset above has recorded a problem
    assert network is not None and depots is not None and packages is not None
    assert n_uavs is not None and capacity is not None and seed is not None
    return make_scenario(
        network,
        n_depots=len(depots[0]),
        n_packages=len(packages[0]),
        n_uavs=n_uavs,
        uav=uav,
        capacity=capacity,
        pricing=pricing,
        seed=seed,
        depot_nodes=depots[0],
        package_nodes=packages[0],
        package_xy=package_xy,
        package_release=release,
    )
