"""Put a plan on the map: its CRS, lon/lat, original road-node ids and road paths.

A plan's coordinates are projected metres. :func:`add_geometry` adds what tools
outside uavhitch need, from the scenario the plan was made for, as the optional
fields of the ``uavhitch-plan`` format (``docs/plan-format.md``):

* ``crs`` — the CRS of ``x``/``y`` (``"EPSG:32719"`` for Coquimbo);
* every node's ``lon``/``lat`` (WGS 84, the inverse of the plan's UTM projection,
  :mod:`uavhitch.network.projection`) and ``road_node``, the original id of the road
  node it lies at or snapped to (an OpenStreetMap node id where the road graph came
  from OSM: Helsinki, OSM XML files, OSMnx GraphML);
* ``road`` — the road network (nodes with x/y/lon/lat, edges with length and the
  least travel time), so that a viewer or a GIS draws the roads from the plan alone;
* each route's ``path`` (the vehicle's road path through its stops: the shortest road
  path by travel time between consecutive stops, as the routes are built) with the
  position of each stop, and ``timing``: ``"road"`` when the timetable equals the road
  travel times along that path, ``"given"`` otherwise (a GTFS schedule);
* each ride's ``path``: the slice of its route's path from boarding to alighting.

lon/lat are written only when the CRS is a WGS 84 UTM zone (the projections uavhitch
makes and reads); a plan in another CRS keeps ``crs`` and the road ids and paths.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
from collections.abc import Hashable, Sequence
from typing import Any

import numpy as np
from scipy.sparse.csgraph import dijkstra

from uavhitch.errors import InvalidInputError
from uavhitch.network.projection import parse_crs
from uavhitch.network.routes import path_from_predecessors
from uavhitch.plan import Plan, PlanNode, PlanRoad, PlanRoute, RideLeg

__all__ = ["add_geometry", "carry_geometry", "road_id_kind", "without_geometry"]

logger = logging.getLogger(__name__)

#: What the node ids of each bundled city are.
_CITY_ID_KIND = {"coquimbo": "aequilibrae", "coquimbo-full": "aequilibrae", "helsinki": "osm"}
#: Relative agreement of a route's hop times with the road times for ``timing = "road"``.
_TIMING_RTOL = 1e-9


def road_id_kind(network: Any) -> str:
    """What the road node ids of a multimodal network are: ``osm``, ``aequilibrae``, ``graph``.

    Bundled cities know theirs; an OSM XML file has OSM node ids; a GraphML file written
    by OSMnx (graph attribute ``created_with`` starting with ``OSMnx``) too. Anything
    else is ``"graph"``: the ids of the user's own graph.
    """
    options = getattr(network, "options", {}) or {}
    if "osm" in options:
        return "osm"
    if "graphml" in options:
        made_by = str(network.road.graph.get("created_with", ""))
        return "osm" if made_by.lower().startswith("osmnx") else "graph"
    city = options.get("city", getattr(network, "city", None))
    return _CITY_ID_KIND.get(str(city), "graph")


def add_geometry(plan: Plan, scenario: Any) -> Plan:
    """The plan with its CRS, lon/lat, road ids, road network and road paths filled in.

    Parameters
    ----------
    plan
        A plan made for ``scenario`` (node ids ``d{k}``, ``g{k}``, ``i{k}`` index the
        scenario's depots, packages and the network's interchanges; route ids are the
        network's), as :func:`uavhitch.solver.solve` returns it.
    scenario
        The :class:`uavhitch.scenario.Scenario`.

    Returns
    -------
    Plan
        A new plan; times, legs and metrics are unchanged.

    Raises
    ------
    InvalidInputError
        When a plan node or route is not in the scenario (the plan was made for
        another one).
    """
    network = scenario.network
    graph = network.road
    projection = parse_crs(graph.graph.get("crs"))
    raw_crs = graph.graph.get("crs")
    crs = projection.epsg if projection is not None else (str(raw_crs) if raw_crs else None)

    # ---- the road network, in CSR order
    order: tuple[Hashable, ...] = network.node_order
    index = {n: i for i, n in enumerate(order)}
    xy = np.array([[graph.nodes[n]["x"], graph.nodes[n]["y"]] for n in order], dtype=np.float64)
    lon = lat = None
    if projection is not None:
        lon_a, lat_a = projection.inverse(xy[:, 0], xy[:, 1])
        lon, lat = tuple(lon_a.tolist()), tuple(lat_a.tolist())
    csr = network.csr.tocoo()
    best: dict[tuple[int, int], tuple[float, float]] = {}
    for u, v, data in graph.edges(data=True):
        key = (index[u], index[v])
        value = (float(data["travel_time"]), float(data["length"]))
        if key not in best or value < best[key]:
            best[key] = value
    if len(best) != csr.nnz:  # the CSR keeps exactly one entry per (u, v)
        raise InvalidInputError("road graph and its travel-time matrix disagree")
    edges = sorted(best.items())
    ids = tuple(str(n) for n in order)
    road = PlanRoad(
        id_kind=road_id_kind(network),
        ids=ids,
        x=tuple(xy[:, 0].tolist()),
        y=tuple(xy[:, 1].tolist()),
        lon=lon,
        lat=lat,
        u=tuple(k[0] for k, _ in edges),
        v=tuple(k[1] for k, _ in edges),
        length=tuple(val[1] for _, val in edges),
        travel_time=tuple(val[0] for _, val in edges),
    )

    # ---- nodes: lon/lat and road ids
    road_of: dict[str, Hashable] = {}
    for prefix, nodes in (
        ("d", scenario.depot_nodes),
        ("g", scenario.package_nodes),
        ("i", network.interchange_nodes),
    ):
        for k, node in enumerate(nodes):
            road_of[f"{prefix}{k}"] = node
    unknown = [nid for nid in plan.nodes if nid not in road_of]
    if unknown:
        raise InvalidInputError(f"plan nodes not in the scenario: {unknown[:5]}")
    nids = list(plan.nodes)
    nxy = np.array([[plan.nodes[n].x, plan.nodes[n].y] for n in nids], dtype=np.float64)
    if projection is not None and nids:
        nlon, nlat = projection.inverse(nxy[:, 0], nxy[:, 1])
        lonlat: list[tuple[float | None, float | None]] = list(
            zip(nlon.tolist(), nlat.tolist(), strict=True)
        )
    else:
        lonlat = [(None, None)] * len(nids)
    # PlanNode(**fields) rather than replace(): one call per package, every field kept
    nodes_out = {
        nid: PlanNode(
            **{**vars(plan.nodes[nid]), "lon": lo, "lat": la, "road_node": str(road_of[nid])}
        )
        for nid, (lo, la) in zip(nids, lonlat, strict=True)
    }

    # ---- route paths
    by_id = {r.id: r for r in network.routes}
    missing = [rid for rid in plan.routes if rid not in by_id]
    if missing:
        raise InvalidInputError(f"plan routes not in the scenario's network: {missing[:5]}")
    stop_nodes, dist, pred = _stop_trees(network, [by_id[rid] for rid in plan.routes], index)
    row = {n: k for k, n in enumerate(stop_nodes)}
    routes_out: dict[str, PlanRoute] = {}
    for rid, route in plan.routes.items():
        path, positions, road_time = _route_path(
            [index[network.interchange_nodes[s]] for s in by_id[rid].stops], dist, pred, row
        )
        hops = np.diff(np.asarray(route.times, dtype=np.float64))
        agree = bool(
            np.all(np.abs(hops - road_time) <= _TIMING_RTOL * np.maximum(1.0, np.abs(road_time)))
        )
        routes_out[rid] = dataclasses.replace(
            route,
            path=tuple(ids[i] for i in path),
            path_stops=tuple(positions),
            timing="road" if agree else "given",
        )

    # ---- ride paths
    # only subtasks with a ride change; the others (most, at scale) are kept as they are
    uavs = []
    for u in plan.uavs:
        subtasks = list(u.subtasks)
        changed = False
        for k, s in enumerate(subtasks):
            if any(type(leg) is RideLeg for leg in s.legs):
                legs = tuple(
                    _ride_with_path(leg, routes_out[leg.route]) if type(leg) is RideLeg else leg
                    for leg in s.legs
                )
                subtasks[k] = dataclasses.replace(s, legs=legs)
                changed = True
        uavs.append(dataclasses.replace(u, subtasks=tuple(subtasks)) if changed else u)
    logger.debug("geometry: %d road nodes, %d edges, crs %s", len(ids), len(edges), crs)
    return dataclasses.replace(
        plan, crs=crs, road=road, nodes=nodes_out, routes=routes_out, uavs=tuple(uavs)
    )


def _stop_trees(
    network: Any, routes: Sequence[Any], index: dict[Hashable, int]
) -> tuple[list[int], np.ndarray, np.ndarray]:
    """Shortest-path trees (distances, predecessors) from every stop that starts a hop.

    Each tree is grown only as far as that stop's longest hop needs: a route's hop
    times are its road times (``timing = "road"``), so a Dijkstra limited to the
    longest hop from the stop reaches every next stop. Where a hop's road time is
    longer (a timetable's ``"given"`` times), the stop's tree is grown in full.
    Returns the stops (CSR indices, sorted; every stop of ``routes``, so that
    :func:`_route_path` finds a row for each) and the ``(stops, nodes)`` arrays.
    """
    interchange = network.interchange_nodes
    reach: dict[int, float] = {}
    for route in routes:
        stops = [index[interchange[s]] for s in route.stops]
        hops = np.diff(np.asarray(route.times, dtype=np.float64))
        for k, a in enumerate(stops):
            need = float(hops[k]) if k < hops.size else 0.0
            reach[a] = max(reach.get(a, 0.0), need)
    stop_nodes = sorted(reach)
    row = {a: r for r, a in enumerate(stop_nodes)}
    n = len(network.node_order)
    dist = np.full((len(stop_nodes), n), np.inf)
    pred = np.full((len(stop_nodes), n), -9999, dtype=np.int32)
    for r, a in enumerate(stop_nodes):
        # the margin keeps a hop whose time is its road time inside the limit
        limit = reach[a] * (1.0 + 1e-9) + 1e-6
        d, p = dijkstra(
            network.csr, directed=True, indices=a, return_predecessors=True, limit=limit
        )
        dist[r], pred[r] = d, p
    for route in routes:  # hops longer than their road time allowed: full trees
        stops = [index[interchange[s]] for s in route.stops]
        for a, b in itertools.pairwise(stops):
            r = row[a]
            if not np.isfinite(dist[r, b]):
                dist[r], pred[r] = dijkstra(
                    network.csr, directed=True, indices=a, return_predecessors=True
                )
    return stop_nodes, dist, pred


def _route_path(
    stops: Sequence[int], dist: np.ndarray, pred: np.ndarray, row: dict[int, int]
) -> tuple[list[int], list[int], np.ndarray]:
    """Road path (node indices) through ``stops``, each stop's position, hop road times."""
    path = [stops[0]]
    positions = [0]
    times = []
    for a, b in itertools.pairwise(stops):
        r = row[a]
        hop = path_from_predecessors(pred[r], a, b)
        path.extend(hop[1:])
        positions.append(len(path) - 1)
        times.append(float(dist[r, b]))
    return path, positions, np.asarray(times, dtype=np.float64)


def _ride_with_path(leg: RideLeg, route: PlanRoute) -> RideLeg:
    if route.path is None or route.path_stops is None:
        return leg
    p = route.stops.index(leg.from_)
    q = route.stops.index(leg.to)
    return dataclasses.replace(leg, path=route.path[route.path_stops[p] : route.path_stops[q] + 1])


def without_geometry(plan: Plan) -> Plan:
    """The plan without its optional geometry: exactly the fields of format version 1.

    The inverse of :func:`add_geometry` (``without_geometry(add_geometry(p, s)) == p``).
    """
    nodes = {
        k: dataclasses.replace(n, lon=None, lat=None, road_node=None) for k, n in plan.nodes.items()
    }
    routes = {
        k: dataclasses.replace(r, path=None, path_stops=None, timing=None)
        for k, r in plan.routes.items()
    }
    uavs = tuple(
        dataclasses.replace(
            u,
            subtasks=tuple(
                dataclasses.replace(
                    s,
                    legs=tuple(
                        dataclasses.replace(leg, path=None) if isinstance(leg, RideLeg) else leg
                        for leg in s.legs
                    ),
                )
                for s in u.subtasks
            ),
        )
        for u in plan.uavs
    )
    return dataclasses.replace(plan, crs=None, road=None, nodes=nodes, routes=routes, uavs=uavs)


def carry_geometry(source: Plan, plan: Plan) -> Plan:
    """``plan`` (e.g. an executed run of ``source``) with ``source``'s geometry.

    Copies the CRS and the road network, the nodes' lon/lat and road ids and the
    routes' paths (for nodes and routes of the same id), and gives every ride the
    slice of its route's path. A plan without geometry is returned unchanged.
    """
    if source.road is None and source.crs is None:
        return plan
    nodes = {
        k: dataclasses.replace(n, lon=s.lon, lat=s.lat, road_node=s.road_node)
        if (s := source.nodes.get(k)) is not None
        else n
        for k, n in plan.nodes.items()
    }
    routes = {
        k: dataclasses.replace(r, path=sr.path, path_stops=sr.path_stops, timing=sr.timing)
        if (sr := source.routes.get(k)) is not None and sr.stops == r.stops
        else r
        for k, r in plan.routes.items()
    }
    uavs = tuple(
        dataclasses.replace(
            u,
            subtasks=tuple(
                dataclasses.replace(
                    s,
                    legs=tuple(
                        _ride_with_path(leg, routes[leg.route])
                        if isinstance(leg, RideLeg) and leg.route in routes
                        else leg
                        for leg in s.legs
                    ),
                )
                for s in u.subtasks
            ),
        )
        for u in plan.uavs
    )
    return dataclasses.replace(
        plan, crs=source.crs, road=source.road, nodes=nodes, routes=routes, uavs=uavs
    )
