"""Building scenarios: the network in one call, then depots and packages on it.

:func:`build_network` loads a bundled city, a GraphML or an OSM XML file and builds its
multimodal network; :func:`make_scenario` places depots and packages on road nodes
(seeded, or given); :func:`load_packages_csv` and :func:`snap_to_nodes` snap lon/lat
points to their nearest road nodes.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Hashable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from uavhitch._limits import MAX_ROUTES, check_count, check_points, check_seed
from uavhitch.errors import InvalidInputError, InvalidScenarioError
from uavhitch.network import (
    MultimodalNetwork,
    build_multimodal_network,
    load_city,
    parse_crs,
    read_graphml,
    read_osm_xml,
)
from uavhitch.network.gtfs import DEFAULT_ROUTE_TYPES, parse_route_types, read_gtfs
from uavhitch.pricing import PricingParams, waiting_time_seconds
from uavhitch.scenario.data import Scenario, UavParams, _integer
from uavhitch.types import BusTimes, BusWait

__all__ = ["build_network", "load_packages_csv", "make_scenario", "snap_to_nodes"]


def _lonlat_bbox(road: Any, margin_m: float) -> tuple[float, float, float, float] | None:
    """The lon/lat box of a road graph (or City) grown by ``margin_m`` metres."""
    from uavhitch.network.projection import project_graph_to_metres

    graph = road.road if hasattr(road, "road") else project_graph_to_metres(road)[0]
    try:
        lon = np.array([d["lon"] for _, d in graph.nodes(data=True)], dtype=np.float64)
        lat = np.array([d["lat"] for _, d in graph.nodes(data=True)], dtype=np.float64)
    except (KeyError, TypeError, ValueError):
        projection = parse_crs(graph.graph.get("crs"))
        if projection is None or not graph.number_of_nodes():
            return None
        x = np.array([d["x"] for _, d in graph.nodes(data=True)], dtype=np.float64)
        y = np.array([d["y"] for _, d in graph.nodes(data=True)], dtype=np.float64)
        lon, lat = projection.inverse(x, y)
    if lon.size == 0:
        return None
    dlat = margin_m / 111_320.0
    dlon = dlat / max(0.05, math.cos(math.radians(float(np.mean(lat)))))
    return (
        float(lon.min()) - dlon,
        float(lat.min()) - dlat,
        float(lon.max()) + dlon,
        float(lat.max()) + dlat,
    )


_ROUTES_WHY = "generating routes grows about quadratically: 10,000 take 32 s here"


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
    bus_times: BusTimes = "road",
    bus_wait: BusWait = "timetable",
    vehicle_share: float = 0.05,
    gtfs: str | Path | None = None,
    gtfs_date: str | None = None,
    gtfs_window: str | None = None,
    gtfs_route_types: str | Sequence[int] | None = DEFAULT_ROUTE_TYPES,
    max_bus_snap_m: float = 500.0,
    pricing: PricingParams | None = None,
    use_cache: bool = True,
) -> MultimodalNetwork:
    """Load a road network and build its multimodal network in one call.

    Exactly one source: ``city`` (``"coquimbo"``, ``"coquimbo-full"``, ``"helsinki"``), ``graphml``
    or ``osm`` (a file, plain or ``.bz2``/``.gz``; ``city`` is then ignored). Other
    options go to :func:`uavhitch.network.build_multimodal_network`; they are kept in
    ``network.options`` so that scenario files can name them.

    ``gtfs`` names a GTFS feed (zip or folder) whose routes replace the city's own
    bus line: read by :func:`uavhitch.network.gtfs.read_gtfs` with ``gtfs_date``
    (default the busiest weekday), ``gtfs_window`` (default ``07:00-10:00``) and
    ``gtfs_route_types`` (``"bus,trolleybus"`` by default, ``"all"``), clipped to
    the road graph's lon/lat box grown by ``max_bus_snap_m``. ``bus_wait`` chooses
    the waits of scheduled routes: ``"timetable"`` (default) or ``"stage1"``.

    Examples
    --------
    >>> net = build_network("coquimbo", n_interchanges=20, n_routes=10, seed=1)
    >>> net.road.number_of_nodes(), len(net.routes) >= 10
    (1226, True)
    """
    if graphml is not None and osm is not None:
        raise InvalidInputError("give one of graphml and osm, not both")
    # sizes first, before any file is read or route generated
    check_count("n_interchanges", n_interchanges, minimum=1)
    check_count("n_routes", n_routes, minimum=0, maximum=MAX_ROUTES, why=_ROUTES_WHY)
    check_seed(seed)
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
    if bus_wait != "timetable":
        options["bus_wait"] = bus_wait
    if max_bus_snap_m != 500.0:
        options["max_bus_snap_m"] = max_bus_snap_m
    if not (isinstance(max_bus_snap_m, int | float) and 0 < max_bus_snap_m < math.inf):
        raise InvalidInputError(f"max_bus_snap_m must be a number > 0, got {max_bus_snap_m!r}")
    feed = None
    if gtfs is not None:
        types = parse_route_types(gtfs_route_types)
        feed = read_gtfs(
            gtfs,
            route_types=types,
            date=gtfs_date,
            window=gtfs_window,
            bbox=_lonlat_bbox(road, max_bus_snap_m),
        )
        options["gtfs"] = str(gtfs)
        # the defaults resolved, so that a saved scenario loads the same trips back
        options["gtfs_date"] = feed.report.service_date or "any"
        options["gtfs_window"] = (
            "any" if feed.report.window is None else feed.report.window_text_exact
        )
        options["gtfs_route_types"] = "all" if types is None else ",".join(str(t) for t in types)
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
        bus_wait=bus_wait,
        bus_patterns=feed.patterns if feed is not None else None,
        gtfs_window=feed.report.window if feed is not None else None,
        gtfs_report=feed.report if feed is not None else None,
        max_bus_snap_m=max_bus_snap_m,
        vehicle_share=vehicle_share,
        pricing=pricing,
    )
    return dataclasses.replace(network, options=options)


def _with_pricing(network: MultimodalNetwork, pricing: PricingParams) -> MultimodalNetwork:
    if pricing == network.pricing:
        return network
    wait = np.asarray(waiting_time_seconds(network.alpha, pricing), dtype=np.float64)
    return dataclasses.replace(network, wait=wait, pricing=pricing)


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
    package_release: Sequence[float] | np.ndarray | None = None,
) -> Scenario:
    """Place depots and packages on road nodes (seeded) and bundle a scenario.

    Depots are ``n_depots`` distinct road nodes drawn uniformly; packages are
    ``n_packages`` distinct other road nodes (with repeats only when there are fewer
    nodes than packages). Given ``depot_nodes`` / ``package_nodes`` (and optional
    exact ``package_xy``) replace the draws. A ``pricing`` different from the
    network's recomputes W_i. ``package_release`` gives each package its release
    time (s from the plan's start; :attr:`Scenario.package_release`).
    """
    uav = UavParams() if uav is None else uav
    check_seed(seed)
    k_given = None if depot_nodes is None else len(depot_nodes)
    m_given = None if package_nodes is None else len(package_nodes)
    for field, count, given in (
        ("n_depots", n_depots, k_given),
        ("n_packages", n_packages, m_given),
    ):
        if given is not None and count is not None and count != given:
            nodes_field = "depot_nodes" if field == "n_depots" else "package_nodes"
            raise InvalidScenarioError(
                f"{field}: {count!r} but {nodes_field} has {given}; give one or make them agree"
            )
    check_points(
        k_given if k_given is not None else _integer("n_depots", n_depots, minimum=1),
        m_given if m_given is not None else _integer("n_packages", n_packages, minimum=1),
    )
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
        package_release=None if package_release is None else np.asarray(package_release),
    )
