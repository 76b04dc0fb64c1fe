"""The plan as map features (WGS 84) and as timed tracks: shared by every export.

Everything here reads the plan's own geometry (``crs``, node lon/lat, ``road``, ride
paths; :mod:`uavhitch.geometry`): nothing is guessed. A ride follows its road path;
a plan without ride paths (made before they existed) draws rides as straight lines.
"""

from __future__ import annotations

import datetime as dt
import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from uavhitch.errors import InvalidInputError
from uavhitch.network.projection import UtmProjection, parse_crs
from uavhitch.plan import FlyLeg, HoldLeg, Leg, Plan, RideLeg

__all__ = [
    "DEFAULT_START",
    "Located",
    "Track",
    "leg_rows",
    "locate",
    "parse_start",
    "plan_features",
    "uav_tracks",
]

#: The calendar time of the plan's t = 0 when none is given (a plan has no date).
DEFAULT_START = "2025-01-01T00:00:00+00:00"


def parse_start(start: str | dt.datetime | None) -> dt.datetime:
    """The plan's t = 0 as an aware datetime (ISO 8601 text; no zone means UTC)."""
    if start is None:
        start = DEFAULT_START
    if isinstance(start, str):
        try:
            value = dt.datetime.fromisoformat(start.strip().replace("Z", "+00:00"))
        except ValueError:
            raise InvalidInputError(
                f"start {start!r} is not an ISO 8601 time such as 2025-03-01T08:00:00-03:00"
            ) from None
    elif isinstance(start, dt.datetime):
        value = start
    else:
        raise InvalidInputError(f"start must be ISO 8601 text or a datetime, got {start!r}")
    if value.tzinfo is None:
        value = value.replace(tzinfo=dt.UTC)
    return value


def iso(start: dt.datetime, seconds: float) -> str:
    """``start + seconds`` as ISO 8601 with milliseconds."""
    return (start + dt.timedelta(seconds=seconds)).isoformat(timespec="milliseconds")


@dataclass(frozen=True)
class Located:
    """Lon/lat of every plan node and road node, and x/y of road nodes."""

    node: Mapping[str, tuple[float, float]]  # plan node id -> (lon, lat)
    road: Mapping[str, tuple[float, float]]  # road node id -> (lon, lat)
    road_xy: Mapping[str, tuple[float, float]]  # road node id -> (x, y)


def locate(plan: Plan, *, crs: str | None = None, need_lonlat: bool = True) -> Located:
    """Lon/lat of the plan's nodes (from the plan, or from x/y and ``crs``).

    Parameters
    ----------
    plan
        The plan.
    crs
        CRS of x/y for a plan that records none (a UTM zone, ``"EPSG:32719"``); when
        the plan records one, ``crs`` must agree with it.
    need_lonlat
        Raise when lon/lat cannot be had (the map exports); the viewer draws in x/y.

    Raises
    ------
    InvalidInputError
        No lon/lat in the plan and no usable CRS, or ``crs`` differs from the plan's.
    """
    _check_references(plan)
    proj: UtmProjection | None = None
    if crs is not None:
        proj = parse_crs(crs)
        if proj is None:
            raise InvalidInputError(f"crs {crs!r} is not a WGS 84 UTM zone (EPSG:326zz/327zz)")
        if plan.crs is not None and parse_crs(plan.crs) != proj:
            raise InvalidInputError(f"crs {crs!r} differs from the plan's crs {plan.crs!r}")
    elif plan.crs is not None:
        proj = parse_crs(plan.crs)
    node: dict[str, tuple[float, float]] = {}
    missing = []
    for nid, n in plan.nodes.items():
        if n.lon is not None and n.lat is not None:
            node[nid] = (n.lon, n.lat)
        else:
            missing.append(nid)
    if missing and proj is not None:
        lon, lat = proj.inverse(
            [plan.nodes[k].x for k in missing], [plan.nodes[k].y for k in missing]
        )
        node.update(zip(missing, zip(lon.tolist(), lat.tolist(), strict=True), strict=True))
        missing = []
    if missing and need_lonlat:
        raise InvalidInputError(
            "the plan has no lon/lat and no UTM crs (it was made without geometry or in "
            "another CRS); give its CRS, e.g. --crs EPSG:32719"
        )
    road: dict[str, tuple[float, float]] = {}
    road_xy: dict[str, tuple[float, float]] = {}
    if plan.road is not None:
        r = plan.road
        road_xy = dict(zip(r.ids, zip(r.x, r.y, strict=True), strict=True))
        if r.lon is not None and r.lat is not None:
            road = dict(zip(r.ids, zip(r.lon, r.lat, strict=True), strict=True))
        elif proj is not None:
            lon, lat = proj.inverse(r.x, r.y)
            road = dict(zip(r.ids, zip(lon.tolist(), lat.tolist(), strict=True), strict=True))
    return Located(node=node, road=road, road_xy=road_xy)


def _check_references(plan: Plan) -> None:
    """Every node a subtask or leg names is a node of the plan (else a clear error)."""
    for u in plan.uavs:
        for j, s in enumerate(u.subtasks):
            names = [s.depot_from, s.depot_to] + ([s.package] if s.package is not None else [])
            for leg in s.legs:
                names += [leg.at] if isinstance(leg, HoldLeg) else [leg.from_, leg.to]
            missing = [n for n in names if n not in plan.nodes]
            if missing:
                raise InvalidInputError(
                    f"uav {u.id} subtask {j} names node {missing[0]!r}, which is not in the "
                    "plan's nodes; check the file with uavhitch verify"
                )


def _ride_coords(leg: RideLeg, loc: Located) -> list[tuple[float, float]]:
    if leg.path is not None and all(p in loc.road for p in leg.path):
        return [loc.road[p] for p in leg.path]
    return [loc.node[leg.from_], loc.node[leg.to]]


def _leg_times(leg: Leg) -> tuple[float, float]:
    if isinstance(leg, HoldLeg):
        return leg.start, leg.end
    return leg.depart, leg.arrive


def leg_rows(plan: Plan, start: dt.datetime) -> list[dict[str, Any]]:
    """One property row per leg (no geometry), in UAV, subtask and leg order."""
    rows = []
    for u in plan.uavs:
        for j, s in enumerate(u.subtasks):
            for i, leg in enumerate(s.legs):
                depart, arrive = _leg_times(leg)
                row: dict[str, Any] = {
                    "uav": u.id,
                    "subtask": j,
                    "leg": i,
                    "package": s.package,
                    "kind": leg.kind,
                    "route": leg.route if isinstance(leg, RideLeg) else None,
                    "from": leg.at if isinstance(leg, HoldLeg) else leg.from_,
                    "to": leg.at if isinstance(leg, HoldLeg) else leg.to,
                    "board": leg.board if isinstance(leg, RideLeg) else None,
                    "depart": depart,
                    "arrive": arrive,
                    "board_time": iso(start, leg.board) if isinstance(leg, RideLeg) else None,
                    "depart_time": iso(start, depart),
                    "arrive_time": iso(start, arrive),
                }
                rows.append(row)
    return rows


def _legs(plan: Plan) -> list[Leg]:
    return [leg for u in plan.uavs for s in u.subtasks for leg in s.legs]


def plan_features(plan: Plan, loc: Located, start: dt.datetime) -> list[dict[str, Any]]:
    """GeoJSON Features (RFC 7946, lon/lat): legs, then depots, packages, interchanges, routes.

    Every feature's ``properties.feature`` says what it is (``leg``, ``depot``,
    ``package``, ``interchange``, ``route``).
    """
    features: list[dict[str, Any]] = []
    for row, leg in zip(leg_rows(plan, start), _legs(plan), strict=True):
        if isinstance(leg, HoldLeg):
            geometry: dict[str, Any] = {"type": "Point", "coordinates": list(loc.node[leg.at])}
        elif isinstance(leg, FlyLeg):
            coords = [loc.node[leg.from_], loc.node[leg.to]]
            geometry = {"type": "LineString", "coordinates": [list(c) for c in coords]}
        else:
            coords = _ride_coords(leg, loc)
            geometry = {"type": "LineString", "coordinates": [list(c) for c in coords]}
        features.append(_feature(geometry, {"feature": "leg", **row}))
    delivered: dict[str, tuple[str, float]] = {}
    for u in plan.uavs:
        for s in u.subtasks:
            if s.package is None:
                continue
            at = next(
                (leg.arrive for leg in s.legs if isinstance(leg, FlyLeg) and leg.to == s.package),
                math.nan,
            )
            delivered[s.package] = (u.id, at)
    failed = {f.package: f for f in plan.failed}
    occupancy = _occupancy(plan)
    for nid, n in plan.nodes.items():
        props: dict[str, Any] = {"feature": n.kind, "id": nid, "road_node": n.road_node}
        if plan.road is not None and plan.road.id_kind == "osm" and n.road_node is not None:
            props["osmid"] = int(n.road_node) if n.road_node.lstrip("-").isdigit() else None
        if n.kind == "package":
            if nid in delivered:
                uav, at = delivered[nid]
                props.update(
                    status="delivered",
                    uav=uav,
                    delivered=at,
                    delivered_time=iso(start, at) if math.isfinite(at) else None,
                )
            elif nid in failed:
                props.update(status="failed", uav=failed[nid].uav, reason=failed[nid].reason)
            else:
                props.update(status="unknown")
        elif n.kind == "interchange":
            visits = occupancy.get(nid, [])
            props.update(
                wait=n.wait,
                boardings=len(visits),
                occupied_s=float(sum(b - a for a, b, _ in visits)),
            )
        features.append(_feature({"type": "Point", "coordinates": list(loc.node[nid])}, props))
    for rid, route in plan.routes.items():
        if route.path is not None and all(p in loc.road for p in route.path):
            coords = [loc.road[p] for p in route.path]
        else:
            coords = [loc.node[s] for s in route.stops if s in loc.node]
        props = {
            "feature": "route",
            "id": rid,
            "stops": len(route.stops),
            "duration": route.times[-1] - route.times[0],
            "timing": route.timing,
        }
        features.append(
            _feature({"type": "LineString", "coordinates": [list(c) for c in coords]}, props)
        )
    return features


def _feature(geometry: dict[str, Any], properties: dict[str, Any]) -> dict[str, Any]:
    return {"type": "Feature", "geometry": geometry, "properties": properties}


def _occupancy(plan: Plan) -> dict[str, list[tuple[float, float, str]]]:
    """Interchange -> occupancy intervals ``[board, depart)`` with the UAV id."""
    out: dict[str, list[tuple[float, float, str]]] = {}
    for u in plan.uavs:
        for s in u.subtasks:
            for leg in s.legs:
                if isinstance(leg, RideLeg):
                    out.setdefault(leg.from_, []).append((leg.board, leg.depart, u.id))
    return out


# ------------------------------------------------------------------ tracks

#: Track states, in the order of :attr:`Track.state` codes.
STATES = ("idle", "fly", "wait", "ride", "hold")


@dataclass(frozen=True)
class Track:
    """One UAV's timed path: vertex ``k`` at ``(x[k], y[k])`` at time ``t[k]``.

    ``state[k]`` (an index into :data:`STATES`) is what the UAV does from vertex ``k``
    to ``k + 1``: idle at a depot or between legs, fly, wait at an interchange for
    its vehicle, ride, or hold for a free slot. Times never decrease.
    """

    uav: str
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    lon: np.ndarray | None
    lat: np.ndarray | None
    state: np.ndarray


class _TrackBuilder:
    """Vertices ``(t, x, y, lon, lat)`` and the state of the segment ending at each."""

    def __init__(self) -> None:
        self.pts: list[tuple[float, float, float, float | None, float | None]] = []
        self.states: list[int] = []

    def add(
        self, t: float, p_xy: tuple[float, float], p_ll: tuple[float, float] | None, s: int
    ) -> None:
        ll: tuple[float | None, float | None] = p_ll if p_ll is not None else (None, None)
        if self.pts:
            last = self.pts[-1]
            if last[0] == t and (last[1], last[2]) == p_xy:
                return
            self.states.append(s)
        self.pts.append((t, p_xy[0], p_xy[1], ll[0], ll[1]))


def _ride_vertices(
    b: _TrackBuilder, leg: RideLeg, loc: Located, edge_time: Mapping[tuple[str, str], float]
) -> None:
    """The interior road nodes of a ride, each at its share of the ride's road time."""
    path = leg.path
    if not path or len(path) <= 2 or not all(p in loc.road_xy for p in path):
        return
    times = [edge_time.get(pair, math.nan) for pair in itertools.pairwise(path)]
    total = sum(times)
    if not all(math.isfinite(t) for t in times) or total <= 0:
        return
    cum = 0.0
    for p, dt_ in zip(path[1:-1], times[:-1], strict=True):
        cum += dt_
        t = leg.depart + cum / total * (leg.arrive - leg.depart)
        b.add(t, loc.road_xy[p], loc.road.get(p), 3)


def uav_tracks(plan: Plan, loc: Located) -> list[Track]:
    """The timed path of every UAV (rides along their road paths, times interpolated
    in proportion to each road edge's travel time)."""
    road = plan.road
    edge_time: dict[tuple[str, str], float] = {}
    if road is not None:
        for ia, ib, tt in zip(road.u, road.v, road.travel_time, strict=True):
            key = (road.ids[ia], road.ids[ib])
            edge_time[key] = min(tt, edge_time.get(key, math.inf))
    xy = {nid: (n.x, n.y) for nid, n in plan.nodes.items()}
    tracks = []
    for u in plan.uavs:
        b = _TrackBuilder()
        for s in u.subtasks:
            for leg in s.legs:
                if isinstance(leg, HoldLeg):
                    b.add(leg.start, xy[leg.at], loc.node.get(leg.at), 0)
                    b.add(leg.end, xy[leg.at], loc.node.get(leg.at), 4)
                elif isinstance(leg, FlyLeg):
                    b.add(leg.depart, xy[leg.from_], loc.node.get(leg.from_), 0)
                    b.add(leg.arrive, xy[leg.to], loc.node.get(leg.to), 1)
                else:
                    b.add(leg.board, xy[leg.from_], loc.node.get(leg.from_), 0)
                    b.add(leg.depart, xy[leg.from_], loc.node.get(leg.from_), 2)
                    _ride_vertices(b, leg, loc, edge_time)
                    b.add(leg.arrive, xy[leg.to], loc.node.get(leg.to), 3)
        pts, states = b.pts, b.states
        arr = np.array([p[:3] for p in pts], dtype=np.float64).reshape(-1, 3)
        has_ll = bool(pts) and all(p[3] is not None for p in pts)
        lon = np.array([p[3] for p in pts], dtype=np.float64) if has_ll else None
        lat = np.array([p[4] for p in pts], dtype=np.float64) if has_ll else None
        tracks.append(
            Track(
                uav=u.id,
                t=arr[:, 0],
                x=arr[:, 1],
                y=arr[:, 2],
                lon=lon,
                lat=lat,
                state=np.array(states, dtype=np.int8),
            )
        )
    return tracks
