"""Interchange routes (paper Sec. II and the Definition of Sec. V).

A :class:`Route` is a directed vehicle line through interchanges. Ride-edge
semantics: a UAV boarding route r at stop a may alight at any later stop b; the
passage time is ``W[stops[a]] + times[b] - times[a]`` and the flight consumption 0
(Definition, case (ii)).

Generated road routes (:func:`road_routes`): each route chains a few *waypoint*
interchanges — a seeded random start, then each next waypoint drawn among the
``neighbours`` interchanges nearest (straight line) to the current one that keep
heading the same way (positive dot product with the previous hop) — and drives the
shortest road path (by travel time) between consecutive waypoints; the path is kept
simple (it ends before the first road node it would visit twice), so consecutive
stops are always joined by a shortest road path. Its stops are
every interchange whose road node lies on that path (first visit only), or within
``snap_m`` metres of a path node (default 0: on the path only), in driving order;
``times`` is the cumulative road travel time along the path.

Bus routes (:func:`bus_routes`): the GTFS stops snap to their nearest road node,
which is made an interchange; times are either the shortest road times between
consecutive stops (``"road"``, the default, consistent with the road graph) or the
median GTFS schedule (``"gtfs"``).
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from uavhitch.errors import InvalidInputError, NoPathError
from uavhitch.network.gtfs import BusPattern
from uavhitch.network.timetable import expected_wait, stop_departures
from uavhitch.types import BUS_TIMES, BusTimes

__all__ = ["Route", "bus_routes", "path_from_predecessors", "road_routes"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class Route:
    """A directed interchange route.

    Attributes
    ----------
    id
        ``"r0"``.. for generated routes, ``"bus-<route>-<dir>"`` for GTFS ones.
    stops
        Indices into the network's interchanges, in driving order, no repeats, >= 2.
    times
        Vehicle road time from the first stop (s); ``times[0] == 0``, strictly increasing.
    kind
        ``"road"`` or ``"bus"``.
    departures
        For a scheduled route (GTFS timetable): each trip's departure from the first
        stop (s, plan clock: 0 is the start of the service window), sorted; ``None``
        for crowdsourced routes, whose waits come from Stage I.
    window_s
        Length of the service window (s); required with ``departures``.
    stop_wait
        Derived: the expected wait at each stop of a scheduled route
        (:func:`uavhitch.network.timetable.expected_wait`), else ``None``.
    """

    id: str
    stops: tuple[int, ...]
    times: np.ndarray
    kind: str
    departures: np.ndarray | None = None
    window_s: float | None = None
    stop_wait: np.ndarray | None = field(init=False, default=None, repr=False)

    def __post_init__(self) -> None:
        stops = tuple(int(s) for s in self.stops)
        times = np.array(self.times, dtype=np.float64)
        problems = []
        if len(stops) < 2:
            problems.append("stops: a route needs at least 2 stops")
        if len(set(stops)) != len(stops):
            problems.append("stops: a route may not repeat a stop")
        if any(s < 0 for s in stops):
            problems.append("stops: indices must be >= 0")
        if times.shape != (len(stops),):
            problems.append(f"times: shape {times.shape} != ({len(stops)},)")
        elif times.size:
            if times[0] != 0.0:
                problems.append("times: times[0] must be 0")
            if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
                problems.append("times: must be finite and strictly increasing")
        if self.kind not in ("road", "bus"):
            problems.append(f"kind: must be 'road' or 'bus', got {self.kind!r}")
        departures = None
        if self.departures is not None:
            departures = np.array(self.departures, dtype=np.float64).reshape(-1)
            if departures.size == 0 or not np.all(np.isfinite(departures)):
                problems.append("departures: need at least one finite departure time")
            elif np.any(np.diff(departures) < 0):
                problems.append("departures: must be sorted")
            window = self.window_s
            if window is None or not math.isfinite(window) or window <= 0:
                problems.append("window_s: a scheduled route needs a window length > 0")
        elif self.window_s is not None:
            problems.append("window_s: only with departures")
        if problems:
            raise InvalidInputError(f"route {self.id!r}: " + "; ".join(problems))
        times.setflags(write=False)
        object.__setattr__(self, "stops", stops)
        object.__setattr__(self, "times", times)
        if departures is not None:
            departures.setflags(write=False)
            object.__setattr__(self, "departures", departures)
            object.__setattr__(self, "window_s", float(self.window_s))  # type: ignore[arg-type]
            waits = np.array(
                [
                    expected_wait(stop_departures(departures, times, p), float(self.window_s))  # type: ignore[arg-type]
                    for p in range(len(stops))
                ]
            )
            waits.setflags(write=False)
            object.__setattr__(self, "stop_wait", waits)

    @property
    def scheduled(self) -> bool:
        """Whether waits come from a timetable (else from Stage I at the interchange)."""
        return self.departures is not None

    def departures_at(self, position: int) -> np.ndarray:
        """Sorted departure times (plan clock) at the stop at ``position``.

        With :func:`uavhitch.network.timetable.next_departure` this gives the wait of a
        UAV that reaches the stop at a known time (closed-loop execution).
        """
        if self.departures is None:
            raise InvalidInputError(f"route {self.id!r} has no timetable")
        return stop_departures(self.departures, self.times, position)

    def boarding_wait(self, position: int, wait: np.ndarray) -> float:
        """The W of boarding at stop ``position``: the timetable's expected wait, or W_i."""
        if self.stop_wait is not None:
            return float(self.stop_wait[position])
        return float(wait[self.stops[position]])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Route):
            return NotImplemented
        return (
            self.id == other.id
            and self.stops == other.stops
            and self.kind == other.kind
            and np.array_equal(self.times, other.times)
            and (self.departures is None) == (other.departures is None)
            and (
                self.departures is None
                or other.departures is None
                or np.array_equal(self.departures, other.departures)
            )
            and self.window_s == other.window_s
        )

    __hash__ = None  # type: ignore[assignment]

    def ride_edges(self, wait: np.ndarray) -> list[tuple[int, int, float]]:
        """All ride edges ``(interchange a, interchange b, passage time)`` of this route.

        Boarding at stop position p and alighting at any later q gives passage time
        ``W + times[q] - times[p]``, W from :meth:`boarding_wait` (the timetable's
        expected wait for a scheduled route, else ``wait[stops[p]]``, Stage I).
        """
        edges = []
        for p, a in enumerate(self.stops):
            w = self.boarding_wait(p, wait)
            for q in range(p + 1, len(self.stops)):
                edges.append((a, self.stops[q], float(w + self.times[q] - self.times[p])))
        return edges


def path_from_predecessors(predecessors: np.ndarray, source: int, target: int) -> list[int]:
    """Node indices of the shortest path ``source -> target`` from a dijkstra row."""
    path = [target]
    while path[-1] != source:
        previous = int(predecessors[path[-1]])
        if previous < 0:
            raise NoPathError(f"no road path from node index {source} to {target}")
        path.append(previous)
    return path[::-1]


def _stops_along(
    path: Sequence[int],
    elapsed: Sequence[float],
    stop_of_index: dict[int, list[int]],
) -> tuple[list[int], list[float]]:
    """Interchanges served along a node-index path (first visits) and their times."""
    stops: list[int] = []
    times: list[float] = []
    seen: set[int] = set()
    for node, time in zip(path, elapsed, strict=True):
        for interchange in stop_of_index.get(node, ()):
            if interchange not in seen:
                seen.add(interchange)
                stops.append(interchange)
                times.append(time)
    return stops, times


def _served_by_index(
    node_xy: np.ndarray, interchange_index: np.ndarray, snap_m: float
) -> dict[int, list[int]]:
    """Map node index -> interchanges it serves (itself, plus those within snap_m)."""
    served: dict[int, list[int]] = {}
    for k, index in enumerate(interchange_index.tolist()):
        served.setdefault(index, []).append(k)
    if snap_m > 0:
        tree = cKDTree(node_xy)
        for k, nearby in enumerate(tree.query_ball_point(node_xy[interchange_index], r=snap_m)):
            for index in nearby:
                if k not in served.setdefault(int(index), []):
                    served[int(index)].append(k)
    for value in served.values():
        value.sort()
    return served


def road_routes(
    csr: csr_matrix,
    node_xy: np.ndarray,
    interchange_index: np.ndarray,
    n_routes: int,
    *,
    seed: int = 0,
    min_waypoints: int = 3,
    max_waypoints: int = 6,
    neighbours: int = 8,
    snap_m: float = 0.0,
    max_attempts: int = 20,
) -> tuple[Route, ...]:
    """Generate ``n_routes`` road routes ``"r0"..`` (see the module docstring).

    Parameters
    ----------
    csr
        Road graph as a CSR matrix of travel times (node index space).
    node_xy
        ``(n, 2)`` node coordinates (m).
    interchange_index
        ``(I,)`` node index of each interchange.
    n_routes
        L, the number of routes.
    seed
        Seeds ``numpy.random.default_rng``; same seed, same routes.
    min_waypoints, max_waypoints
        Waypoints per route drawn uniformly in this range (a route may end early when
        no neighbour keeps the heading).
    neighbours
        Candidate next waypoints: this many nearest interchanges.
    snap_m
        An interchange within this distance of a path node is served there.
    max_attempts
        Draws per route before accepting a route whose stops repeat an earlier one.
    """
    count = int(interchange_index.size)
    if n_routes < 0:
        raise InvalidInputError(f"n_routes must be >= 0, got {n_routes}")
    if n_routes and count < 2:
        raise InvalidInputError("road routes need at least 2 interchanges")
    if not 2 <= min_waypoints <= max_waypoints:
        raise InvalidInputError("need 2 <= min_waypoints <= max_waypoints")
    if neighbours < 1 or snap_m < 0 or max_attempts < 1:
        raise InvalidInputError("neighbours and max_attempts must be >= 1, snap_m >= 0")
    rng = np.random.default_rng(seed)
    ixy = node_xy[interchange_index]
    k_query = min(count, neighbours + 1)
    # each interchange's k_query nearest (itself first), all in one query
    nearest: list[list[int]] = (
        np.asarray(cKDTree(ixy).query(ixy, k=k_query)[1]).reshape(count, -1).tolist()
        if count
        else []
    )
    served = _served_by_index(node_xy, interchange_index, snap_m)
    trees: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def shortest_from(source: int) -> tuple[np.ndarray, np.ndarray]:
        if source not in trees:
            trees[source] = dijkstra(csr, directed=True, indices=source, return_predecessors=True)
        return trees[source]

    routes: list[Route] = []
    seen_stops: set[tuple[int, ...]] = set()
    for r in range(n_routes):
        best: tuple[list[int], list[float]] | None = None
        for _ in range(max_attempts):
            waypoints = [int(rng.integers(count))]
            wanted = int(rng.integers(min_waypoints, max_waypoints + 1))
            heading: np.ndarray | None = None
            while len(waypoints) < wanted:
                current = waypoints[-1]
                candidates = [c for c in nearest[current] if c not in waypoints]
                if heading is not None:
                    hx, hy = float(heading[0]), float(heading[1])  # no BLAS: same bits on any CPU
                    cx, cy = float(ixy[current, 0]), float(ixy[current, 1])
                    candidates = [
                        c
                        for c in candidates
                        if (float(ixy[c, 0]) - cx) * hx + (float(ixy[c, 1]) - cy) * hy > 0
                    ]
                if not candidates:
                    break
                nxt = candidates[int(rng.integers(len(candidates)))]
                heading = ixy[nxt] - ixy[current]
                waypoints.append(nxt)
            if len(waypoints) < 2:
                continue
            path: list[int] = [int(interchange_index[waypoints[0]])]
            elapsed: list[float] = [0.0]
            on_path = set(path)
            for a, b in itertools.pairwise(waypoints):
                source, target = int(interchange_index[a]), int(interchange_index[b])
                dist, pred = shortest_from(source)
                leg = path_from_predecessors(pred, source, target)[1:]
                repeat = next((i for i, node in enumerate(leg) if node in on_path), None)
                offset = elapsed[-1]
                leg = leg if repeat is None else leg[:repeat]  # keep the path simple
                path.extend(leg)
                on_path.update(leg)
                elapsed.extend(offset + float(dist[node]) for node in leg)
                if repeat is not None:
                    break
            stops, times = _stops_along(path, elapsed, served)
            if len(stops) < 2:
                continue
            best = (stops, times)
            if tuple(stops) not in seen_stops:
                break
        if best is None:
            raise InvalidInputError(f"could not build road route r{r}: interchanges too isolated")
        seen_stops.add(tuple(best[0]))
        routes.append(Route(id=f"r{r}", stops=tuple(best[0]), times=np.array(best[1]), kind="road"))
    return tuple(routes)


def snap_points(node_xy: np.ndarray, points_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest road node index of each point and the distance to it (m)."""
    distance, index = cKDTree(node_xy).query(points_xy)
    return np.asarray(index, dtype=np.int64), np.asarray(distance, dtype=np.float64)


def bus_routes(
    csr: csr_matrix,
    patterns: Sequence[BusPattern],
    stop_node_index: Sequence[np.ndarray],
    interchange_of_index: dict[int, int],
    *,
    times: BusTimes = "road",
    window: tuple[float, float] | None = None,
) -> tuple[Route, ...]:
    """Routes of the GTFS patterns over interchanges placed at their snapped stops.

    With ``window`` (seconds after midnight), a pattern that carries departures
    becomes a scheduled route: its departures are put on the plan clock (0 = the
    window's start) and its waits come from the timetable
    (:mod:`uavhitch.network.timetable`). Route ids are ``"<type>-<short name>-<dir>"``
    (``bus-7-0``); a repeated id (two agencies' route "1") gets the GTFS route id too.

    Parameters
    ----------
    csr
        Road travel-time matrix (node index space).
    patterns
        The GTFS patterns.
    stop_node_index
        Per pattern, the road node index each stop snapped to.
    interchange_of_index
        Node index -> interchange index (every snapped stop must be present).
    times
        ``"road"``: cumulative shortest road time between consecutive stops;
        ``"gtfs"``: median scheduled time after the first stop (a hop whose schedule
        does not advance falls back to the road time and is logged).
    """
    if times not in BUS_TIMES:
        raise InvalidInputError(f"bus_times must be 'road' or 'gtfs', got {times!r}")
    routes = []
    used: set[str] = set()
    for pattern, indices in zip(patterns, stop_node_index, strict=True):
        stops: list[int] = []
        nodes: list[int] = []
        schedule: list[float] = []
        for position, node in enumerate(indices.tolist()):
            k = interchange_of_index[int(node)]
            if k in stops:  # consecutive stops on one node, or a loop back: keep the first
                continue
            stops.append(k)
            nodes.append(int(node))
            schedule.append(pattern.scheduled_s[position])
        if len(stops) < 2:
            logger.warning("bus pattern %s has < 2 distinct snapped stops; left out", pattern.id)
            continue
        road = dijkstra(csr, directed=True, indices=nodes[:-1])
        hops = np.array([road[i, nodes[i + 1]] for i in range(len(nodes) - 1)])
        if not np.all(np.isfinite(hops)):
            raise NoPathError(f"bus pattern {pattern.id}: consecutive stops not connected by road")
        if times == "gtfs":
            scheduled = np.diff(np.array(schedule))
            fallback = scheduled <= 0
            if np.any(fallback):
                logger.info(
                    "bus %s: %d hop(s) without schedule advance use the road time",
                    pattern.id,
                    int(fallback.sum()),
                )
            hops = np.where(fallback, hops, scheduled)
        route_id = pattern.id
        if route_id in used:
            route_id = f"{route_id.rsplit('-', 1)[0]}-{pattern.route_id}-{pattern.direction}"
        suffix = 2
        while route_id in used:
            route_id = f"{pattern.id}-{suffix}"
            suffix += 1
        used.add(route_id)
        timed = window is not None and bool(pattern.departures_s)
        routes.append(
            Route(
                id=route_id,
                stops=tuple(stops),
                times=np.concatenate([[0.0], np.cumsum(hops)]),
                kind="bus",
                departures=(
                    np.asarray(pattern.departures_s, dtype=np.float64) - window[0]
                    if timed and window is not None
                    else None
                ),
                window_s=(window[1] - window[0]) if timed and window is not None else None,
            )
        )
    return tuple(routes)
