"""The multimodal traffic network G_T of the paper (Sec. II; Definition in Sec. V).

:class:`MultimodalNetwork` holds the road graph, the interchange points V_I with
their traffic probability alpha_i and expected waiting time W_i (Stage I,
:func:`uavhitch.pricing.waiting_time_seconds`), and the interchange routes. Flight
edges are not stored: any two points are joined by a straight flight of
``distance / UAV speed`` (Definition, cases (i) and (iii)). Ride edges follow
:class:`~uavhitch.network.routes.Route`. The vehicle-only baseline (paper Fig. 8) is
:meth:`MultimodalNetwork.road_times`.
"""

from __future__ import annotations

import logging
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from uavhitch.errors import InvalidInputError
from uavhitch.network.cities import CITIES, MAIN_ROAD_CLASSES, City
from uavhitch.network.gtfs import BusPattern, GtfsReport
from uavhitch.network.interchanges import (
    FLOW_VEH_PER_HOUR,
    node_road_class,
    node_xy,
    select_interchanges,
)
from uavhitch.network.projection import parse_crs
from uavhitch.network.roads import RoadGraphReport, prepare_road_graph
from uavhitch.network.routes import (
    Route,
    bus_routes,
    path_from_predecessors,
    road_routes,
    snap_points,
)
from uavhitch.pricing import PricingParams, alpha_from_flow, waiting_time_seconds
from uavhitch.types import BUS_WAITS, BusTimes, BusWait, InterchangeMethod

__all__ = ["MultimodalNetwork", "TransitReport", "build_multimodal_network", "road_csr"]

logger = logging.getLogger(__name__)


def road_csr(graph: nx.MultiDiGraph) -> tuple[csr_matrix, tuple[Hashable, ...]]:
    """CSR matrix of edge travel times (least over parallel edges) and the node order.

    Node order is ``sorted(graph.nodes)`` (by ``str`` when ids are not comparable).
    """
    try:
        nodes = tuple(sorted(graph.nodes))
    except TypeError:
        nodes = tuple(sorted(graph.nodes, key=str))
    index = {node: i for i, node in enumerate(nodes)}
    rows, cols, weights = [], [], []
    for u, v, data in graph.edges(data=True):
        rows.append(index[u])
        cols.append(index[v])
        weights.append(float(data["travel_time"]))
    r = np.array(rows, dtype=np.int64)
    c = np.array(cols, dtype=np.int64)
    w = np.array(weights, dtype=np.float64)
    order = np.lexsort((w, c, r))
    r, c, w = r[order], c[order], w[order]
    first = np.ones(r.size, dtype=bool)
    first[1:] = (r[1:] != r[:-1]) | (c[1:] != c[:-1])  # least weight of each (u, v) first
    n = len(nodes)
    return csr_matrix((w[first], (r[first], c[first])), shape=(n, n)), nodes


@dataclass(frozen=True)
class TransitReport:
    """What :func:`build_multimodal_network` made of a transit feed's patterns."""

    patterns_in: int
    patterns_kept: int
    stops_snapped: int
    stops_far: int  # skipped: farther than max_bus_snap_m from every road node
    far_examples: tuple[str, ...]
    patterns_too_few_stops: int  # skipped: < 2 stops near a road
    max_bus_snap_m: float
    wait_model: str  # "timetable" or "stage1"
    gtfs: GtfsReport | None = None

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready dict (the GTFS reader's report under ``"gtfs"``)."""
        return {
            "patterns_in": self.patterns_in,
            "patterns_kept": self.patterns_kept,
            "stops_snapped": self.stops_snapped,
            "stops_far_skipped": self.stops_far,
            "far_stop_examples": list(self.far_examples),
            "patterns_too_few_stops": self.patterns_too_few_stops,
            "max_bus_snap_m": self.max_bus_snap_m,
            "wait_model": self.wait_model,
            "gtfs": self.gtfs.to_dict() if self.gtfs is not None else None,
        }


@dataclass(frozen=True, eq=False)
class MultimodalNetwork:
    """Road graph + interchanges (alpha_i, W_i) + interchange routes.

    Attributes
    ----------
    city
        Name of the city or graph file.
    road
        Validated road graph (largest strongly connected part).
    interchange_nodes
        Road node id of each interchange ``i0..``.
    interchange_xy
        ``(I, 2)`` metres.
    alpha
        ``(I,)`` per-slot probability that a suitable vehicle passes.
    wait
        ``(I,)`` W_i in seconds (Stage I).
    routes
        Interchange routes (road and bus).
    pricing
        The Stage I parameters that gave ``wait``.
    interchange_class
        Road class each interchange's alpha came from (``"given"`` for user alphas).
    road_report
        What validation kept of an input graph (``None`` for bundled cities, which
        are stored already reduced to their largest strong part).
    options
        How the network was built (source and options; written to scenario files by
        :func:`uavhitch.scenario.save_scenario`).
    n_sampled
        How many of the interchanges were sampled or given (the first ones); the rest
        were added at transit stops (``None``: all sampled or given).
    transit
        What became of the transit feed's stops and patterns (``None``: no feed).
    """

    city: str
    road: nx.MultiDiGraph
    interchange_nodes: tuple
    interchange_xy: np.ndarray
    alpha: np.ndarray
    wait: np.ndarray
    routes: tuple[Route, ...]
    pricing: PricingParams = field(default_factory=PricingParams)
    interchange_class: tuple[str, ...] = ()
    options: Mapping[str, object] = field(default_factory=dict)
    road_report: RoadGraphReport | None = None
    n_sampled: int | None = None
    transit: TransitReport | None = None
    #: ``(road, csr, node_order)`` of :func:`road_csr`, kept so that a copy made by
    #: ``dataclasses.replace`` with the same ``road`` object does not rebuild the matrix
    #: (about 0.2 s on ``coquimbo-full``); rebuilt whenever ``road`` is another object.
    _road_matrix: tuple[nx.MultiDiGraph, csr_matrix, tuple] | None = field(default=None, repr=False)
    _csr: csr_matrix = field(init=False, repr=False)
    _nodes: tuple = field(init=False, repr=False)
    _index: dict = field(init=False, repr=False)

    def __post_init__(self) -> None:
        count = len(self.interchange_nodes)
        problems = []
        for name in ("interchange_xy", "alpha", "wait"):
            object.__setattr__(self, name, np.array(getattr(self, name), dtype=np.float64))
        if self.interchange_xy.shape != (count, 2):
            problems.append(f"interchange_xy: shape {self.interchange_xy.shape} != ({count}, 2)")
        if self.alpha.shape != (count,) or np.any(~(self.alpha > 0)) or np.any(self.alpha > 1):
            problems.append("alpha: need one value in (0, 1] per interchange")
        if self.wait.shape != (count,) or np.any(~np.isfinite(self.wait)) or np.any(self.wait < 0):
            problems.append("wait: need one finite value >= 0 per interchange")
        if len(set(self.interchange_nodes)) != count:
            problems.append("interchange_nodes: repeated road node")
        missing = [n for n in self.interchange_nodes if n not in self.road]
        if missing:
            problems.append(f"interchange_nodes: not road nodes: {missing[:3]}")
        for route in self.routes:
            if any(s >= count for s in route.stops):
                problems.append(f"routes: {route.id} names an interchange >= {count}")
        if len({r.id for r in self.routes}) != len(self.routes):
            problems.append("routes: repeated route id")
        if self.interchange_class and len(self.interchange_class) != count:
            problems.append("interchange_class: one per interchange")
        if problems:
            raise InvalidInputError("invalid multimodal network: " + "; ".join(problems))
        for name in ("interchange_xy", "alpha", "wait"):
            getattr(self, name).setflags(write=False)
        known = self._road_matrix
        if known is not None and known[0] is self.road:
            csr, nodes = known[1], known[2]
        else:
            csr, nodes = road_csr(self.road)
            object.__setattr__(self, "_road_matrix", (self.road, csr, nodes))
        object.__setattr__(self, "_csr", csr)
        object.__setattr__(self, "_nodes", nodes)
        object.__setattr__(self, "_index", {n: i for i, n in enumerate(nodes)})

    @property
    def n_interchanges(self) -> int:
        """I, the number of interchanges."""
        return len(self.interchange_nodes)

    @property
    def csr(self) -> csr_matrix:
        """Road travel-time CSR matrix (rows/cols in :attr:`node_order`)."""
        return self._csr

    @property
    def node_order(self) -> tuple:
        """Road node ids in CSR index order."""
        return self._nodes

    def node_index(self, nodes: Sequence[Hashable]) -> np.ndarray:
        """CSR indices of road node ids (InvalidInputError names unknown ids)."""
        unknown = [n for n in nodes if n not in self._index]
        if unknown:
            raise InvalidInputError(f"not road nodes of {self.city}: {unknown[:5]}")
        return np.array([self._index[n] for n in nodes], dtype=np.int64)

    def node_xy(self, nodes: Sequence[Hashable]) -> np.ndarray:
        """``(len(nodes), 2)`` coordinates of road nodes (m)."""
        self.node_index(nodes)
        return node_xy(self.road, list(nodes))

    def road_times(self, sources: Sequence[Hashable], targets: Sequence[Hashable]) -> np.ndarray:
        """Vehicle-only shortest road times (s), shape ``(len(sources), len(targets))``.

        One scipy ``dijkstra`` from the distinct sources only (never all pairs);
        unreachable pairs are ``inf`` (impossible inside one strong component).
        """
        src = self.node_index(sources)
        dst = self.node_index(targets)
        if src.size == 0 or dst.size == 0:
            return np.zeros((src.size, dst.size), dtype=np.float64)
        unique, inverse = np.unique(src, return_inverse=True)
        dist = dijkstra(self._csr, directed=True, indices=unique)
        return np.asarray(dist[np.ix_(inverse.ravel(), dst)], dtype=np.float64)

    def road_path(self, source: Hashable, target: Hashable) -> tuple[list[Hashable], float]:
        """Shortest road path (node ids) and its travel time (s)."""
        s, t = (int(i) for i in self.node_index([source, target]))
        dist, pred = dijkstra(self._csr, directed=True, indices=s, return_predecessors=True)
        path = path_from_predecessors(pred, s, t)
        return [self._nodes[i] for i in path], float(dist[t])

    def ride_edges(self) -> list[tuple[int, int, float, str]]:
        """Every ride edge ``(i, k, passage time W_i + road time, route id)``."""
        return [(a, b, t, r.id) for r in self.routes for a, b, t in r.ride_edges(self.wait)]

    def bbox_lonlat(self) -> tuple[float, float, float, float] | None:
        """``(min lon, min lat, max lon, max lat)`` of the road nodes, if they carry lon/lat."""
        data = self.road.nodes(data=True)
        try:
            lon = np.array([d["lon"] for _, d in data], dtype=np.float64)
            lat = np.array([d["lat"] for _, d in data], dtype=np.float64)
        except KeyError:
            return None
        return (float(lon.min()), float(lat.min()), float(lon.max()), float(lat.max()))

    def _timetable_waits(self) -> list[np.ndarray]:
        return [r.stop_wait for r in self.routes if r.stop_wait is not None]

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready summary (nodes, edges, interchanges, routes, waits...)."""
        bbox = self.bbox_lonlat()
        stops = [len(r.stops) for r in self.routes]
        sampled = self.n_interchanges if self.n_sampled is None else self.n_sampled
        return {
            "city": self.city,
            "nodes": self.road.number_of_nodes(),
            "edges": self.road.number_of_edges(),
            "interchanges": self.n_interchanges,
            "routes": len(self.routes),
            "bus_routes": sum(r.kind == "bus" for r in self.routes),
            "mean_stops_per_route": float(np.mean(stops)) if stops else 0.0,
            "ride_edges": sum(s * (s - 1) // 2 for s in stops),
            "bbox_lonlat": list(bbox) if bbox else None,
            "mean_alpha": float(np.mean(self.alpha)) if self.alpha.size else 0.0,
            "mean_wait_s": float(np.mean(self.wait)) if self.wait.size else 0.0,
            "wait_model": self.pricing.wait_model,
            "nodes_dropped": self.road_report.nodes_dropped if self.road_report else 0,
            "interchanges_sampled": sampled,
            "interchanges_from_stops": self.n_interchanges - sampled,
            "scheduled_routes": sum(r.scheduled for r in self.routes),
            "mean_timetable_wait_s": (
                float(np.mean(np.concatenate(timed)))
                if (timed := self._timetable_waits())
                else None
            ),
            "crs_conversion": self.road_report.crs_conversion if self.road_report else None,
            "speeds_imputed": self.road_report.speeds_imputed if self.road_report else 0,
            "transit": self.transit.to_dict() if self.transit is not None else None,
        }

    def summary(self) -> str:
        """Readable lines: road graph, interchanges, transit, routes, waits (``to_dict``)."""
        s: dict[str, Any] = self.to_dict()
        lines: list[str] = []
        bbox = self.bbox_lonlat()
        lines.append(f"city          {s['city']}")
        dropped = s["nodes_dropped"]
        note = f" ({dropped} nodes outside the largest strong part dropped)" if dropped else ""
        lines.append(f"road graph    {s['nodes']} nodes, {s['edges']} edges{note}")
        if bbox:
            lines.append(f"bbox lon/lat  {bbox[0]:.4f} {bbox[1]:.4f} {bbox[2]:.4f} {bbox[3]:.4f}")
        if s["crs_conversion"]:
            lines.append(f"crs           {s['crs_conversion']}")
        if s["speeds_imputed"]:
            speed = self.road_report.imputed_speed_kph if self.road_report else None
            lines.append(
                f"speeds        {s['speeds_imputed']} edges of no known class got {speed:.1f} km/h"
            )
        lines.append(
            f"interchanges  {s['interchanges']}: {s['interchanges_sampled']} "
            f"sampled or given, {s['interchanges_from_stops']} at transit stops"
        )
        transit = self.transit
        if transit is not None:
            if transit.gtfs is not None:
                lines.append(f"gtfs          {transit.gtfs.summary()}")
            far = (
                f", {transit.stops_far} far from every road skipped (> {transit.max_bus_snap_m:g} m"
                f", e.g. {', '.join(transit.far_examples)})"
                if transit.stops_far
                else ""
            )
            lines.append(
                f"transit       {transit.patterns_kept} of {transit.patterns_in} patterns, "
                f"{transit.stops_snapped} stops on roads{far}; waits: "
                f"{'timetable' if s['scheduled_routes'] else 'Stage I'}"
            )
        lines.append(
            f"routes        {s['routes']} ({s['bus_routes']} bus), "
            f"{s['mean_stops_per_route']:.1f} stops each, {s['ride_edges']} ride edges"
        )
        lines.append(
            f"waiting       mean W_i {s['mean_wait_s']:.0f} s "
            f"(mean alpha {s['mean_alpha']:.3f}, {s['wait_model']})"
            + (
                f"; scheduled routes: mean {s['mean_timetable_wait_s']:.0f} s from their timetables"
                if s["mean_timetable_wait_s"] is not None
                else ""
            )
        )
        return "\n".join(lines)


def interchange_alpha(
    graph: nx.MultiDiGraph,
    nodes: Sequence[Hashable],
    *,
    vehicle_share: float,
    slot_seconds: float,
) -> tuple[np.ndarray, tuple[str, ...]]:
    """alpha_i from the busiest road class at each node (:data:`FLOW_VEH_PER_HOUR`)."""
    classes = tuple(node_road_class(graph, n) for n in nodes)
    flows = np.array([FLOW_VEH_PER_HOUR[c] for c in classes], dtype=np.float64)
    alpha = np.asarray(
        alpha_from_flow(flows, share=vehicle_share, slot_seconds=slot_seconds), dtype=np.float64
    )
    return alpha, classes


def build_multimodal_network(
    road: nx.MultiDiGraph | City,
    *,
    city: str | None = None,
    n_interchanges: int = 60,
    interchange_nodes: Sequence[Hashable] | None = None,
    interchange_method: InterchangeMethod = "farthest",
    interchange_classes: Sequence[str] | None = MAIN_ROAD_CLASSES,
    alpha: Sequence[float] | None = None,
    vehicle_share: float = 0.05,
    n_routes: int = 60,
    min_waypoints: int = 3,
    max_waypoints: int = 6,
    snap_m: float = 0.0,
    bus: bool = True,
    bus_patterns: Sequence[BusPattern] | None = None,
    bus_times: BusTimes = "road",
    bus_wait: BusWait = "timetable",
    gtfs_window: tuple[float, float] | None = None,
    gtfs_report: GtfsReport | None = None,
    max_bus_snap_m: float = 500.0,
    seed: int = 0,
    pricing: PricingParams | None = None,
) -> MultimodalNetwork:
    """Build the multimodal network on a road graph or bundled city.

    Parameters
    ----------
    road
        A road graph (validated and reduced to its largest strong part here) or a
        :class:`~uavhitch.network.cities.City` (which brings its bus patterns).
    city
        Name stored in the network (default: the City's name or ``graph.graph["name"]``).
    n_interchanges
        Interchanges spread over the city by :func:`select_interchanges` (ignored when
        ``interchange_nodes`` is given). Bus-stop interchanges come on top.
    interchange_nodes
        Road node ids to use as the (non-bus) interchanges instead.
    interchange_method
        ``"farthest"`` or ``"kmeans++"``.
    interchange_classes
        Spread interchanges over nodes of these road classes only (default the main
        roads, motorway..tertiary, where vehicles pass often); ``None``: all nodes.
    alpha
        Per-interchange alphas for ``interchange_nodes`` (default: from road class,
        ``vehicle_share`` of the class flow; see
        :mod:`uavhitch.network.interchanges`). Bus-stop interchanges always use the
        road-class rule.
    n_routes
        L generated road routes ``r0..`` (:func:`~uavhitch.network.routes.road_routes`).
    min_waypoints, max_waypoints, snap_m
        Route generation options.
    bus
        Add the bus routes of ``bus_patterns`` (or of the City): each stop snaps to
        its nearest road node, which becomes an interchange. Without patterns (a
        city with no GTFS feed, such as ``"helsinki"``, or a plain graph) there are
        no bus routes (logged), not an error.
    bus_times
        ``"road"`` (shortest road times between stops) or ``"gtfs"`` (schedule).
    bus_wait
        ``"timetable"``: a pattern with departures is a scheduled route whose waits
        come from its timetable (:mod:`uavhitch.network.timetable`); ``"stage1"``:
        every route waits W_i of Stage I.
    gtfs_window
        The service window of the patterns' departures (seconds after midnight; the
        plan clock's 0 is its start). ``None``: the whole day, 00:00-24:00.
    gtfs_report
        What the GTFS reader kept (stored in :attr:`MultimodalNetwork.transit`).
    max_bus_snap_m
        A transit stop farther than this from every road node is skipped (counted,
        logged and reported in :attr:`MultimodalNetwork.transit`).
    seed
        Seeds interchange choice and route generation.
    pricing
        Stage I parameters for W_i (default ``PricingParams()``).
    """
    pricing = PricingParams() if pricing is None else pricing
    if isinstance(road, City):
        name = city or road.name
        patterns = tuple(road.bus_patterns) if bus_patterns is None else tuple(bus_patterns)
        graph = road.road
        report: RoadGraphReport | None = None
    else:
        graph, report = prepare_road_graph(road)
        if report.nodes_dropped:
            logger.info(
                "road graph: %d node(s) outside the largest strong part dropped",
                report.nodes_dropped,
            )
        name = city or str(graph.graph.get("name", "road graph"))
        patterns = tuple(bus_patterns or ())
    if not 0 < vehicle_share <= 1:
        raise InvalidInputError(f"vehicle_share must be in (0, 1], got {vehicle_share}")
    if bus_wait not in BUS_WAITS:
        raise InvalidInputError(f"bus_wait must be 'timetable' or 'stage1', got {bus_wait!r}")
    if not (np.isfinite(max_bus_snap_m) and max_bus_snap_m > 0):
        raise InvalidInputError(f"max_bus_snap_m must be > 0, got {max_bus_snap_m!r}")
    if interchange_nodes is None:
        chosen = list(
            select_interchanges(
                graph,
                n_interchanges,
                seed=seed,
                method=interchange_method,
                classes=interchange_classes,
            )
        )
    else:
        chosen = list(interchange_nodes)
        unknown = [n for n in chosen if n not in graph]
        if unknown:
            raise InvalidInputError(f"interchange_nodes: not road nodes: {unknown[:5]}")
        if len(set(chosen)) != len(chosen):
            raise InvalidInputError("interchange_nodes: a node is given twice")
        if not chosen:
            raise InvalidInputError("interchange_nodes: empty")
    if alpha is not None:
        if interchange_nodes is None:
            raise InvalidInputError("alpha may only be given together with interchange_nodes")
        given = np.asarray(alpha, dtype=np.float64)
        if given.shape != (len(chosen),) or np.any(~(given > 0)) or np.any(given > 1):
            raise InvalidInputError(f"alpha: need {len(chosen)} values in (0, 1]")
        alphas = given
        classes = tuple("given" for _ in chosen)
    else:
        alphas, classes = interchange_alpha(
            graph, chosen, vehicle_share=vehicle_share, slot_seconds=pricing.slot_seconds
        )
    csr, nodes = road_csr(graph)
    index = {n: i for i, n in enumerate(nodes)}
    xy_all = node_xy(graph, list(nodes))

    n_sampled = len(chosen)
    stop_indices: list[np.ndarray] = []
    transit: TransitReport | None = None
    if bus and not patterns:
        logger.info("%s has no bus patterns: no bus routes", name)
    if bus and patterns:
        projection = parse_crs(graph.graph.get("crs"))
        if projection is None:
            raise InvalidInputError(
                "bus stops are lon/lat but the road graph has no UTM 'crs' (or lon/lat node "
                "positions) to place them; pass bus=False"
            )
        extra: list[Hashable] = []
        kept_patterns: list[BusPattern] = []
        far_stops: dict[str, float] = {}
        snapped: set[str] = set()
        short = 0
        for pattern in patterns:
            x, y = projection.forward(pattern.lon, pattern.lat)
            idx, dist = snap_points(xy_all, np.column_stack([x, y]))
            near = np.flatnonzero(dist <= max_bus_snap_m)
            for i in np.flatnonzero(dist > max_bus_snap_m).tolist():
                far_stops[pattern.stop_ids[i]] = float(dist[i])
            snapped.update(pattern.stop_ids[i] for i in near.tolist())
            if near.size < 2:
                short += 1
                continue
            if near.size < idx.size:
                pattern = pattern.subset(near.tolist())
                idx, dist = idx[near], dist[near]
            logger.info(
                "bus %s: %d stops snapped, median %.0f m, max %.0f m",
                pattern.id,
                idx.size,
                float(np.median(dist)),
                float(dist.max()),
            )
            kept_patterns.append(pattern)
            stop_indices.append(idx)
            extra.extend(
                nodes[i] for i in idx.tolist() if nodes[i] not in chosen and nodes[i] not in extra
            )
        if far_stops:
            examples = sorted(far_stops, key=lambda s: (-far_stops[s], s))[:3]
            logger.warning(
                "%d transit stop(s) farther than max_bus_snap_m=%g m from every road node "
                "skipped (e.g. %s); %d pattern(s) left with < 2 stops skipped",
                len(far_stops),
                max_bus_snap_m,
                ", ".join(f"{s} {far_stops[s]:.0f} m" for s in examples),
                short,
            )
        if not kept_patterns:
            logger.warning("no transit pattern has 2 stops within %g m of a road", max_bus_snap_m)
        patterns = tuple(kept_patterns)
        if extra:
            bus_alpha, bus_classes = interchange_alpha(
                graph, extra, vehicle_share=vehicle_share, slot_seconds=pricing.slot_seconds
            )
            chosen.extend(extra)
            alphas = np.concatenate([alphas, bus_alpha])
            classes = classes + bus_classes
        transit = TransitReport(
            patterns_in=len(patterns) + short,
            patterns_kept=len(kept_patterns),
            stops_snapped=len(snapped),
            stops_far=len(far_stops),
            far_examples=tuple(sorted(far_stops, key=lambda s: (-far_stops[s], s))[:3]),
            patterns_too_few_stops=short,
            max_bus_snap_m=float(max_bus_snap_m),
            wait_model="timetable" if bus_wait == "timetable" else "stage1",
            gtfs=gtfs_report,
        )
    interchange_index = np.array([index[n] for n in chosen], dtype=np.int64)
    routes = road_routes(
        csr,
        xy_all,
        interchange_index,
        n_routes,
        seed=seed,
        min_waypoints=min_waypoints,
        max_waypoints=max_waypoints,
        snap_m=snap_m,
    )
    if stop_indices:
        of_index = {int(i): k for k, i in enumerate(interchange_index.tolist())}
        window = None
        if bus_wait == "timetable":
            window = gtfs_window if gtfs_window is not None else (0.0, 86400.0)
            if not any(p.departures_s for p in patterns):
                logger.info("the bus patterns carry no timetable: their waits come from Stage I")
        routes = routes + bus_routes(
            csr, patterns, stop_indices, of_index, times=bus_times, window=window
        )
    wait = np.asarray(waiting_time_seconds(alphas, pricing), dtype=np.float64)
    # how it was built, in the terms of a scenario file (uavhitch.scenario.save_scenario)
    options: dict[str, object] = {}
    if isinstance(road, City) and road.name in CITIES and bus_patterns is None:
        options["city"] = road.name
    if interchange_nodes is None:
        options["n_interchanges"] = n_interchanges
    else:
        options["interchange_nodes"] = list(interchange_nodes)
    options.update(
        n_routes=n_routes,
        seed=seed,
        bus=bus,
        bus_times=bus_times,
        bus_wait=bus_wait,
        vehicle_share=vehicle_share,
        max_bus_snap_m=max_bus_snap_m,
    )
    not_in_files = [
        name
        for name, value, default in (
            ("interchange_method", interchange_method, "farthest"),
            ("interchange_classes", interchange_classes, MAIN_ROAD_CLASSES),
            ("alpha", alpha, None),
            ("min_waypoints", min_waypoints, 3),
            ("max_waypoints", max_waypoints, 6),
            ("snap_m", snap_m, 0.0),
        )
        if value != default and not (value is None and default is None)
    ]
    if bus and bus_patterns is not None and patterns:
        not_in_files.append("bus_patterns (give the feed as a file: gtfs=...)")
    if not_in_files:
        options["not_in_files"] = not_in_files
    return MultimodalNetwork(
        city=name,
        road=graph,
        interchange_nodes=tuple(chosen),
        interchange_xy=xy_all[interchange_index],
        alpha=alphas,
        wait=wait,
        routes=routes,
        pricing=pricing,
        interchange_class=classes,
        road_report=report,
        options=options,
        n_sampled=n_sampled,
        transit=transit,
        _road_matrix=(graph, csr, nodes),
    )
