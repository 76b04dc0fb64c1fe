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
    [depots]
    nodes = [...]           # road node ids, or lonlat = [[lon, lat], ...]
    [packages]
    nodes = [...]           # or lonlat = [[lon, lat], ...] or csv = "FILE"
    xy = [[x, y], ...]      # optional: exact positions (m) when not at the node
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
file. Every problem gives :class:`~uavhitch.errors.InvalidScenarioError` naming
the field.
"""

from __future__ import annotations

import csv
import dataclasses
import logging
import math
import tomllib
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import tomli_w
from scipy.spatial import cKDTree

from uavhitch._io import atomic_write
from uavhitch.errors import InvalidInputError, InvalidScenarioError
from uavhitch.network import (
    MultimodalNetwork,
    build_multimodal_network,
    load_city,
    parse_crs,
    read_graphml,
    read_osm_xml,
)
from uavhitch.pricing import PricingParams, waiting_time_seconds

__all__ = [
    "Scenario",
    "UavParams",
    "build_network",
    "load_packages_csv",
    "load_scenario",
    "make_scenario",
    "save_scenario",
    "scenario_to_dict",
]

logger = logging.getLogger(__name__)

BudgetMode = Literal["per_leg", "round_trip"]
_BUDGET_MODES = ("per_leg", "round_trip")


def _positive(field: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InvalidScenarioError(f"{field}: must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number) or number <= 0:
        raise InvalidScenarioError(f"{field}: must be a finite number > 0, got {value!r}")
    return number


def _integer(field: str, value: object, *, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InvalidScenarioError(f"{field}: must be an integer, got {value!r}")
    if int(value) < minimum:
        raise InvalidScenarioError(f"{field}: must be >= {minimum}, got {value!r}")
    return int(value)


#: Largest fleet a scenario accepts (per-UAV state is kept in memory).
_MAX_UAVS = 100_000


@dataclass(frozen=True)
class UavParams:
    """One UAV type.

    Attributes
    ----------
    speed
        Flight speed (m/s), > 0.
    flight_budget
        Seconds of flight on one battery (T̄), > 0.
    budget_mode
        ``"per_leg"`` (the paper: T̄/2 for d→g and for g→d') or ``"round_trip"``
        (one T̄ for d→g→d').
    """

    speed: float = 15.0
    flight_budget: float = 1200.0
    budget_mode: BudgetMode = "per_leg"

    def __post_init__(self) -> None:
        object.__setattr__(self, "speed", _positive("uav.speed", self.speed))
        object.__setattr__(
            self, "flight_budget", _positive("uav.flight_budget", self.flight_budget)
        )
        if self.budget_mode not in _BUDGET_MODES:
            raise InvalidScenarioError(
                f"uav.budget_mode: must be 'per_leg' or 'round_trip', got {self.budget_mode!r}"
            )


@dataclass(frozen=True, eq=False)
class Scenario:
    """A delivery problem on a multimodal network.

    Attributes
    ----------
    network
        The multimodal network (its ``wait`` follows ``pricing``).
    depot_nodes, depot_xy
        K depots: road node ids and positions (m).
    package_nodes, package_xy
        M packages: the road nodes they snap to, and where the UAV must fly (m).
    n_uavs
        N >= 1.
    uav
        UAV parameters.
    capacity
        C̄ >= 1: UAVs that may wait at one interchange at once.
    pricing
        Stage I parameters of ``network.wait``.
    seed
        Seed of the placement (and of later random steps).
    """

    network: MultimodalNetwork
    depot_nodes: tuple
    depot_xy: np.ndarray
    package_nodes: tuple
    package_xy: np.ndarray
    n_uavs: int
    uav: UavParams
    capacity: int
    pricing: PricingParams
    seed: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "depot_nodes", tuple(self.depot_nodes))
        object.__setattr__(self, "package_nodes", tuple(self.package_nodes))
        for name, nodes in (("depot", self.depot_nodes), ("package", self.package_nodes)):
            xy = np.array(getattr(self, f"{name}_xy"), dtype=np.float64)
            if xy.shape != (len(nodes), 2) or not np.all(np.isfinite(xy)):
                raise InvalidScenarioError(
                    f"{name}s.xy: need {len(nodes)} finite (x, y) rows, got shape {xy.shape}"
                )
            missing = [n for n in nodes if n not in self.network.road]
            if missing:
                raise InvalidScenarioError(f"{name}s.nodes: not road nodes: {missing[:5]}")
            xy.setflags(write=False)
            object.__setattr__(self, f"{name}_xy", xy)
        if not self.depot_nodes:
            raise InvalidScenarioError("depots: at least one depot is needed")
        if not self.package_nodes:
            raise InvalidScenarioError("packages: at least one package is needed")
        object.__setattr__(self, "n_uavs", _integer("fleet.n_uavs", self.n_uavs, minimum=1))
        if self.n_uavs > _MAX_UAVS:
            raise InvalidScenarioError(
                f"fleet.n_uavs: at most {_MAX_UAVS:,} UAVs are supported, got {self.n_uavs:,}"
            )
        object.__setattr__(self, "capacity", _integer("fleet.capacity", self.capacity, minimum=1))
        object.__setattr__(self, "seed", _integer("seed", self.seed, minimum=0))
        if not isinstance(self.uav, UavParams):
            raise InvalidScenarioError("uav: must be a UavParams")
        if not isinstance(self.pricing, PricingParams):
            raise InvalidScenarioError("pricing: must be a PricingParams")

    @property
    def n_depots(self) -> int:
        """K."""
        return len(self.depot_nodes)

    @property
    def n_packages(self) -> int:
        """M."""
        return len(self.package_nodes)

    def summary(self) -> dict[str, object]:
        """A JSON-ready summary."""
        return {
            **self.network.summary(),
            "depots": self.n_depots,
            "packages": self.n_packages,
            "n_uavs": self.n_uavs,
            "capacity": self.capacity,
            "uav_speed": self.uav.speed,
            "flight_budget": self.uav.flight_budget,
            "budget_mode": self.uav.budget_mode,
            "seed": self.seed,
        }


# ------------------------------------------------------------------ networks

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
    "vehicle_share",
}


def build_network(
    city: str | None = "coquimbo",
    *,
    graphml: str | Path | None = None,
    osm: str | Path | None = None,
    n_interchanges: int = 60,
    interchange_nodes: Sequence[Hashable] | None = None,
    n_routes: int = 60,
    seed: int = 0,
    bus: bool = True,
    bus_times: Literal["road", "gtfs"] = "road",
    vehicle_share: float = 0.05,
    pricing: PricingParams | None = None,
    use_cache: bool = True,
) -> MultimodalNetwork:
    """Load a road network and build its multimodal network in one call.

    Exactly one source: ``city`` (``"coquimbo"``, ``"coquimbo-full"``, ``"helsinki"``), ``graphml``
    or ``osm`` (a file; ``city`` is then ignored). Other options go to
    :func:`uavhitch.network.build_multimodal_network`; they are kept in
    ``network.options`` so that scenario files can name them.

    Examples
    --------
    >>> net = build_network("coquimbo", n_interchanges=20, n_routes=10, seed=1)
    >>> net.road.number_of_nodes(), len(net.routes) >= 10
    (1226, True)
    """
    if graphml is not None and osm is not None:
        raise InvalidInputError("give one of graphml and osm, not both")
    options: dict[str, object] = {}
    if graphml is not None:
        road: Any = read_graphml(graphml)
        name = Path(graphml).stem
        options["graphml"] = str(graphml)
    elif osm is not None:
        road = read_osm_xml(osm)
        name = Path(osm).stem
        options["osm"] = str(osm)
    else:
        if city is None:
            raise InvalidInputError("give a city, a graphml file or an osm file")
        road = load_city(city, use_cache=use_cache)
        name = city
        options["city"] = city
    options.update(n_routes=n_routes, seed=seed, bus=bus, bus_times=bus_times)
    options["vehicle_share"] = vehicle_share
    if interchange_nodes is not None:
        options["interchange_nodes"] = list(interchange_nodes)
    else:
        options["n_interchanges"] = n_interchanges
    network = build_multimodal_network(
        road,
        city=name,
        n_interchanges=n_interchanges,
        interchange_nodes=interchange_nodes,
        n_routes=n_routes,
        seed=seed,
        bus=bus,
        bus_times=bus_times,
        vehicle_share=vehicle_share,
        pricing=pricing,
    )
    return dataclasses.replace(network, options=options)


def _with_pricing(network: MultimodalNetwork, pricing: PricingParams) -> MultimodalNetwork:
    if pricing == network.pricing:
        return network
    wait = np.asarray(waiting_time_seconds(network.alpha, pricing), dtype=np.float64)
    return dataclasses.replace(network, wait=wait, pricing=pricing)


# ------------------------------------------------------------------ placement


def _lonlat_to_xy(network: MultimodalNetwork, lonlat: np.ndarray, field: str) -> np.ndarray:
    projection = parse_crs(network.road.graph.get("crs"))
    if projection is None:
        raise InvalidScenarioError(
            f"{field}: lon/lat given but the road graph has no UTM 'crs' to project them; "
            "give road node ids instead"
        )
    x, y = projection.forward(lonlat[:, 0], lonlat[:, 1])
    return np.column_stack([x, y])


def snap_to_nodes(
    network: MultimodalNetwork,
    xy: np.ndarray,
    *,
    max_snap_m: float,
    field: str,
    labels: Sequence[str] | None = None,
) -> tuple[tuple, np.ndarray]:
    """Nearest road node of each point; an error names every point beyond ``max_snap_m``.

    Returns the node ids and the distances (m).
    """
    nodes = network.node_order
    tree = cKDTree(network.node_xy(list(nodes)))
    distance, index = tree.query(np.asarray(xy, dtype=np.float64))
    far = np.flatnonzero(distance > max_snap_m)
    if far.size:
        names = [labels[i] if labels else f"#{i}" for i in far.tolist()]
        detail = ", ".join(
            f"{n} ({distance[i]:.0f} m)" for n, i in zip(names, far.tolist(), strict=True)
        )
        raise InvalidScenarioError(
            f"{field}: {far.size} point(s) farther than max_snap_m={max_snap_m:g} m from "
            f"every road node: {detail}"
        )
    return tuple(nodes[i] for i in np.atleast_1d(index).tolist()), np.atleast_1d(distance)


def load_packages_csv(
    path: str | Path, network: MultimodalNetwork, *, max_snap_m: float = 500.0
) -> tuple[tuple, np.ndarray]:
    """Read package positions from a CSV with ``lon`` and ``lat`` columns.

    Column names are case-insensitive (``longitude``/``lng`` and ``latitude`` also
    work); other columns are ignored. Each point snaps to its nearest road node
    (``scipy.spatial.cKDTree`` in the graph's projected frame).

    Returns
    -------
    nodes, xy
        The snapped road node of each package, and its exact projected position (m).

    Raises
    ------
    InvalidScenarioError
        Naming the rows (file line numbers) that are not numeric lon/lat, or that are
        farther than ``max_snap_m`` from every road node.
    """
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            reader = csv.DictReader(handle)
            fields = {name.strip().lower(): name for name in reader.fieldnames or []}
            lon_key = next((fields[k] for k in ("lon", "longitude", "lng") if k in fields), None)
            lat_key = next((fields[k] for k in ("lat", "latitude") if k in fields), None)
            if lon_key is None or lat_key is None:
                raise InvalidScenarioError(f"{path}: needs 'lon' and 'lat' columns")
            rows = list(reader)
    except UnicodeDecodeError:
        raise InvalidScenarioError(f"packages.csv: {path} is not a UTF-8 text file") from None
    except OSError as exc:
        raise InvalidScenarioError(f"packages.csv: cannot read {path}: {exc}") from exc
    bad, points, labels = [], [], []
    for line, row in enumerate(rows, start=2):
        try:
            lon, lat = float(row[lon_key]), float(row[lat_key])
        except (TypeError, ValueError):
            bad.append(line)
            continue
        if not (-180 <= lon <= 180 and -90 <= lat <= 90):
            bad.append(line)
            continue
        points.append((lon, lat))
        labels.append(f"row {line}")
    if bad:
        raise InvalidScenarioError(f"{path}: rows {bad[:10]} have no valid numeric lon/lat")
    if not points:
        raise InvalidScenarioError(f"{path}: no packages")
    xy = _lonlat_to_xy(network, np.array(points), "packages.csv")
    nodes, _ = snap_to_nodes(
        network, xy, max_snap_m=max_snap_m, field=f"packages.csv {path.name}", labels=labels
    )
    return nodes, xy


def make_scenario(
    network: MultimodalNetwork,
    *,
    n_depots: int,
    n_packages: int,
    n_uavs: int,
    uav: UavParams | None = None,
    capacity: int = 1,
    pricing: PricingParams | None = None,
    seed: int = 0,
    depot_nodes: Sequence[Hashable] | None = None,
    package_nodes: Sequence[Hashable] | None = None,
    package_xy: np.ndarray | None = None,
) -> Scenario:
    """Place depots and packages on road nodes (seeded) and bundle a scenario.

    Depots are ``n_depots`` distinct road nodes drawn uniformly; packages are
    ``n_packages`` distinct other road nodes (with repeats only when there are fewer
    nodes than packages). Given ``depot_nodes`` / ``package_nodes`` (and optional
    exact ``package_xy``) replace the draws. A ``pricing`` different from the
    network's recomputes W_i.
    """
    uav = UavParams() if uav is None else uav
    pricing = network.pricing if pricing is None else pricing
    network = _with_pricing(network, pricing)
    rng = np.random.default_rng(seed)
    nodes = list(network.node_order)
    if depot_nodes is None:
        k = _integer("n_depots", n_depots, minimum=1)
        if k > len(nodes):
            raise InvalidScenarioError(f"n_depots: {k} > {len(nodes)} road nodes")
        depots = tuple(nodes[i] for i in rng.choice(len(nodes), size=k, replace=False).tolist())
    else:
        depots = tuple(depot_nodes)
    if package_nodes is None:
        m = _integer("n_packages", n_packages, minimum=1)
        depot_set = set(depots)
        free = [i for i, n in enumerate(nodes) if n not in depot_set]
        replace = m > len(free)
        picks = rng.choice(len(free), size=m, replace=replace).tolist()
        packages = tuple(nodes[free[i]] for i in picks)
    else:
        packages = tuple(package_nodes)
    return Scenario(
        network=network,
        depot_nodes=depots,
        depot_xy=network.node_xy(list(depots)),
        package_nodes=packages,
        package_xy=network.node_xy(list(packages)) if package_xy is None else package_xy,
        n_uavs=n_uavs,
        uav=uav,
        capacity=capacity,
        pricing=pricing,
        seed=seed,
    )


# ------------------------------------------------------------------ TOML


def _node_list(network: MultimodalNetwork, nodes: Sequence[Hashable]) -> list:
    return [int(n) if isinstance(n, int | np.integer) else str(n) for n in nodes]


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """The TOML-ready mapping of a scenario (see the module docstring)."""
    options = dict(scenario.network.options)
    if not any(k in options for k in ("city", "graphml", "osm")):
        raise InvalidScenarioError(
            "network: built from an in-memory graph; only networks from build_network "
            "(a city, GraphML or OSM file) can be saved"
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
    """Write a scenario to a TOML file (``tomli_w``)."""
    atomic_write(path, tomli_w.dumps(scenario_to_dict(scenario)))


def _table(data: Mapping[str, Any], key: str, allowed: set[str], *, required: bool) -> dict:
    if key not in data:
        if required:
            raise InvalidScenarioError(f"{key}: missing table [{key}]")
        return {}
    table = data[key]
    if not isinstance(table, dict):
        raise InvalidScenarioError(f"{key}: must be a table, got {type(table).__name__}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise InvalidScenarioError(f"{key}: unknown key(s) {', '.join(unknown)}")
    return table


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


def load_scenario(path: str | Path, *, use_cache: bool = True) -> Scenario:
    """Read a scenario TOML file and build its network and placement.

    Raises
    ------
    InvalidScenarioError
        Naming the field: unknown keys, wrong types, negative speeds, capacity 0,
        an unknown budget mode, nodes not in the graph, points too far from roads...
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise InvalidScenarioError(f"{path}: not a UTF-8 text file") from None
    except OSError as exc:
        raise InvalidScenarioError(f"cannot read {path}: {exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise InvalidScenarioError(f"{path}: not valid TOML: {exc}") from exc
    top = {"seed", "network", "depots", "packages", "fleet", "uav", "pricing"}
    unknown = sorted(set(data) - top)
    if unknown:
        raise InvalidScenarioError(f"unknown top-level key(s) {', '.join(unknown)}")
    seed = _integer("seed", data.get("seed", 0), minimum=0)
    base = path.parent
    net = _table(data, "network", _NETWORK_KEYS, required=True)
    sources = [k for k in ("city", "graphml", "osm") if k in net]
    if len(sources) != 1:
        raise InvalidScenarioError("network: give exactly one of city, graphml, osm")
    source = sources[0]
    source_value = _typed(f"network.{source}", net[source], str)
    kwargs: dict[str, Any] = {}
    if source == "city":
        kwargs["city"] = source_value
    else:
        file = Path(source_value)
        kwargs[source] = file if file.is_absolute() else base / file
    for key, kind in (
        ("n_interchanges", int),
        ("n_routes", int),
        ("seed", int),
        ("bus", bool),
        ("bus_times", str),
        ("vehicle_share", (int, float)),
    ):
        if key in net:
            kwargs[key] = _typed(f"network.{key}", net[key], kind)
    if "n_interchanges" in kwargs:
        _integer("network.n_interchanges", kwargs["n_interchanges"], minimum=1)
    if "n_routes" in kwargs:
        _integer("network.n_routes", kwargs["n_routes"], minimum=0)
    if "seed" in kwargs:
        _integer("network.seed", kwargs["seed"], minimum=0)
    if kwargs.get("bus_times", "road") not in ("road", "gtfs"):
        raise InvalidScenarioError("network.bus_times: must be 'road' or 'gtfs'")
    if "interchange_nodes" in net:
        kwargs["interchange_nodes"] = _nodes("network.interchange_nodes", net["interchange_nodes"])
    pricing_table = _table(
        data, "pricing", {"b", "rho", "horizon", "slot_seconds", "wait_model"}, required=False
    )
    try:
        pricing = PricingParams.from_mapping(pricing_table)
    except InvalidInputError as exc:
        raise InvalidScenarioError(f"pricing: {exc}") from exc
    except TypeError as exc:
        raise InvalidScenarioError(f"pricing: {exc}") from exc
    uav_table = _table(data, "uav", {"speed", "flight_budget", "budget_mode"}, required=False)
    uav = UavParams(**uav_table)
    fleet = _table(data, "fleet", {"n_uavs", "capacity"}, required=True)
    if "n_uavs" not in fleet:
        raise InvalidScenarioError("fleet.n_uavs: missing")
    n_uavs = _integer("fleet.n_uavs", fleet["n_uavs"], minimum=1)
    capacity = _integer("fleet.capacity", fleet.get("capacity", 1), minimum=1)
    depots = _table(data, "depots", {"nodes", "lonlat"}, required=True)
    packages = _table(
        data, "packages", {"nodes", "lonlat", "csv", "xy", "max_snap_m"}, required=True
    )
    for name, table, options in (
        ("depots", depots, ("nodes", "lonlat")),
        ("packages", packages, ("nodes", "lonlat", "csv")),
    ):
        given = [k for k in options if k in table]
        if len(given) != 1:
            raise InvalidScenarioError(f"{name}: give exactly one of {', '.join(options)}")
    max_snap = _positive("packages.max_snap_m", packages.get("max_snap_m", 500.0))

    try:
        network = build_network(pricing=pricing, use_cache=use_cache, **kwargs)
    except InvalidScenarioError:
        raise
    except InvalidInputError as exc:
        raise InvalidScenarioError(f"network: {exc}") from exc

    def place(name: str, table: dict) -> tuple[tuple, np.ndarray | None]:
        if "nodes" in table:
            nodes = _nodes(f"{name}.nodes", table["nodes"])
            missing = [n for n in nodes if n not in network.road]
            if missing:
                raise InvalidScenarioError(
                    f"{name}.nodes: not road nodes of the network: {missing[:5]}"
                )
            return tuple(nodes), None
        if "csv" in table:
            file = Path(_typed(f"{name}.csv", table["csv"], str))
            return load_packages_csv(
                file if file.is_absolute() else base / file, network, max_snap_m=max_snap
            )
        xy = _lonlat_to_xy(network, _lonlat(f"{name}.lonlat", table["lonlat"]), f"{name}.lonlat")
        nodes_t, _ = snap_to_nodes(network, xy, max_snap_m=max_snap, field=f"{name}.lonlat")
        return nodes_t, xy

    depot_nodes, _ = place("depots", depots)
    package_nodes, package_xy = place("packages", packages)
    if "xy" in packages:
        try:
            package_xy = np.array(packages["xy"], dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InvalidScenarioError("packages.xy: must be a list of [x, y] pairs") from exc
        if package_xy.shape != (len(package_nodes), 2):
            raise InvalidScenarioError(f"packages.xy: need {len(package_nodes)} [x, y] pairs")
    return make_scenario(
        network,
        n_depots=len(depot_nodes),
        n_packages=len(package_nodes),
        n_uavs=n_uavs,
        uav=uav,
        capacity=capacity,
        pricing=pricing,
        seed=seed,
        depot_nodes=depot_nodes,
        package_nodes=package_nodes,
        package_xy=package_xy,
    )
