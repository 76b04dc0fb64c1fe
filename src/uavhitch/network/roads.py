"""Road graphs: the attribute contract, its validation, speeds and strong connectivity.

The contract (OSMnx style, see DESIGN.md): a :class:`networkx.MultiDiGraph` (a
:class:`networkx.DiGraph` is accepted and converted) whose nodes carry projected
``x``, ``y`` in metres and whose edges carry ``length`` (m, > 0) and ``travel_time``
(s, > 0) — or ``speed_kph`` (> 0) from which the travel time is derived, or an OSM
``highway`` class whose default speed (:data:`DEFAULT_SPEED_KPH`) is used.
:func:`validate_road_graph` reports every breach at once in one
:class:`~uavhitch.errors.InvalidGraphError`; :func:`prepare_road_graph` validates,
fills travel times and keeps the largest strongly connected part.

Default speeds per road class, used where the data give none (km/h; urban Chile,
close to the medians of the speeds that *are* tagged in the Coquimbo data:
motorway 77, trunk 70, primary/secondary 51, tertiary 50, residential 39):

=================  =====
class              km/h
=================  =====
motorway(_link)     80
trunk(_link)        70
primary(_link)      50
secondary(_link)    50
tertiary(_link)     40
unclassified        40
residential         30
living_street       20
service, road       20
=================  =====
"""

from __future__ import annotations

import ast
import logging
import math
import re
from collections import Counter
from collections.abc import Hashable
from dataclasses import dataclass
from typing import Any, cast

import networkx as nx
import numpy as np

from uavhitch.errors import InvalidGraphError

__all__ = [
    "DEFAULT_SPEED_KPH",
    "FALLBACK_SPEED_KPH",
    "ROAD_CLASS_RANK",
    "RoadGraphReport",
    "highway_class",
    "impute_speeds",
    "largest_strongly_connected",
    "prepare_road_graph",
    "simplify_graph",
    "validate_road_graph",
]

logger = logging.getLogger(__name__)

DEFAULT_SPEED_KPH: dict[str, float] = {
    "motorway": 80.0,
    "trunk": 70.0,
    "primary": 50.0,
    "secondary": 50.0,
    "tertiary": 40.0,
    "unclassified": 40.0,
    "residential": 30.0,
    "living_street": 20.0,
    "service": 20.0,
    "road": 20.0,
}

#: Rank of road classes, major first (used to pick one class for a node or list).
ROAD_CLASS_RANK: dict[str, int] = {name: rank for rank, name in enumerate(DEFAULT_SPEED_KPH)}

_MAX_EXAMPLES = 3


def highway_class(value: object) -> str | None:
    """The base road class of an OSM ``highway`` value (``"primary_link"`` -> ``"primary"``).

    Lists (OSMnx simplification) and their GraphML string form ``"['a', 'b']"`` give
    the most major class among them; unknown classes give ``None``.
    """
    if isinstance(value, str) and value.startswith("["):
        try:
            value = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            return None
    if isinstance(value, list | tuple):
        classes = [c for c in (highway_class(v) for v in value) if c is not None]
        return min(classes, key=ROAD_CLASS_RANK.__getitem__) if classes else None
    if not isinstance(value, str):
        return None
    base = value.removesuffix("_link")
    return base if base in DEFAULT_SPEED_KPH else None


def _number(value: object) -> float | None:
    """A finite-or-not float from an attribute value; ``None`` if not numeric."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int | float | np.integer | np.floating):
        return float(value)
    return None


def _examples(items: list[Any]) -> str:
    shown = ", ".join(repr(i) for i in items[:_MAX_EXAMPLES])
    return shown + (", ..." if len(items) > _MAX_EXAMPLES else "")


#: Largest projected coordinate (m): 10^8 m is 2.5 times the Earth's circumference,
#: beyond any projected CRS; larger values are corrupt or scaled data.
MAX_COORDINATE = 1e8
#: An edge whose length differs from the straight line between its nodes by this
#: factor (either way) is inconsistent with the coordinates by orders of magnitude.
LENGTH_RATIO = 1000.0


def _geometry_problems(
    xy: dict[Hashable, tuple[float, float]], edges: list[tuple[Any, float, float]]
) -> list[str]:
    """Absurd coordinates, all nodes at one point, lengths that contradict the geometry."""
    problems: list[str] = []
    far = [n for n, (x, y) in xy.items() if abs(x) > MAX_COORDINATE or abs(y) > MAX_COORDINATE]
    if far:
        problems.append(
            f"{len(far)} node(s) have absurd coordinates (|x| or |y| > {MAX_COORDINATE:g} m, "
            f"beyond any projected CRS): {_examples(far)}"
        )
        return problems  # distances between them mean nothing
    if len(xy) > 1 and len(set(xy.values())) == 1:
        x, y = next(iter(xy.values()))
        problems.append(
            f"all {len(xy)} nodes lie at one point ({x:g}, {y:g}): the coordinates carry no "
            "geometry (UAV flight distances would all be 0)"
        )
        return problems
    # a loop (u == v) has no straight line; nodes closer than 10 m may carry a curvy road
    long = [e for e, length, d in edges if e[0] != e[1] and length > LENGTH_RATIO * max(d, 10.0)]
    short = [e for e, length, d in edges if d > 1.0 and length * LENGTH_RATIO < d]
    for bad, what in ((long, "longer"), (short, "shorter")):
        if bad:
            problems.append(
                f"{len(bad)} edge(s) have a length more than {LENGTH_RATIO:g} times {what} than "
                f"the straight-line distance between their nodes (coordinates and lengths "
                f"disagree by orders of magnitude): {_examples(bad)}"
            )
    return problems


def validate_road_graph(graph: object) -> None:
    """Check the road-graph contract and report every problem in one error.

    Checks: the type (MultiDiGraph or DiGraph); at least one edge; every node has
    finite numeric ``x`` and ``y`` within ±10^8 m (:data:`MAX_COORDINATE`), not all at
    one point; no edge's ``length`` differs from the straight line between its nodes by
    more than :data:`LENGTH_RATIO` (1000) either way; the coordinates are projected
    metres, not lon/lat
    degrees (a ``crs`` of EPSG:4326, or degree-sized coordinates whose edge lengths are
    >1000 times the coordinate distances); every edge has a finite ``length`` > 0 and a
    finite ``travel_time`` > 0, or a finite ``speed_kph`` > 0, or a known ``highway``
    class.

    Raises
    ------
    InvalidGraphError
        Listing every problem found (counts and up to three examples each).
    """
    if not isinstance(graph, nx.DiGraph):
        raise InvalidGraphError(
            [f"expected a networkx MultiDiGraph or DiGraph, got {type(graph).__name__}"]
        )
    problems: list[str] = []
    if graph.number_of_nodes() == 0:
        raise InvalidGraphError(["graph has no nodes"])
    if graph.number_of_edges() == 0:
        problems.append("graph has no edges")

    missing: dict[str, list[Hashable]] = {"x": [], "y": []}
    not_numeric: list[Hashable] = []
    not_finite: list[Hashable] = []
    xy: dict[Hashable, tuple[float, float]] = {}
    for node, data in graph.nodes(data=True):
        values = []
        for key in ("x", "y"):
            if key not in data:
                missing[key].append(node)
                continue
            number = _number(data[key])
            if number is None:
                not_numeric.append(node)
            elif not math.isfinite(number):
                not_finite.append(node)
            else:
                values.append(number)
        if len(values) == 2:
            xy[node] = (values[0], values[1])
    for key, nodes in missing.items():
        if nodes:
            problems.append(f"{len(nodes)} node(s) lack attribute {key!r}: {_examples(nodes)}")
    if not_numeric:
        problems.append(
            f"{len(not_numeric)} node(s) have non-numeric x/y: {_examples(not_numeric)}"
        )
    if not_finite:
        problems.append(
            f"{len(not_finite)} node(s) have NaN or infinite x/y: {_examples(not_finite)}"
        )

    multi = graph.is_multigraph()
    edges = graph.edges(keys=True, data=True) if multi else graph.edges(data=True)
    no_length: list[Any] = []
    bad_length: list[Any] = []
    no_time: list[Any] = []
    bad_time: list[Any] = []
    bad_speed: list[Any] = []
    ratios: list[float] = []
    ratios_by_edge: list[tuple[Any, float, float]] = []  # (edge, length, distance)
    for edge in edges:
        u, v, data = edge[0], edge[1], edge[-1]
        label = (u, v)
        length = _number(data.get("length")) if "length" in data else None
        if "length" not in data:
            no_length.append(label)
        elif length is None or not math.isfinite(length) or length <= 0:
            bad_length.append((label, data.get("length")))
        elif u in xy and v in xy:
            distance = math.dist(xy[u], xy[v])
            ratios_by_edge.append((label, length, distance))
            if distance > 0:
                ratios.append(length / distance)
        if "travel_time" in data:
            t = _number(data["travel_time"])
            if t is None or not math.isfinite(t) or t <= 0:
                bad_time.append((label, data["travel_time"]))
        elif "speed_kph" in data:
            s = _number(data["speed_kph"])
            if s is None or not math.isfinite(s) or s <= 0:
                bad_speed.append((label, data["speed_kph"]))
        elif highway_class(data.get("highway")) is None:
            no_time.append(label)
    if no_length:
        problems.append(f"{len(no_length)} edge(s) lack attribute 'length': {_examples(no_length)}")
    if bad_length:
        problems.append(
            f"{len(bad_length)} edge(s) have a length that is not a positive finite number "
            f"(edge, value): {_examples(bad_length)}"
        )
    if no_time:
        problems.append(
            f"{len(no_time)} edge(s) have neither 'travel_time', 'speed_kph' nor a known "
            f"'highway' class: {_examples(no_time)}"
        )
    if bad_time:
        problems.append(
            f"{len(bad_time)} edge(s) have a travel_time that is not a positive finite number "
            f"(edge, value): {_examples(bad_time)}"
        )
    if bad_speed:
        problems.append(
            f"{len(bad_speed)} edge(s) have a speed_kph that is not a positive finite number "
            f"(edge, value): {_examples(bad_speed)}"
        )

    problems += _geometry_problems(xy, ratios_by_edge)

    crs = str(graph.graph.get("crs", "")).strip().lower()
    if crs in {"epsg:4326", "wgs84", "+proj=longlat", "+proj=latlong"} or "longlat" in crs:
        problems.append(
            f"graph crs is {graph.graph['crs']!r}: coordinates are lon/lat degrees, "
            "project them to metres first (e.g. osmnx.project_graph)"
        )
    elif xy:
        coords = np.array(list(xy.values()))
        degree_sized = bool(
            np.all(np.abs(coords[:, 0]) <= 180.0) and np.all(np.abs(coords[:, 1]) <= 90.0)
        )
        if degree_sized and ratios and float(np.median(ratios)) > 1000.0:
            problems.append(
                "node x/y look like lon/lat degrees (edge lengths are "
                f"{float(np.median(ratios)):.0f} times the coordinate distances): project "
                "them to metres first"
            )
    if problems:
        raise InvalidGraphError(problems)


@dataclass(frozen=True)
class RoadGraphReport:
    """What :func:`prepare_road_graph` kept, dropped, converted and imputed."""

    nodes_in: int
    edges_in: int
    nodes_kept: int
    edges_kept: int
    crs_conversion: str | None = None  # how x/y were put in metres (None: as given)
    speeds_imputed: int = 0  # edges of no known class without a speed
    imputed_speed_kph: float | None = None  # the speed they got

    @property
    def nodes_dropped(self) -> int:
        """Nodes outside the largest strongly connected part."""
        return self.nodes_in - self.nodes_kept

    @property
    def edges_dropped(self) -> int:
        """Edges outside the largest strongly connected part."""
        return self.edges_in - self.edges_kept


def largest_strongly_connected(graph: nx.MultiDiGraph) -> nx.MultiDiGraph:
    """A copy of the largest strongly connected part (ties: the one with the least node)."""
    components = list(nx.strongly_connected_components(graph))
    order = {node: i for i, node in enumerate(graph.nodes)}
    best = max(components, key=lambda c: (len(c), -min(order[n] for n in c)))
    return graph.subgraph(best).copy()


#: Speed given to edges with no speed and no known class when no other edge has one.
FALLBACK_SPEED_KPH = 30.0


def _speed_from_tags(data: dict) -> float | None:
    """A positive km/h from ``speed_kph`` or an OSM ``maxspeed`` tag (mean of a list)."""
    for key in ("speed_kph", "maxspeed"):
        value = data.get(key)
        if value is None:
            continue
        if isinstance(value, str) and value.startswith("["):
            try:
                value = ast.literal_eval(value)
            except (ValueError, SyntaxError):
                continue
        values = value if isinstance(value, list | tuple) else [value]
        speeds = []
        for item in values:
            number = _number(item)
            if number is None and isinstance(item, str):
                match = re.match(r"\s*(\d+(?:\.\d+)?)\s*(mph)?", item)
                if match:
                    number = float(match.group(1)) * (1.609344 if match.group(2) else 1.0)
            if number is not None and math.isfinite(number) and number > 0:
                speeds.append(number)
        if speeds:
            return float(np.mean(speeds))
        if key == "speed_kph":
            return None  # a bad speed_kph is reported by validation, not replaced
    return None


def impute_speeds(graph: nx.MultiDiGraph) -> tuple[int, float | None, Counter[str]]:
    """Give every edge without ``travel_time`` a ``speed_kph`` (in place).

    In order: its own ``speed_kph``; its OSM ``maxspeed`` (numbers, ``"30 mph"``,
    lists as OSMnx keeps them: their mean); the default of its road class
    (:data:`DEFAULT_SPEED_KPH`); else — a class uavhitch does not know, such as
    ``path`` or ``elevator``, or none — the mean speed of all the other edges (as
    OSMnx's ``add_edge_speeds`` imputes), or :data:`FALLBACK_SPEED_KPH` when no edge
    has one. Edges whose ``speed_kph`` is given but invalid are left for validation.

    Returns
    -------
    count, speed, classes
        How many edges got the mean speed, that speed (km/h), and their classes.
    """
    known: list[float] = []
    unknown: list[dict] = []
    for _, _, data in graph.edges(data=True):
        if "travel_time" in data:
            t, length = _number(data["travel_time"]), _number(data.get("length"))
            if t and length and t > 0 and math.isfinite(t):
                known.append(length / t * 3.6)
            continue
        if "speed_kph" in data and _speed_from_tags({"speed_kph": data["speed_kph"]}) is None:
            continue
        speed = _speed_from_tags(data)
        if speed is None:
            klass = highway_class(data.get("highway"))
            speed = DEFAULT_SPEED_KPH[klass] if klass is not None else None
        if speed is None:
            unknown.append(data)
            continue
        data["speed_kph"] = speed
        known.append(speed)
    if not unknown:
        return 0, None, Counter()
    mean = float(np.mean(known)) if known else FALLBACK_SPEED_KPH
    classes: Counter[str] = Counter()
    for data in unknown:
        data["speed_kph"] = mean
        classes[str(data.get("highway", "no class"))] += 1
    return len(unknown), mean, classes


def prepare_road_graph(graph: object) -> tuple[nx.MultiDiGraph, RoadGraphReport]:
    """Convert a road graph to metres, fill speeds and travel times, keep its largest strong part.

    0. An undirected graph is made directed, every edge both ways.
    1. Coordinates in lon/lat, in another unit or in Web Mercator are put in UTM
       metres (:func:`~uavhitch.network.projection.project_graph_to_metres`; a CRS
       that cannot be converted is an error naming it and the fix).
    2. Edges without ``travel_time`` get a speed (:func:`impute_speeds`); the edges
       that got the mean speed are counted in one warning.
    3. The contract is checked (:func:`validate_road_graph`); ``travel_time`` is
       ``length / (speed_kph / 3.6)`` where missing.
    4. The largest strongly connected part is kept.

    The input is not modified.

    Returns
    -------
    graph, report
        The prepared MultiDiGraph (a copy) and what was done.

    Raises
    ------
    InvalidGraphError
        See :func:`validate_road_graph`.
    """
    if isinstance(graph, nx.Graph) and not graph.is_directed():
        # an undirected street graph (osmnx.convert.to_undirected): every street both ways
        logger.info("road graph is undirected: every edge is driven both ways")
        graph = nx.MultiDiGraph(graph.to_directed())
    if not isinstance(graph, nx.DiGraph):
        validate_road_graph(graph)  # raises: not a graph
    from uavhitch.network.projection import project_graph_to_metres

    source = cast(nx.DiGraph, graph)
    converted, conversion = project_graph_to_metres(source)
    if conversion is not None:
        logger.info("road graph: %s", conversion.describe())
    result = nx.MultiDiGraph(converted)  # copies (and converts a DiGraph)
    count, speed, classes = impute_speeds(result)
    if count:
        shown = ", ".join(f"{name} x{n}" for name, n in classes.most_common(5))
        logger.warning(
            "%d edge(s) have no speed and no known road class (%s): they get %.1f km/h, %s",
            count,
            shown,
            speed,
            "the mean speed of the other edges"
            if speed != FALLBACK_SPEED_KPH
            else "the fallback speed",
        )
    validate_road_graph(result)
    for _, _, data in result.edges(data=True):
        data["length"] = float(data["length"])
        if "travel_time" in data:
            data["travel_time"] = float(data["travel_time"])
            continue
        data["speed_kph"] = float(data["speed_kph"])
        data["travel_time"] = data["length"] / (data["speed_kph"] / 3.6)
    for _, data in result.nodes(data=True):
        data["x"] = float(data["x"])
        data["y"] = float(data["y"])
    kept = largest_strongly_connected(result)
    report = RoadGraphReport(
        nodes_in=result.number_of_nodes(),
        edges_in=result.number_of_edges(),
        nodes_kept=kept.number_of_nodes(),
        edges_kept=kept.number_of_edges(),
        crs_conversion=conversion.describe() if conversion is not None else None,
        speeds_imputed=count,
        imputed_speed_kph=speed,
    )
    if report.nodes_dropped:
        logger.info(
            "kept the largest strongly connected part: %d of %d nodes (%d dropped), %d of %d edges",
            report.nodes_kept,
            report.nodes_in,
            report.nodes_dropped,
            report.edges_kept,
            report.edges_in,
        )
    return kept, report


def _is_endpoint(graph: nx.MultiDiGraph, node: Hashable) -> bool:
    """OSMnx's simplification rule, plus: a change of road class ends a segment."""
    successors = set(graph.successors(node))
    predecessors = set(graph.predecessors(node))
    if node in successors:
        return True
    if not successors or not predecessors:
        return True
    neighbours = successors | predecessors
    degree = graph.in_degree(node) + graph.out_degree(node)
    if not (len(neighbours) == 2 and degree in (2, 4)):
        return True
    classes = {
        data.get("highway")
        for _, _, data in list(graph.in_edges(node, data=True))
        + list(graph.out_edges(node, data=True))
    }
    return len(classes) > 1


def simplify_graph(graph: nx.MultiDiGraph) -> nx.MultiDiGraph:
    """Remove interstitial nodes (OSMnx-style topological simplification).

    A node is kept (an *endpoint*) if it has a self loop, no successor or no
    predecessor, a number of distinct neighbours other than two, a degree other than
    2 or 4, or incident edges of different ``highway`` classes. Every maximal path
    between endpoints through interstitial nodes becomes one edge whose ``length`` and
    ``travel_time`` are the sums along the path and whose ``highway`` is the (common)
    class. A cycle of interstitial nodes keeps its least node as an endpoint.
    """
    endpoints = {n for n in graph.nodes if _is_endpoint(graph, n)}
    result = nx.MultiDiGraph()
    result.graph.update(graph.graph)
    visited_edges: set[tuple[Hashable, Hashable, Any]] = set()

    def walk(start: Hashable, first: Hashable, key: Any) -> None:
        data = graph.edges[start, first, key]
        highway = data.get("highway")
        length = float(data["length"])
        time = float(data["travel_time"])
        visited_edges.add((start, first, key))
        previous, node = start, first
        while node not in endpoints:
            # interstitial: its one onward neighbour is the one we did not come from
            onward = sorted(
                ((v, k) for _, v, k in graph.out_edges(node, keys=True) if v != previous),
                key=str,
            )
            if not onward:
                break
            v, k = onward[0]
            data = graph.edges[node, v, k]
            length += float(data["length"])
            time += float(data["travel_time"])
            visited_edges.add((node, v, k))
            previous, node = node, v
        result.add_edge(start, node, length=length, travel_time=time, highway=highway)

    # leave interstitial cycles with one endpoint each
    remaining = set(graph.nodes) - endpoints
    while True:
        reachable_from_endpoints: set[Hashable] = set()
        for e in endpoints:
            reachable_from_endpoints.update(graph.successors(e))
        stack = [n for n in reachable_from_endpoints if n in remaining]
        seen: set[Hashable] = set()
        while stack:
            n = stack.pop()
            if n in seen:
                continue
            seen.add(n)
            stack.extend(s for s in graph.successors(n) if s in remaining and s not in seen)
        unreached = remaining - seen
        if not unreached:
            break
        pick = min(unreached, key=str)
        endpoints.add(pick)
        remaining.discard(pick)

    for node in sorted(endpoints, key=str):
        result.add_node(node, **graph.nodes[node])
    for node in sorted(endpoints, key=str):
        for _, v, k in sorted(graph.out_edges(node, keys=True), key=str):
            if (node, v, k) not in visited_edges:
                walk(node, v, k)
    return result
