"""The plan: every UAV's timed legs, and every package that could not be served.

A :class:`Plan` is self-contained: node positions, speeds, budgets and their mode,
capacities, waiting times and each leg's times are all in it, so that
:mod:`uavhitch.verify` can recompute every claim without the road network. Its JSON
form is the ``uavhitch-plan`` format, version 1 (``plan-format.md`` in the project's
design notes; the JSON Schema ships as ``uavhitch/data/plan.schema.json``).

Floats are written with Python's shortest round-trip ``repr``, never rounded, so a
plan read back is equal to the plan written, and the same plan always gives the same
bytes.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, TypeAlias

from uavhitch._io import atomic_write
from uavhitch.errors import InvalidInputError
from uavhitch.types import BUDGET_MODES, BudgetMode

__all__ = [
    "FORMAT",
    "VERSION",
    "Failure",
    "FlyLeg",
    "HoldLeg",
    "Leg",
    "Plan",
    "PlanNode",
    "PlanParams",
    "PlanRoad",
    "PlanRoute",
    "RideLeg",
    "Subtask",
    "UavSchedule",
    "read_plan",
    "write_plan",
]

FORMAT = "uavhitch-plan"
VERSION = 1

RouteTiming: TypeAlias = Literal["road", "given"]
NodeKind: TypeAlias = Literal["depot", "package", "interchange"]


@dataclass(frozen=True)
class PlanParams:
    """UAV and interchange parameters that the plan was made under."""

    uav_speed: float
    flight_budget: float
    budget_mode: BudgetMode
    capacity: int


@dataclass(frozen=True)
class PlanNode:
    """A depot, package or interchange at projected coordinates (metres)."""

    kind: NodeKind
    x: float
    y: float
    wait: float | None = None
    """Expected waiting time W_i (s) for a vehicle; interchanges only."""
    payment: float | None = None
    """Expected payment per hitch at this interchange (Stage I); interchanges only.

    The plan's ``expected_payment`` metric is the sum of it over the rides boarded here,
    so that the verifier can recompute it from the plan alone."""
    lon: float | None = None
    """Longitude (degrees, WGS 84) of ``x``, ``y`` in the plan's ``crs`` (optional)."""
    lat: float | None = None
    """Latitude (degrees, WGS 84), given together with ``lon``."""
    road_node: str | None = None
    """Original id of the road node the point lies at or snapped to (the OSM node id
    where the road graph came from OpenStreetMap; see :attr:`PlanRoad.id_kind`)."""
    release: float | None = None
    """Packages only: when the package is ready at the depots (s); a subtask that
    delivers it starts no earlier. ``None``: ready from t = 0."""


@dataclass(frozen=True)
class PlanRoute:
    """An interchange route: its stops in order and the vehicle's time at each (s).

    A scheduled route (GTFS timetable) also has ``departures`` (each trip's departure
    from the first stop, plan clock), ``window`` (the service window's length, s) and
    ``wait`` (the expected wait at each stop that rides on it use; see
    :mod:`uavhitch.network.timetable`). All three are ``None`` otherwise.

    The optional road geometry: ``path`` is the vehicle's road path (ids of
    :attr:`Plan.road` nodes) from the first stop to the last, ``path_stops`` the
    position of each stop in ``path``, and ``timing`` says whether ``times`` are the
    road travel times along ``path`` (``"road"``) or given by a timetable or
    otherwise (``"given"``, e.g. a GTFS schedule).
    """

    stops: tuple[str, ...]
    times: tuple[float, ...]
    departures: tuple[float, ...] | None = None
    window: float | None = None
    wait: tuple[float, ...] | None = None
    path: tuple[str, ...] | None = None
    path_stops: tuple[int, ...] | None = None
    timing: RouteTiming | None = None


@dataclass(frozen=True)
class PlanRoad:
    """The road network a plan was made on, as columns (optional part of a plan).

    Node ``k`` has id ``ids[k]`` (the original road-node id as a string), projected
    ``x[k]``, ``y[k]`` (m, in the plan's ``crs``) and, when the CRS is known,
    ``lon[k]``, ``lat[k]`` (WGS 84 degrees). Edge ``j`` runs from node index ``u[j]``
    to ``v[j]`` with ``length[j]`` (m) and ``travel_time[j]`` (s, the least over
    parallel edges). ``id_kind`` names what the ids are: ``"osm"`` (OpenStreetMap
    node ids), ``"aequilibrae"`` (AequilibraE node ids) or ``"graph"`` (the ids of
    the user's graph).
    """

    id_kind: str
    ids: tuple[str, ...]
    x: tuple[float, ...]
    y: tuple[float, ...]
    lon: tuple[float, ...] | None
    lat: tuple[float, ...] | None
    u: tuple[int, ...]
    v: tuple[int, ...]
    length: tuple[float, ...]
    travel_time: tuple[float, ...]


@dataclass(frozen=True)
class FlyLeg:
    """Straight-line flight ``from_`` → ``to``."""

    from_: str
    to: str
    depart: float
    arrive: float
    kind: Literal["fly"] = field(default="fly", init=False)

    @property
    def begin(self) -> float:
        return self.depart

    @property
    def finish(self) -> float:
        return self.arrive


@dataclass(frozen=True)
class HoldLeg:
    """Waiting at interchange ``at`` for a free slot: occupies nothing, uses no flight."""

    at: str
    start: float
    end: float
    kind: Literal["hold"] = field(default="hold", init=False)

    @property
    def begin(self) -> float:
        return self.start

    @property
    def finish(self) -> float:
        return self.end


@dataclass(frozen=True)
class RideLeg:
    """A ride on ``route`` from stop ``from_`` to a later stop ``to``.

    The UAV occupies ``from_`` during ``[board, depart)`` while it waits for a vehicle
    (``depart - board >= wait(from_)``), then rides until ``arrive``. ``path``
    (optional) is the vehicle's road path from ``from_`` to ``to``: ids of
    :attr:`Plan.road` nodes.
    """

    route: str
    from_: str
    to: str
    board: float
    depart: float
    arrive: float
    kind: Literal["ride"] = field(default="ride", init=False)
    slots: int | None = None
    """Executed runs only: failed slots before a vehicle accepted (``depart − board`` is
    ``slots × slot_seconds`` of the plan's ``execution``); ``None`` in a plan."""
    path: tuple[str, ...] | None = None

    @property
    def begin(self) -> float:
        return self.board

    @property
    def finish(self) -> float:
        return self.arrive


Leg: TypeAlias = FlyLeg | HoldLeg | RideLeg


@dataclass(frozen=True)
class Subtask:
    """One delivery ``depot_from`` → ``package`` → ``depot_to`` (or a reposition)."""

    depot_from: str
    package: str | None
    depot_to: str
    start: float
    end: float
    legs: tuple[Leg, ...]

    @property
    def is_reposition(self) -> bool:
        return self.package is None


@dataclass(frozen=True)
class UavSchedule:
    """The subtasks of one UAV, in time order."""

    id: str
    subtasks: tuple[Subtask, ...]


@dataclass(frozen=True)
class Failure:
    """A package that was not delivered, with the reason and the UAV it was given to."""

    package: str
    uav: str | None
    reason: str


@dataclass(frozen=True)
class Plan:
    """A complete delivery plan in the ``uavhitch-plan`` v1 model.

    ``metrics`` always holds ``makespan``, ``delivered`` and ``failed`` (recomputed
    from the content by :meth:`build`); planners may add further deterministic
    metrics (never wall-clock times, which would break byte-identical output).

    ``crs`` (the CRS of ``x``/``y``, e.g. ``"EPSG:32719"``) and ``road`` (the road
    network) are optional; :func:`uavhitch.geometry.add_geometry` fills them, the
    nodes' lon/lat and road ids and the rides' road paths from a scenario.
    """

    planner: str
    params: PlanParams
    nodes: Mapping[str, PlanNode]
    routes: Mapping[str, PlanRoute]
    uavs: tuple[UavSchedule, ...]
    failed: tuple[Failure, ...]
    metrics: Mapping[str, float | int]
    execution: Mapping[str, Any] | None = None
    """Present when the plan records an executed run (:mod:`uavhitch.execute`): the
    policy, seed, run index, ``slot_seconds`` and the planned metrics. Times are then
    realised times, and a ride's ``depart − board`` is the realised wait, which may be
    shorter than the interchange's expected ``wait``."""
    crs: str | None = None
    road: PlanRoad | None = None

    @classmethod
    def build(
        cls,
        *,
        planner: str,
        params: PlanParams,
        nodes: Mapping[str, PlanNode],
        routes: Mapping[str, PlanRoute],
        uavs: Sequence[UavSchedule],
        failed: Sequence[Failure],
        extra_metrics: Mapping[str, float | int] | None = None,
        execution: Mapping[str, Any] | None = None,
    ) -> Plan:
        """Assemble a plan and compute its required metrics from its content."""
        ends = [s.end for u in uavs for s in u.subtasks]
        delivered = sum(1 for u in uavs for s in u.subtasks if s.package is not None)
        metrics: dict[str, float | int] = {
            "makespan": float(max(ends)) if ends else 0.0,
            "delivered": delivered,
            "failed": len(failed),
        }
        for key, value in (extra_metrics or {}).items():
            if key in metrics:
                raise InvalidInputError(f"extra metric {key!r} would overwrite a required one")
            metrics[key] = value
        return cls(
            planner=planner,
            params=params,
            nodes=dict(nodes),
            routes=dict(routes),
            uavs=tuple(uavs),
            failed=tuple(failed),
            metrics=metrics,
            execution=None if execution is None else dict(execution),
        )

    # ----------------------------------------------------------------- queries
    @property
    def makespan(self) -> float:
        return float(self.metrics["makespan"])

    @property
    def delivered(self) -> int:
        return int(self.metrics["delivered"])

    def subtasks(self) -> list[tuple[str, Subtask]]:
        """All ``(uav id, subtask)`` pairs in UAV order."""
        return [(u.id, s) for u in self.uavs for s in u.subtasks]

    def summary(self) -> str:
        """A few readable lines: planner, delivered / failed, makespan, rides."""
        rides = sum(isinstance(leg, RideLeg) for _, s in self.subtasks() for leg in s.legs)
        n_pkg = self.delivered + len(self.failed)
        lines = [
            f"planner    {self.planner}",
            f"packages   {n_pkg}: {self.delivered} delivered, {len(self.failed)} failed",
            f"UAVs       {len(self.uavs)}",
            f"makespan   {self.makespan:.1f} s",
            f"rides      {rides}",
        ]
        return "\n".join(lines)

    # ----------------------------------------------------------- serialization
    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready form of the plan, keys in the order of the format.

        The optional fields (``crs``, ``road``, lon/lat, road ids and paths) appear
        only when set, so a plan without them has exactly the version-1 form.
        """
        return self._as_dict(lazy_uavs=False)

    def _as_dict(self, *, lazy_uavs: bool) -> dict[str, Any]:
        """:meth:`to_dict`; with ``lazy_uavs`` the ``uavs`` entry is a :class:`_Uavs`
        that :func:`dumps_plan_dict` writes straight from the schedules (the same text
        as their dicts, without building ~10 dicts per delivery)."""
        out: dict[str, Any] = {
            "format": FORMAT,
            "version": VERSION,
            "planner": self.planner,
        }
        if self.crs is not None:
            out["crs"] = self.crs
        out["params"] = {
            "uav_speed": self.params.uav_speed,
            "flight_budget": self.params.flight_budget,
            "budget_mode": self.params.budget_mode,
            "capacity": self.params.capacity,
        }
        out["nodes"] = {nid: _node_to_dict(n) for nid, n in self.nodes.items()}
        out["routes"] = {rid: _route_to_dict(r) for rid, r in self.routes.items()}
        if self.road is not None:
            out["road"] = _road_to_dict(self.road)
        out["uavs"] = (
            _Uavs(self.uavs)
            if lazy_uavs
            else [
                {"id": u.id, "subtasks": [_subtask_to_dict(s) for s in u.subtasks]}
                for u in self.uavs
            ]
        )
        out["failed"] = [
            {"package": f.package, "uav": f.uav, "reason": f.reason} for f in self.failed
        ]
        out["metrics"] = dict(self.metrics)
        if self.execution is not None:
            out["execution"] = dict(self.execution)
        return out

    def to_json(self) -> str:
        """The plan as JSON text (deterministic: same plan, same bytes).

        Indented by one space per level like ``json.dumps(indent=1)``, except that the
        long arrays of the optional geometry (road columns, paths) stay on one line.
        """
        return dumps_plan_dict(self._as_dict(lazy_uavs=True))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Plan:
        """Read a plan from its JSON form; raise :class:`InvalidInputError` naming the field.

        This checks structure and types only; :func:`uavhitch.verify.verify_plan` checks
        the rules (timelines, flights, budgets, capacity).
        """
        r = _Reader(data, "plan")
        fmt = r.get("format", str)
        if fmt != FORMAT:
            raise InvalidInputError(f"plan.format must be {FORMAT!r}, got {fmt!r}")
        version = r.get("version", int)
        if version != VERSION:
            raise InvalidInputError(f"plan.version {version} is not supported (only {VERSION})")
        p = r.sub("params")
        mode = p.get("budget_mode", str)
        if mode not in BUDGET_MODES:
            raise InvalidInputError(
                f"plan.params.budget_mode must be 'per_leg' or 'round_trip', got {mode!r}"
            )
        params = PlanParams(
            uav_speed=p.number("uav_speed"),
            flight_budget=p.number("flight_budget"),
            budget_mode=mode,
            capacity=p.get("capacity", int),
        )
        crs = r.get("crs", str) if "crs" in r.data else None
        nodes: dict[str, PlanNode] = {}
        for nid, nr in r.sub("nodes").items():
            kind = nr.get("kind", str)
            if kind not in ("depot", "package", "interchange"):
                raise InvalidInputError(f"{nr.where}.kind must be depot, package or interchange")
            wait = nr.number("wait") if "wait" in nr.data else None
            payment = nr.number("payment") if "payment" in nr.data else None
            lon = nr.number("lon") if "lon" in nr.data else None
            lat = nr.number("lat") if "lat" in nr.data else None
            if (lon is None) != (lat is None):
                raise InvalidInputError(f"{nr.where}: give both lon and lat or neither")
            road_node = nr.get("road_node", str) if "road_node" in nr.data else None
            nodes[nid] = PlanNode(
                kind,
                nr.number("x"),
                nr.number("y"),
                wait,
                payment,
                lon=lon,
                lat=lat,
                road_node=road_node,
                release=nr.number("release") if "release" in nr.data else None,
            )
        routes: dict[str, PlanRoute] = {}
        for rid, rr in r.sub("routes").items():
            stops = tuple(rr.items_of("stops", str))
            times = tuple(
                _finite(t, f"{rr.where}.times") for t in rr.items_of("times", (int, float))
            )
            timetable: dict[str, Any] = {}
            if "departures" in rr.data:
                timetable["departures"] = tuple(
                    _finite(t, f"{rr.where}.departures")
                    for t in rr.items_of("departures", (int, float))
                )
            if "window" in rr.data:
                timetable["window"] = rr.number("window")
            if "wait" in rr.data:
                timetable["wait"] = tuple(
                    _finite(t, f"{rr.where}.wait") for t in rr.items_of("wait", (int, float))
                )
            path = tuple(rr.items_of("path", str)) if "path" in rr.data else None
            path_stops = tuple(rr.items_of("path_stops", int)) if "path_stops" in rr.data else None
            timing = rr.get("timing", str) if "timing" in rr.data else None
            if timing not in (None, "road", "given"):
                raise InvalidInputError(f"{rr.where}.timing must be 'road' or 'given'")
            routes[rid] = PlanRoute(
                stops, times, path=path, path_stops=path_stops, timing=timing, **timetable
            )
        road = _road_from(r.sub("road")) if "road" in r.data else None
        uavs = []
        for ur in r.list_of("uavs"):
            subtasks = []
            for sr in ur.list_of("subtasks"):
                package = sr.get("package", (str, type(None)))
                legs = tuple(_leg_from(lr) for lr in sr.list_of("legs"))
                subtasks.append(
                    Subtask(
                        depot_from=sr.get("depot_from", str),
                        package=package,
                        depot_to=sr.get("depot_to", str),
                        start=sr.number("start"),
                        end=sr.number("end"),
                        legs=legs,
                    )
                )
            uavs.append(UavSchedule(ur.get("id", str), tuple(subtasks)))
        failed = tuple(
            Failure(
                fr.get("package", str),
                fr.get("uav", (str, type(None))) if "uav" in fr.data else None,
                fr.get("reason", str),
            )
            for fr in r.list_of("failed")
        )
        mr = r.sub("metrics")
        metrics: dict[str, float | int] = {}
        for key in mr.data:
            value = mr.data[key]
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InvalidInputError(f"plan.metrics.{key} must be a number")
            _finite(value, f"plan.metrics.{key}")
            metrics[key] = value
        for key in ("makespan", "delivered", "failed"):
            if key not in metrics:
                raise InvalidInputError(f"plan.metrics.{key} is missing")
        execution = r.sub("execution").data if "execution" in r.data else None
        return cls(
            planner=r.get("planner", str),
            params=params,
            nodes=nodes,
            routes=routes,
            uavs=tuple(uavs),
            failed=failed,
            metrics=metrics,
            execution=execution,
            crs=crs,
            road=road,
        )

    @classmethod
    def from_json(cls, text: str) -> Plan:
        """Parse JSON text; anything but a plan raises :class:`InvalidInputError`.

        Malformed JSON, nesting deeper than the parser's recursion limit, integers
        longer than Python converts (4,300 digits) and a top level that is not an
        object are all reported as :class:`InvalidInputError`, never as another
        exception. A leading byte-order mark is ignored.
        """
        if not isinstance(text, str):
            raise InvalidInputError(f"plan text must be a str, got {type(text).__name__}")
        text = text.removeprefix("\ufeff")
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InvalidInputError(f"plan is not valid JSON: {exc}") from None
        except RecursionError:
            raise InvalidInputError("plan is not a plan: JSON nested too deeply") from None
        except ValueError as exc:  # e.g. an integer beyond the int conversion limit
            raise InvalidInputError(f"plan is not valid JSON: {exc}") from None
        if not isinstance(data, dict):
            raise InvalidInputError("plan must be a JSON object")
        try:
            return cls.from_dict(data)
        except RecursionError:  # pragma: no cover - from_dict does not recurse deeply
            raise InvalidInputError("plan is not a plan: nested too deeply") from None


def write_plan(plan: Plan, path: str | Path) -> None:
    """Write ``plan`` as JSON to ``path``, atomically.

    The text goes to a temporary file in the same folder, is flushed to disk and
    renamed over ``path`` (:func:`uavhitch._io.atomic_write`): a write that fails
    midway leaves the previous file as it was.

    Raises
    ------
    OSError
        When the folder cannot be written (the previous file is then unchanged).
    """
    atomic_write(path, plan.to_json())


def read_plan(path: str | Path) -> Plan:
    """Read a plan file.

    Raises
    ------
    InvalidInputError
        For every file that is not a readable ``uavhitch-plan``: missing, a folder,
        unreadable, not UTF-8 (a byte-order mark is accepted), not JSON, nested too
        deeply, or with a missing or ill-typed field (the message names it). No other
        exception escapes.
    """
    source = Path(path)
    try:
        raw = source.read_bytes()
    except IsADirectoryError:
        raise InvalidInputError(f"{source}: is a directory, not a plan file") from None
    except OSError as exc:
        raise InvalidInputError(f"cannot read plan file {source}: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InvalidInputError(
            f"{source} is not a plan: it is not UTF-8 text (byte {exc.start})"
        ) from None
    return Plan.from_json(text)


# ------------------------------------------------------------------ helpers


def _route_to_dict(route: PlanRoute) -> dict[str, Any]:
    data: dict[str, Any] = {"stops": list(route.stops), "times": list(route.times)}
    if route.departures is not None:
        data["departures"] = list(route.departures)
    if route.window is not None:
        data["window"] = route.window
    if route.wait is not None:
        data["wait"] = list(route.wait)
    if route.path is not None:
        data["path"] = _Inline(route.path)
    if route.path_stops is not None:
        data["path_stops"] = _Inline(route.path_stops)
    if route.timing is not None:
        data["timing"] = route.timing
    return data


def _node_to_dict(n: PlanNode) -> dict[str, Any]:
    d: dict[str, Any] = {"kind": n.kind, "x": n.x, "y": n.y}
    if n.wait is not None:
        d["wait"] = n.wait
    if n.payment is not None:
        d["payment"] = n.payment
    if n.lon is not None and n.lat is not None:
        d["lon"] = n.lon
        d["lat"] = n.lat
    if n.road_node is not None:
        d["road_node"] = n.road_node
    if n.release is not None:
        d["release"] = n.release
    return d


def _road_to_dict(road: PlanRoad) -> dict[str, Any]:
    nodes: dict[str, Any] = {"id": _Inline(road.ids), "x": _Inline(road.x), "y": _Inline(road.y)}
    if road.lon is not None and road.lat is not None:
        nodes["lon"] = _Inline(road.lon)
        nodes["lat"] = _Inline(road.lat)
    return {
        "id_kind": road.id_kind,
        "nodes": nodes,
        "edges": {
            "u": _Inline(road.u),
            "v": _Inline(road.v),
            "length": _Inline(road.length),
            "travel_time": _Inline(road.travel_time),
        },
    }


def _road_from(r: _Reader) -> PlanRoad:
    nr, er = r.sub("nodes"), r.sub("edges")
    ids = tuple(nr.items_of("id", str))

    def column(key: str) -> tuple[float, ...]:
        values = tuple(float(v) for v in nr.items_of(key, (int, float)))
        if len(values) != len(ids) or not all(math.isfinite(v) for v in values):
            raise InvalidInputError(f"{nr.where}.{key} must hold {len(ids)} finite numbers")
        return values

    if ("lon" in nr.data) != ("lat" in nr.data):
        raise InvalidInputError(f"{nr.where}: give both lon and lat or neither")
    has_lonlat = "lon" in nr.data
    u = tuple(er.items_of("u", int))
    v = tuple(er.items_of("v", int))
    length = tuple(float(x) for x in er.items_of("length", (int, float)))
    travel = tuple(float(x) for x in er.items_of("travel_time", (int, float)))
    if not len(u) == len(v) == len(length) == len(travel):
        raise InvalidInputError(f"{er.where}: u, v, length and travel_time differ in length")
    if any(not 0 <= k < len(ids) for k in (*u, *v)):
        raise InvalidInputError(f"{er.where}: u and v must be node indices 0..{len(ids) - 1}")
    return PlanRoad(
        id_kind=r.get("id_kind", str),
        ids=ids,
        x=column("x"),
        y=column("y"),
        lon=column("lon") if has_lonlat else None,
        lat=column("lat") if has_lonlat else None,
        u=u,
        v=v,
        length=length,
        travel_time=travel,
    )


class _Inline(list):
    """A JSON array written on one line by :func:`dumps_plan_dict`."""


_INLINE_TOKEN = "\\u0000uavhitch-inline-"  # how json.dumps writes the placeholders


def dumps_plan_dict(data: Mapping[str, Any]) -> str:
    """JSON text of a plan dict: ``json.dumps(indent=1)`` with :class:`_Inline` arrays on one line.

    The text is exactly that of ``json.dumps(data, indent=1, allow_nan=False)`` with
    each :class:`_Inline` array replaced by its ``json.dumps`` one-line form (checked
    by the tests). ``json.dumps`` with an indent runs the pure-Python encoder (the C
    one only writes unindented text), about 3 µs per value; :func:`_write_indented`
    writes the same bytes with one ``join`` per container, the strings escaped by the
    C function ``json`` uses. Anything it does not know (keys that are not strings,
    other types) falls back to ``json.dumps``.
    """
    out: list[str] = []
    try:
        _write_indented(data, "\n", out)
    except _Unusual:
        return _dumps_slow(data)
    return "".join(out) + "\n"


class _Unusual(Exception):
    """A value :func:`_write_indented` leaves to ``json.dumps``."""


_escape = json.encoder.encode_basestring_ascii
_float_repr = float.__repr__
_int_repr = int.__repr__


def _scalar(v: Any) -> str | None:
    """The JSON text of a scalar as ``json.dumps`` writes it; ``None`` for a container."""
    t = type(v)
    if t is str:
        return _escape(v)
    if t is float:
        if v != v or v in (math.inf, -math.inf):
            raise ValueError(f"Out of range float values are not JSON compliant: {v!r}")
        return _float_repr(v)
    if t is int:
        return _int_repr(v)
    if v is True:
        return "true"
    if v is False:
        return "false"
    if v is None:
        return "null"
    if t is dict or t is list or t is _Inline or t is _Uavs:
        return None
    raise _Unusual


_FLAT = frozenset({str, float, int, bool, type(None)})
_FLAT_ENCODERS: dict[str, Any] = {}


def _no_default(value: Any) -> Any:
    raise _Unusual


def _flat_encoder(inner: str) -> Any:
    """``json``'s C encoder writing a dict of scalars with the items separated by
    ``,`` + ``inner`` (the newline and indentation of their level): the bytes of
    ``json.dumps(indent=1)`` for it, minus the first and last line breaks."""
    enc = _FLAT_ENCODERS.get(inner)
    if enc is None:
        make = json.encoder.c_make_encoder  # type: ignore[attr-defined]
        if make is None:  # pragma: no cover - CPython always has the C encoder
            raise _Unusual
        enc = _FLAT_ENCODERS[inner] = make(
            None, _no_default, _escape, None, ": ", "," + inner, False, False, False
        )
    return enc


def _write_indented(value: Any, nl: str, out: list[str]) -> None:
    """Append the ``indent=1`` JSON text of ``value``; ``nl`` is the newline and the
    indentation of its level."""
    t = type(value)
    if t is _Inline:
        out.append(json.dumps(list(value), allow_nan=False))
        return
    if t is _Uavs:
        out.append(_uavs_text(value, nl))
        return
    if t is dict:
        if not value:
            out.append("{}")
            return
        inner = nl + " "
        if all(type(v) in _FLAT for v in value.values()):
            # a dict of scalars (a leg, a node): the C encoder with this level's separator
            flat = "".join(_flat_encoder(inner)(value, 0))
            out.append("{" + inner + flat[1:-1] + nl + "}")
            return
        parts = []
        for k, v in value.items():
            if type(k) is not str:
                raise _Unusual
            tv = type(v)
            text: str | None
            if tv is str:
                text = _escape(v)
            elif tv is float and v - v == 0.0:  # finite
                text = _float_repr(v)
            elif tv is int:
                text = _int_repr(v)
            else:
                text = _scalar(v)
                if text is None:
                    sub: list[str] = []
                    _write_indented(v, inner, sub)
                    text = "".join(sub)
            parts.append(_escape(k) + ": " + text)
        out.append("{" + inner + ("," + inner).join(parts) + nl + "}")
        return
    if t is list:
        if not value:
            out.append("[]")
            return
        inner = nl + " "
        parts = []
        for v in value:
            item = _scalar(v)
            if item is None:
                sub = []
                _write_indented(v, inner, sub)
                item = "".join(sub)
            parts.append(item)
        out.append("[" + inner + ("," + inner).join(parts) + nl + "]")
        return
    last = _scalar(value)
    if last is None:  # pragma: no cover - containers are handled above
        raise _Unusual
    out.append(last)


class _Uavs(list):
    """A plan's :class:`UavSchedule` list that :func:`dumps_plan_dict` writes directly."""

    def dicts(self) -> list[dict[str, Any]]:
        """The schedules' JSON form, as :meth:`Plan.to_dict` gives it."""
        return [{"id": u.id, "subtasks": [_subtask_to_dict(s) for s in u.subtasks]} for u in self]


def _text(v: Any) -> str:
    """The JSON text of a scalar field (``_Unusual`` for anything else)."""
    t = type(v)
    if t is str:
        return _escape(v)
    if t is float and v - v == 0.0:  # finite
        return _float_repr(v)
    text = _scalar(v)
    if text is None:
        raise _Unusual
    return text


def _template(inner: str, first: str | None, *keys: str) -> str:
    """``{`` and ``"key": %s`` per key, each on a line ``inner``, for a ``%`` format."""
    items = ([first] if first is not None else []) + [f'"{k}": %s' for k in keys]
    return "{" + inner + ("," + inner).join(items)


def _uavs_text(uavs: _Uavs, nl: str) -> str:
    """The ``indent=1`` text of ``[{"id": ..., "subtasks": [...]}, ...]`` at the level
    whose newline and indentation is ``nl``: byte for byte what :func:`_write_indented`
    writes for :meth:`_Uavs.dicts` (checked by the tests), with one ``%`` format per leg
    instead of a dict per leg."""
    if not uavs:
        return "[]"
    i1, i2, i3, i4, i5, i6 = (nl + " " * k for k in range(1, 7))
    fly = _template(i6, '"kind": "fly"', "from", "to", "depart", "arrive") + i5 + "}"
    hold = _template(i6, '"kind": "hold"', "at", "start", "end") + i5 + "}"
    ride = _template(i6, '"kind": "ride"', "route", "from", "to", "board", "depart", "arrive")
    sub_head = _template(i4, None, "depot_from", "package", "depot_to", "start", "end")
    sub_head += "," + i4 + '"legs": '
    leg_sep, sub_sep, uav_sep = "," + i5, "," + i3, "," + i1
    text, esc, rep = _text, _escape, _float_repr
    uav_parts = []
    for u in uavs:
        sub_parts = []
        for s in u.subtasks:
            leg_parts = []
            for leg in s.legs:
                tl = type(leg)
                if tl is FlyLeg:
                    a, b, t0, t1 = leg.from_, leg.to, leg.depart, leg.arrive
                    if (  # the common case inline: two ids and two finite floats
                        type(t0) is float
                        and type(t1) is float
                        and t0 - t0 == 0.0
                        and t1 - t1 == 0.0
                        and type(a) is str
                        and type(b) is str
                    ):
                        leg_parts.append(fly % (esc(a), esc(b), rep(t0), rep(t1)))
                    else:
                        leg_parts.append(fly % (text(a), text(b), text(t0), text(t1)))
                elif tl is HoldLeg:
                    leg_parts.append(hold % (text(leg.at), text(leg.start), text(leg.end)))
                elif tl is RideLeg:
                    head = ride % (
                        text(leg.route),
                        text(leg.from_),
                        text(leg.to),
                        text(leg.board),
                        text(leg.depart),
                        text(leg.arrive),
                    )
                    if leg.slots is not None:
                        head += "," + i6 + '"slots": ' + text(leg.slots)
                    if leg.path is not None:
                        head += "," + i6 + '"path": ' + json.dumps(list(leg.path), allow_nan=False)
                    leg_parts.append(head + i5 + "}")
                else:
                    raise _Unusual
            legs = "[" + i5 + leg_sep.join(leg_parts) + i4 + "]" if leg_parts else "[]"
            sub_parts.append(
                sub_head
                % (
                    text(s.depot_from),
                    text(s.package),
                    text(s.depot_to),
                    text(s.start),
                    text(s.end),
                )
                + legs
                + i3
                + "}"
            )
        subs = "[" + i3 + sub_sep.join(sub_parts) + i2 + "]" if sub_parts else "[]"
        uav_parts.append(
            "{" + i2 + '"id": ' + text(u.id) + "," + i2 + '"subtasks": ' + subs + i1 + "}"
        )
    return "[" + i1 + uav_sep.join(uav_parts) + nl + "]"


def _dumps_slow(data: Mapping[str, Any]) -> str:
    """:func:`dumps_plan_dict` through ``json.dumps`` (placeholders for the inline arrays)."""
    inline: list[list[Any]] = []

    def swap(value: Any) -> Any:
        if isinstance(value, _Uavs):
            return [swap(u) for u in value.dicts()]
        if isinstance(value, _Inline):
            inline.append(list(value))
            return f"\x00uavhitch-inline-{len(inline) - 1}"
        if isinstance(value, dict):
            return {k: swap(v) for k, v in value.items()}
        if isinstance(value, list):
            return [swap(v) for v in value]
        return value

    swapped = swap(data)
    text = json.dumps(swapped, indent=1, allow_nan=False)
    if not inline:
        return text + "\n"
    if text.count(_INLINE_TOKEN) != len(inline):
        return json.dumps(data, indent=1, allow_nan=False) + "\n"
    pieces = text.split('"' + _INLINE_TOKEN)
    out = [pieces[0]]
    for piece in pieces[1:]:
        number, _, rest = piece.partition('"')
        out.append(json.dumps(inline[int(number)], allow_nan=False))
        out.append(rest)
    return "".join(out) + "\n"


def _leg_to_dict(leg: Leg) -> dict[str, Any]:
    if isinstance(leg, FlyLeg):
        return {
            "kind": "fly",
            "from": leg.from_,
            "to": leg.to,
            "depart": leg.depart,
            "arrive": leg.arrive,
        }
    if isinstance(leg, HoldLeg):
        return {"kind": "hold", "at": leg.at, "start": leg.start, "end": leg.end}
    d: dict[str, Any] = {
        "kind": "ride",
        "route": leg.route,
        "from": leg.from_,
        "to": leg.to,
        "board": leg.board,
        "depart": leg.depart,
        "arrive": leg.arrive,
    }
    if leg.slots is not None:
        d["slots"] = leg.slots
    if leg.path is not None:
        d["path"] = _Inline(leg.path)
    return d


def _subtask_to_dict(s: Subtask) -> dict[str, Any]:
    return {
        "depot_from": s.depot_from,
        "package": s.package,
        "depot_to": s.depot_to,
        "start": s.start,
        "end": s.end,
        "legs": [_leg_to_dict(leg) for leg in s.legs],
    }


def _leg_from(r: _Reader) -> Leg:
    kind = r.get("kind", str)
    if kind == "fly":
        return FlyLeg(r.get("from", str), r.get("to", str), r.number("depart"), r.number("arrive"))
    if kind == "hold":
        return HoldLeg(r.get("at", str), r.number("start"), r.number("end"))
    if kind == "ride":
        return RideLeg(
            r.get("route", str),
            r.get("from", str),
            r.get("to", str),
            r.number("board"),
            r.number("depart"),
            r.number("arrive"),
            slots=r.get("slots", int) if "slots" in r.data else None,
            path=tuple(r.items_of("path", str)) if "path" in r.data else None,
        )
    raise InvalidInputError(f"{r.where}.kind must be fly, hold or ride, got {kind!r}")


def _finite(value: float, where: str) -> float:
    try:
        x = float(value)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        raise InvalidInputError(f"{where} must hold finite numbers")
    return x


class _Reader:
    """Typed access to a JSON object that names the failing field in its errors."""

    def __init__(self, data: Any, where: str) -> None:
        if not isinstance(data, dict):
            raise InvalidInputError(f"{where} must be an object")
        self.data: dict[str, Any] = data
        self.where = where

    def get(self, key: str, types: type | tuple[type, ...]) -> Any:
        if key not in self.data:
            raise InvalidInputError(f"{self.where}.{key} is missing")
        value = self.data[key]
        # bool is an int in Python but never a valid number or id here
        if isinstance(value, bool) or not isinstance(value, types):
            raise InvalidInputError(
                f"{self.where}.{key} has the wrong type ({type(value).__name__})"
            )
        return value

    def number(self, key: str) -> float:
        try:
            value = float(self.get(key, (int, float)))
        except OverflowError:  # an integer beyond the float range
            value = math.inf
        if not math.isfinite(value):
            raise InvalidInputError(f"{self.where}.{key} must be finite")
        return value

    def sub(self, key: str) -> _Reader:
        return _Reader(self.get(key, dict), f"{self.where}.{key}")

    def items(self) -> list[tuple[str, _Reader]]:
        return [(k, _Reader(v, f"{self.where}.{k}")) for k, v in self.data.items()]

    def list_of(self, key: str) -> list[_Reader]:
        values = self.get(key, list)
        return [_Reader(v, f"{self.where}.{key}[{i}]") for i, v in enumerate(values)]

    def items_of(self, key: str, types: type | tuple[type, ...]) -> list[Any]:
        values = self.get(key, list)
        for i, v in enumerate(values):
            if isinstance(v, bool) or not isinstance(v, types):
                raise InvalidInputError(f"{self.where}.{key}[{i}] has the wrong type")
        return values
