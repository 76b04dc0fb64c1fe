"""Rules 10–13 of the plan format: the optional geometry (CRS, lon/lat, road, paths).

Called by :mod:`uavhitch.verify` on the raw JSON object; every problem is returned
as a message, nothing is raised. The rules apply only to the fields a plan has, so a
plan without geometry passes them all.

10. ``crs`` is a string. A node's ``lon``/``lat`` come together, are finite degrees in
    range, and project (with the plan's CRS, which must then be a WGS 84 UTM zone,
    :mod:`uavhitch.network.projection`) to the node's ``x``/``y`` within
    :data:`LONLAT_TOL_M` (the checker's own projection, :func:`utm_forward`).
    ``road_node`` is a string and, with a ``road``, one of its
    ids; an interchange lies at its road node (within :data:`LONLAT_TOL_M`).
11. ``road``: node columns ``id``, ``x``, ``y`` (and ``lon``/``lat``, checked as in
    rule 10) of one length, ids unique; edge columns ``u``, ``v`` (node indices),
    ``length`` and ``travel_time`` (> 0) of one length; no edge is shorter than the
    straight line between its ends, allowing :data:`SCALE_TOL` for the UTM scale factor
    (projected distances differ from ground distances by up to 0.1 % inside a zone).
12. A route's ``path``: road node ids, consecutive ones joined by a road edge;
    ``path_stops`` gives the position of every stop (increasing, first 0, last the end
    of the path) and the path passes each stop's ``road_node`` there; with ``timing``
    ``"road"`` (the default when a path is given) the road travel time between
    consecutive stops equals the timetable's.
13. A ride's ``path``: a road path (consecutive ids joined by edges) from the road node
    of ``from`` to that of ``to``; it is the route's path between those stops when the
    route has one; with road timing its travel time (the sum of the edges' least
    ``travel_time``, i.e. each edge's length at its speed) equals ``arrive − depart``.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["LONLAT_TOL_M", "SCALE_TOL", "check_geometry", "utm_forward"]

#: Largest distance (m) between x/y and the projection of lon/lat.
LONLAT_TOL_M = 0.01
#: Relative slack on "an edge is no shorter than its chord" for the UTM scale factor.
SCALE_TOL = 0.005


# ---------------------------------------------------------------- projection
# The checker's own transverse Mercator: Krüger's series in n to 4th order (Karney,
# "Transverse Mercator with an accuracy of a few nanometers", J. Geodesy 2011, eqs.
# 7-11 and 35), a different algorithm from the planner's (Snyder's series in
# uavhitch.network.projection), so that the two check each other; inside a UTM zone
# they agree to well under a millimetre.
_A = 6378137.0
_F = 1.0 / 298.257223563
_N = _F / (2.0 - _F)
_RECT = _A / (1.0 + _N) * (1.0 + _N**2 / 4.0 + _N**4 / 64.0)
_ALPHA = (
    _N / 2.0 - 2.0 / 3.0 * _N**2 + 5.0 / 16.0 * _N**3 + 41.0 / 180.0 * _N**4,
    13.0 / 48.0 * _N**2 - 3.0 / 5.0 * _N**3 + 557.0 / 1440.0 * _N**4,
    61.0 / 240.0 * _N**3 - 103.0 / 140.0 * _N**4,
    49561.0 / 161280.0 * _N**4,
)
_E = 2.0 * math.sqrt(_N) / (1.0 + _N)  # the first eccentricity
_UTM = re.compile(r"^\s*epsg:(32[67])(\d\d)\s*$", re.IGNORECASE)


@dataclass(frozen=True)
class _Zone:
    zone: int
    south: bool

    @property
    def epsg(self) -> str:
        return f"EPSG:{(32700 if self.south else 32600) + self.zone}"


def _zone_of(crs: str) -> _Zone | None:
    """A WGS 84 UTM zone named ``EPSG:326zz`` / ``EPSG:327zz``, else None."""
    m = _UTM.match(crs)
    if m is None or not 1 <= int(m.group(2)) <= 60:
        return None
    return _Zone(int(m.group(2)), m.group(1) == "327")


def utm_forward(lon: Any, lat: Any, zone: int, south: bool) -> tuple[np.ndarray, np.ndarray]:
    """Project WGS 84 degrees to UTM ``zone`` metres (Krüger series, see above)."""
    lam = np.radians(np.asarray(lon, dtype=np.float64) - (-183.0 + 6.0 * zone))
    phi = np.radians(np.asarray(lat, dtype=np.float64))
    sin = np.sin(phi)
    t = np.sinh(np.arctanh(sin) - _E * np.arctanh(_E * sin))
    xi = np.arctan2(t, np.cos(lam))
    eta = np.arctanh(np.sin(lam) / np.sqrt(1.0 + t * t))
    x, y = eta.copy(), xi.copy()
    for j, a in enumerate(_ALPHA, start=1):
        x += a * np.cos(2 * j * xi) * np.sinh(2 * j * eta)
        y += a * np.sin(2 * j * xi) * np.cosh(2 * j * eta)
    k0 = 0.9996
    return 500000.0 + k0 * _RECT * x, (10000000.0 if south else 0.0) + k0 * _RECT * y


def _num(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _fmt(x: float) -> str:
    s = f"{x:.10g}"
    return s + ".0" if s.lstrip("-").isdigit() else s


class _Geo:
    def __init__(self, data: Mapping[str, Any], rel: float, abs_: float) -> None:
        self.d = data
        self.rel = rel
        self.abs = abs_
        self.v: list[str] = []
        self.proj: _Zone | None = None
        self.crs_named = False
        # road
        self.has_road = False
        self.road_index: dict[str, int] = {}
        self.road_ids: list[str] = []
        self.road_xy: list[tuple[float, float] | None] = []
        self.edge_time: dict[tuple[int, int], float] = {}
        # lon/lat -> projected x/y, filled for all nodes at once (one array operation)
        self.projected: dict[tuple[Any, Any], tuple[float, float]] = {}

    def tol(self, expected: float) -> float:
        return max(self.rel * abs(expected), self.abs)

    def run(self) -> list[str]:
        self.read_crs()
        self.read_road()
        nodes = self.check_nodes()
        routes = self.check_routes(nodes)
        self.check_rides(nodes, routes)
        return self.v

    # ------------------------------------------------------------- rule 10
    def read_crs(self) -> None:
        if "crs" not in self.d:
            return
        crs = self.d["crs"]
        if not isinstance(crs, str):
            self.v.append(f"plan: crs must be a string, got {type(crs).__name__}")
            return
        self.crs_named = True
        self.proj = _zone_of(crs)

    def lonlat_ok(self, where: str, lon: Any, lat: Any, x: Any, y: Any) -> bool:
        """Range and projection check of one lon/lat pair; False after reporting."""
        if not (_num(lon) and _num(lat)):
            self.v.append(f"{where}: lon and lat must be finite numbers")
            return False
        if not (-180.0 <= lon <= 180.0 and -90.0 <= lat <= 90.0):
            self.v.append(f"{where}: lon/lat ({_fmt(lon)}, {_fmt(lat)}) is out of range")
            return False
        if self.proj is None:
            return True  # reported once by the caller
        if not (_num(x) and _num(y)):
            return True  # x/y problems are rules 1-9's
        hit = self.projected.get((lon, lat))
        if hit is None:
            px, py = utm_forward([lon], [lat], self.proj.zone, self.proj.south)
            hit = (float(px[0]), float(py[0]))
        off = math.hypot(hit[0] - x, hit[1] - y)
        if off > LONLAT_TOL_M:
            self.v.append(
                f"{where}: lon/lat ({_fmt(lon)}, {_fmt(lat)}) projects to "
                f"({_fmt(hit[0])}, {_fmt(hit[1])}) in {self.proj.epsg}, "
                f"{_fmt(off)} m from x/y ({_fmt(x)}, {_fmt(y)})"
            )
            return False
        return True

    def lonlat_fine(self, nodes: Mapping[str, Any]) -> set[Any]:
        """Ids of the nodes whose lon/lat :meth:`lonlat_ok` would accept, vectorised.

        Only nodes whose ``lon``, ``lat``, ``x`` and ``y`` are all floats are tried;
        every other node (and every node that fails here) goes through
        :meth:`lonlat_ok`, which names its problem.
        """
        assert self.proj is not None
        ids: list[Any] = []
        rows: list[tuple[float, float, float, float]] = []
        for nid, nd in nodes.items():
            if type(nd) is not dict:
                continue
            row = (nd.get("lon"), nd.get("lat"), nd.get("x"), nd.get("y"))
            if all(type(v) is float for v in row):
                ids.append(nid)
                rows.append(row)  # type: ignore[arg-type]
        if not rows:
            return set()
        lon, lat, x, y = np.asarray(rows, dtype=np.float64).T
        with np.errstate(invalid="ignore"):
            inside = (
                np.isfinite(lon)
                & np.isfinite(lat)
                & np.isfinite(x)
                & np.isfinite(y)
                & (lon >= -180.0)
                & (lon <= 180.0)
                & (lat >= -90.0)
                & (lat <= 90.0)
            )
            px, py = utm_forward(
                np.where(inside, lon, 0.0),
                np.where(inside, lat, 0.0),
                self.proj.zone,
                self.proj.south,
            )
            off = np.hypot(px - x, py - y)
            good = inside & (off <= LONLAT_TOL_M)
        return {nid for nid, ok in zip(ids, good.tolist(), strict=True) if ok}

    def need_projection(self, where: str) -> None:
        if self.proj is not None:
            return
        if not self.crs_named:
            self.v.append(f"{where}: has lon/lat but the plan has no crs")
        else:
            self.v.append(
                f"{where}: has lon/lat but crs {self.d['crs']!r} is not a WGS 84 UTM zone "
                "(EPSG:326zz / EPSG:327zz), so they cannot be checked"
            )

    def check_nodes(self) -> dict[str, str | None]:
        """Rule 10 on plan nodes; returns node id -> road_node (None when absent/bad)."""
        out: dict[str, str | None] = {}
        nodes = self.d.get("nodes")
        if not (type(nodes) is dict or isinstance(nodes, Mapping)):
            return out
        told = False
        fine: set[Any] = set()  # nodes whose lon/lat pass, checked in one array operation
        if self.proj is not None:
            fine = self.lonlat_fine(nodes)
            pairs = [
                (nd["lon"], nd["lat"])
                for nid, nd in nodes.items()
                if nid not in fine
                and (type(nd) is dict or isinstance(nd, Mapping))
                and _num(nd.get("lon"))
                and _num(nd.get("lat"))
                and -180.0 <= nd["lon"] <= 180.0
                and -90.0 <= nd["lat"] <= 90.0
            ]
            if pairs:
                lon, lat = np.asarray(pairs, dtype=np.float64).T
                px, py = utm_forward(lon, lat, self.proj.zone, self.proj.south)
                self.projected = dict(
                    zip(pairs, zip(px.tolist(), py.tolist(), strict=True), strict=True)
                )
        for nid, nd in nodes.items():
            if not (type(nd) is dict or isinstance(nd, Mapping)):
                continue
            w = f"nodes.{nid}"
            if ("lon" in nd) != ("lat" in nd):
                self.v.append(f"{w}: give both lon and lat or neither")
            elif nid in fine:
                pass
            elif "lon" in nd:
                if self.proj is None and not told:
                    self.need_projection(w)
                    told = True
                self.lonlat_ok(w, nd["lon"], nd["lat"], nd.get("x"), nd.get("y"))
            rn = nd.get("road_node")
            if "road_node" not in nd:
                out[nid] = None
                continue
            if not isinstance(rn, str):
                self.v.append(f"{w}: road_node must be a string, got {type(rn).__name__}")
                out[nid] = None
                continue
            out[nid] = rn
            if not self.has_road:
                continue
            k = self.road_index.get(rn)
            if k is None:
                self.v.append(f"{w}: road_node {rn} is not a node of road")
                continue
            at = self.road_xy[k]
            x, y = nd.get("x"), nd.get("y")
            if nd.get("kind") == "interchange" and at is not None and _num(x) and _num(y):
                off = math.hypot(at[0] - float(x), at[1] - float(y))  # type: ignore[arg-type]
                if off > LONLAT_TOL_M:
                    self.v.append(f"{w}: the interchange is {_fmt(off)} m from its road node {rn}")
        return out

    # ------------------------------------------------------------- rule 11
    def read_road(self) -> None:
        if "road" not in self.d:
            return
        road = self.d["road"]
        w = "road"
        if not (type(road) is dict or isinstance(road, Mapping)):
            self.v.append(f"{w} must be an object")
            return
        if not isinstance(road.get("id_kind"), str):
            self.v.append(f"{w}: id_kind must be a string")
        nodes, edges = road.get("nodes"), road.get("edges")
        if not (type(nodes) is dict or isinstance(nodes, Mapping)) or not (
            type(edges) is dict or isinstance(edges, Mapping)
        ):
            self.v.append(f"{w}: nodes and edges must be objects of columns")
            return
        ids = nodes.get("id")
        if not isinstance(ids, list) or not all(isinstance(i, str) for i in ids):
            self.v.append(f"{w}.nodes: id must be an array of strings")
            return
        n = len(ids)
        cols: dict[str, list[Any]] = {}
        for key in ("x", "y", "lon", "lat"):
            if key not in nodes:
                if key in ("x", "y"):
                    self.v.append(f"{w}.nodes: '{key}' is missing")
                    return
                continue
            col = nodes[key]
            if not isinstance(col, list) or len(col) != n or not all(_num(c) for c in col):
                self.v.append(f"{w}.nodes: {key} must hold {n} finite numbers")
                return
            cols[key] = col
        if ("lon" in cols) != ("lat" in cols):
            self.v.append(f"{w}.nodes: give both lon and lat or neither")
        seen: dict[str, int] = {}
        for k, i in enumerate(ids):
            if i in seen:
                self.v.append(f"{w}.nodes: id {i} is used again (first at index {seen[i]})")
            else:
                seen[i] = k
        self.road_index = seen
        self.road_ids = list(ids)
        self.road_xy = [(float(a), float(b)) for a, b in zip(cols["x"], cols["y"], strict=True)]
        self.has_road = True
        if "lon" in cols and "lat" in cols:
            if self.proj is None:
                self.need_projection(f"{w}.nodes")
            else:
                self.check_road_lonlat(cols)
        ecols: dict[str, list[Any]] = {}
        for key in ("u", "v", "length", "travel_time"):
            col = edges.get(key)
            if not isinstance(col, list):
                self.v.append(f"{w}.edges: {key} must be an array")
                return
            ecols[key] = col
        m = len(ecols["u"])
        if any(len(c) != m for c in ecols.values()):
            self.v.append(f"{w}.edges: u, v, length and travel_time differ in length")
            return
        bad_index = bad_value = short = 0
        first_short = ""
        for j in range(m):
            u, v = ecols["u"][j], ecols["v"][j]
            length, time = ecols["length"][j], ecols["travel_time"][j]
            if not all(isinstance(t, int) and not isinstance(t, bool) for t in (u, v)) or not (
                0 <= u < n and 0 <= v < n
            ):
                bad_index += 1
                continue
            if not (_num(length) and _num(time)) or length <= 0 or time <= 0:
                bad_value += 1
                continue
            (xu, yu), (xv, yv) = self.road_xy[u], self.road_xy[v]
            chord = math.hypot(xv - xu, yv - yu)
            if length < chord * (1.0 - SCALE_TOL) - LONLAT_TOL_M:
                short += 1
                if not first_short:
                    first_short = (
                        f"edge {j} ({ids[u]}→{ids[v]}) is {_fmt(length)} m long but its ends "
                        f"are {_fmt(chord)} m apart"
                    )
            pair = (int(u), int(v))
            if pair not in self.edge_time or time < self.edge_time[pair]:
                self.edge_time[pair] = float(time)
        if bad_index:
            self.v.append(f"{w}.edges: {bad_index} edge(s) with u or v not a node index 0..{n - 1}")
        if bad_value:
            self.v.append(f"{w}.edges: {bad_value} edge(s) whose length or travel_time is not > 0")
        if short:
            self.v.append(
                f"{w}.edges: {short} edge(s) shorter than the straight line between their ends, "
                f"e.g. {first_short}"
            )

    def check_road_lonlat(self, cols: Mapping[str, Sequence[float]]) -> None:
        proj = self.proj
        if proj is None:
            return
        lon = np.asarray(cols["lon"], dtype=np.float64)
        lat = np.asarray(cols["lat"], dtype=np.float64)
        x = np.asarray(cols["x"], dtype=np.float64)
        y = np.asarray(cols["y"], dtype=np.float64)
        out_of_range = (np.abs(lon) > 180) | (np.abs(lat) > 90)
        px, py = utm_forward(
            np.where(out_of_range, 0, lon), np.where(out_of_range, 0, lat), proj.zone, proj.south
        )
        off = np.hypot(px - x, py - y)
        bad = np.flatnonzero(out_of_range | (off > LONLAT_TOL_M))
        if bad.size:
            k = int(bad[0])
            self.v.append(
                f"road.nodes: {bad.size} node(s) whose lon/lat do not project to their x/y in "
                f"{proj.epsg} (within {LONLAT_TOL_M} m), e.g. index {k}: lon/lat "
                f"({_fmt(float(lon[k]))}, {_fmt(float(lat[k]))}), x/y "
                f"({_fmt(float(x[k]))}, {_fmt(float(y[k]))})"
            )

    # ------------------------------------------------------------- rule 12
    def path_of(self, raw: Any, where: str) -> list[int] | None:
        """Road indices of a path of ids whose consecutive nodes are joined by edges."""
        if not isinstance(raw, list) or not all(isinstance(p, str) for p in raw) or len(raw) < 2:
            self.v.append(f"{where}: path must be an array of at least 2 road node ids")
            return None
        if not self.has_road:
            self.v.append(f"{where}: has a path but the plan has no (readable) road")
            return None
        unknown = [p for p in raw if p not in self.road_index]
        if unknown:
            self.v.append(f"{where}: path nodes not in road: {', '.join(unknown[:3])}")
            return None
        idx = [self.road_index[p] for p in raw]
        for a, b in itertools.pairwise(idx):
            if (a, b) not in self.edge_time:
                self.v.append(
                    f"{where}: no road edge {self.road_ids[a]}→{self.road_ids[b]} on its path"
                )
                return None
        return idx

    def path_time(self, idx: Sequence[int]) -> float:
        return sum(self.edge_time[(a, b)] for a, b in itertools.pairwise(idx))

    def check_routes(
        self, road_of: Mapping[str, str | None]
    ) -> dict[str, tuple[list[str], list[int], str] | None]:
        """Rule 12; returns route id -> (path ids, stop positions, timing) when valid."""
        out: dict[str, tuple[list[str], list[int], str] | None] = {}
        routes = self.d.get("routes")
        if not (type(routes) is dict or isinstance(routes, Mapping)):
            return out
        for rid, rd in routes.items():
            if not (type(rd) is dict or isinstance(rd, Mapping)):
                continue
            w = f"routes.{rid}"
            timing = rd.get("timing", "road")
            if timing not in ("road", "given"):
                self.v.append(f"{w}: timing must be 'road' or 'given', got {timing!r}")
                timing = "given"
            if "path" not in rd:
                if "path_stops" in rd:
                    self.v.append(f"{w}: path_stops without a path")
                out[rid] = None
                continue
            idx = self.path_of(rd["path"], w)
            if idx is None:
                out[rid] = None
                continue
            path: list[str] = list(rd["path"])
            stops, times, pos = rd.get("stops"), rd.get("times"), rd.get("path_stops")
            if not isinstance(stops, list) or not all(isinstance(s, str) for s in stops):
                out[rid] = None
                continue
            if (
                not isinstance(pos, list)
                or len(pos) != len(stops)
                or not all(isinstance(p, int) and not isinstance(p, bool) for p in pos)
            ):
                self.v.append(f"{w}: path_stops must hold one path position per stop")
                out[rid] = None
                continue
            if (
                pos[0] != 0
                or pos[-1] != len(path) - 1
                or any(b <= a for a, b in itertools.pairwise(pos))
            ):
                self.v.append(
                    f"{w}: path_stops must increase from 0 to the last path position "
                    f"{len(path) - 1}, got {pos[:6]}"
                )
                out[rid] = None
                continue
            ok = True
            for s, p in zip(stops, pos, strict=True):
                rn = road_of.get(s)
                if rn is not None and path[p] != rn:
                    self.v.append(
                        f"{w}: stop {s} is at road node {rn} but the path has {path[p]} at "
                        f"position {p}"
                    )
                    ok = False
            if (
                ok
                and timing == "road"
                and isinstance(times, list)
                and len(times) == len(stops)
                and all(_num(t) for t in times)
            ):
                for k in range(1, len(stops)):
                    got = self.path_time(idx[pos[k - 1] : pos[k] + 1])
                    expected = float(times[k]) - float(times[k - 1])
                    if abs(got - expected) > self.tol(expected):
                        self.v.append(
                            f"{w}: road time from {stops[k - 1]} to {stops[k]} along the path is "
                            f"{_fmt(got)} s but times give {_fmt(expected)} s (timing 'road')"
                        )
                        break
            out[rid] = (path, list(pos), str(timing)) if ok else None
        return out

    # ------------------------------------------------------------- rule 13
    def check_rides(
        self,
        road_of: Mapping[str, str | None],
        routes: Mapping[str, tuple[list[str], list[int], str] | None],
    ) -> None:
        uavs = self.d.get("uavs")
        if not isinstance(uavs, list):
            return
        raw = self.d.get("routes")
        raw_routes: Mapping[str, Any] = (
            raw if (type(raw) is dict or isinstance(raw, Mapping)) else {}
        )
        for k, ud in enumerate(uavs):
            if not (type(ud) is dict or isinstance(ud, Mapping)) or not isinstance(
                ud.get("subtasks"), list
            ):
                continue
            uid = ud.get("id")
            label = f"uavs[{k}] ({uid})" if isinstance(uid, str) else f"uavs[{k}]"
            for j, sd in enumerate(ud["subtasks"]):
                if not (type(sd) is dict or isinstance(sd, Mapping)) or not isinstance(
                    sd.get("legs"), list
                ):
                    continue
                for i, ld in enumerate(sd["legs"]):
                    if (
                        not (type(ld) is dict or isinstance(ld, Mapping))
                        or ld.get("kind") != "ride"
                        or "path" not in ld
                    ):
                        continue
                    a, b, rid = ld.get("from"), ld.get("to"), ld.get("route")
                    w = f"{label} subtask {j} leg {i} (ride {rid} {a}→{b})"
                    idx = self.path_of(ld["path"], w)
                    if idx is None:
                        continue
                    path = ld["path"]
                    for end, node in (("from", a), ("to", b)):
                        rn = road_of.get(node) if isinstance(node, str) else None
                        at = path[0] if end == "from" else path[-1]
                        if rn is not None and at != rn:
                            self.v.append(
                                f"{w}: path {'starts' if end == 'from' else 'ends'} at {at}, "
                                f"not at the road node {rn} of {node}"
                            )
                    route = routes.get(rid) if isinstance(rid, str) else None
                    rd = raw_routes.get(rid) if isinstance(rid, str) else None
                    timing = (
                        rd.get("timing", "road")
                        if (type(rd) is dict or isinstance(rd, Mapping))
                        else "road"
                    )
                    if route is not None and (type(rd) is dict or isinstance(rd, Mapping)):
                        rpath, pos, _ = route
                        stops = rd.get("stops", [])
                        if a in stops and b in stops:
                            p, q = stops.index(a), stops.index(b)
                            if p < q and path != rpath[pos[p] : pos[q] + 1]:
                                self.v.append(
                                    f"{w}: path is not route {rid}'s path from {a} to {b}"
                                )
                    depart, arrive = ld.get("depart"), ld.get("arrive")
                    if timing == "road" and _num(depart) and _num(arrive):
                        got = self.path_time(idx)
                        expected = float(arrive) - float(depart)  # type: ignore[arg-type]
                        if abs(got - expected) > self.tol(expected):
                            self.v.append(
                                f"{w}: road time along the path is {_fmt(got)} s but "
                                f"arrive − depart = {_fmt(expected)} s"
                            )


def check_geometry(data: Mapping[str, Any], *, rel_tol: float, abs_tol: float) -> list[str]:
    """Violations of rules 10–13 (see the module docstring) in a raw plan object."""
    return _Geo(data, rel_tol, abs_tol).run()
