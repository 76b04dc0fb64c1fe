"""The independent checker of ``uavhitch-plan`` files (version 1).

:func:`verify_plan` recomputes every claim of a plan from the plan alone — distances
from the node coordinates, flight times from the UAV speed, ride times from the route
timetables, interchange occupancy from the ride legs — and lists every rule that the
plan breaks. It works on the raw JSON object on its own code path: it never calls a
planner, the road network or :meth:`uavhitch.plan.Plan.from_dict`, so a bug in one of
them cannot hide a bad plan. Missing or ill-typed fields are reported like any other
violation (the structural rules of ``uavhitch/data/plan.schema.json``, plus finite
numbers), never raised.

The rules, numbered as in the plan format's description (``plan-format.md``):

1. Every package node is delivered by exactly one subtask or listed once in
   ``failed`` with a non-empty reason; every package a subtask or failure names is a
   package node (constraint P2:3 of the paper: one path per ``dg`` and ``gd'``).
2. A UAV's subtasks are in time order, do not overlap, start at the depot where the
   previous one ended; ``depot_from``/``depot_to`` are depot nodes; ``start <= end``;
   no time is before t = 0.
3. Legs chain: each leg begins where, and no earlier than, the previous one ended; the
   first departs ``depot_from`` at or after ``start``; the last arrives at ``depot_to``
   at ``end``; a delivery has a leg that arrives at its package.
4. Flights: ``arrive − depart = distance / uav_speed`` (straight line in the plane).
5. Holds are at interchanges and ``end >= start``; they occupy nothing.
6. Rides: ``from`` and a later ``to`` are stops of the route; ``depart − board >=
   wait(from)``; ``arrive − depart = times[to] − times[from]``. Routes have as many
   times as stops, non-decreasing, and their stops are interchange nodes. On a
   scheduled route (``departures`` and ``window``) wait(from) is the route's
   timetable wait at that stop, recomputed here (and a given ``wait`` list checked).
7. Flight budget T̄ (constraint P2:4; Algorithm 3, line 4): in ``per_leg`` mode the
   flight time d → g and g → d' are each at most T̄/2, in ``round_trip`` mode their sum
   is at most T̄; a reposition flies at most T̄ in both modes. Flight time is recomputed
   from distances, not read from the leg times.
8. Capacity C̄ (constraint P2:2): at no instant do more than C̄ distinct UAVs occupy one
   interchange, a ride occupying ``from`` during the half-open ``[board, depart)``.
9. Metrics: ``makespan`` is the latest ``end`` of any subtask (0 without subtasks);
   ``delivered`` counts the delivering subtasks, ``failed`` the entries of ``failed``.
   The optional metrics are recomputed from the legs: ``rides`` (ride legs),
   ``total_flight_time`` / ``total_ride_time`` / ``total_wait_time`` /
   ``total_hold_time`` (sums of leg durations), ``mean_delivery_time`` and
   ``mean_subtask_time`` (means over deliveries), ``expected_payment`` (the sum over
   rides on routes without a timetable of the boarding interchange's ``payment``:
   Stage I pays crowdsourced vehicles, not buses); any other metric is a violation
   because it cannot be checked. ``plan-format.md`` gives each formula.

An executed run (:mod:`uavhitch.execute`) is a plan with an ``execution`` object: its
times are realised, so rule 6's ``depart − board >= wait(from)`` (the *expected* wait)
does not apply; instead ``depart >= board``, and when a ride records ``slots`` (failed
slots before a vehicle accepted) and ``execution.slot_seconds`` is given, ``depart −
board = slots × slot_seconds``. Every other rule applies unchanged: an executed run
must keep the capacity and the flight budget like any plan.

10–13. The optional geometry, when present (:mod:`uavhitch._verify_geometry`): lon/lat
   consistent with x/y in the plan's UTM ``crs``; the ``road`` network well formed,
   no edge shorter than its chord; route and ride ``path`` real road paths through
   their stops whose travel time (each edge's length at its speed) matches the
   timetable and the ride time.

A package node may carry ``release`` (s, >= 0): the subtask that delivers it starts no
earlier (packages released during the day, :mod:`uavhitch.online`).

Beyond the format's page it also checks that UAV ids are unique and that a failure's
``uav``, when given, is one of the plan's UAVs.

Decisions taken where the format is silent:

- A subtask without legs is valid only as a no-op reposition: ``package`` null,
  ``depot_from == depot_to`` and ``start == end``. Any other subtask needs legs.
- A leg may begin later than the previous one ended (the UAV waits where it is); a
  subtask may begin later than the previous subtask ended.
- Tolerances: durations (flights, rides, waits, budgets, makespan) may differ from the
  recomputed value by ``max(rel_tol * |expected|, abs_tol)``; time stamps (chaining,
  ordering, ``end``) by ``abs_tol`` (a relative tolerance on a time stamp would depend
  on the arbitrary time origin). Occupancy overlaps shorter than ``abs_tol`` are not
  counted, so that two intervals that touch up to rounding do not conflict.
- A route may visit a stop more than once; a ride is then valid if any occurrence of
  ``from`` precedes an occurrence of ``to`` with the matching ride time.
- Indices in messages count from 0: ``uavs[2] (u2) subtask 3 leg 1`` is the second leg
  of the fourth subtask of the third UAV, whose id is ``u2``.
"""

from __future__ import annotations

import itertools
import json
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uavhitch._gc import collect_less
from uavhitch._verify_geometry import check_geometry
from uavhitch.errors import InvalidInputError, PlanInvalidError
from uavhitch.plan import Plan
from uavhitch.types import BUDGET_MODES

__all__ = [
    "VerificationReport",
    "check_plan",
    "load_plan_data",
    "verify_plan",
    "verify_report",
]

logger = logging.getLogger(__name__)

_FORMAT = "uavhitch-plan"
_VERSION = 1
_TOP_KEYS = (
    "format",
    "version",
    "planner",
    "params",
    "nodes",
    "routes",
    "uavs",
    "failed",
    "metrics",
)
_NODE_KINDS = ("depot", "package", "interchange")
_LEG_FIELDS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    # kind: (string fields, number fields)
    "fly": (("from", "to"), ("depart", "arrive")),
    "hold": (("at",), ("start", "end")),
    "ride": (("route", "from", "to"), ("board", "depart", "arrive")),
}

PlanSource = Plan | Mapping[str, Any] | str | Path

#: The optional metrics of the format and how each is recomputed (rule 9).
_METRIC_RULES: dict[str, str] = {
    "rides": "the number of ride legs",
    "mean_delivery_time": "the mean over deliveries of (first arrival at the package − start)",
    "mean_subtask_time": "the mean over deliveries of (end − start)",
    "total_flight_time": "the sum over fly legs of (arrive − depart)",
    "total_ride_time": "the sum over ride legs of (arrive − depart)",
    "total_wait_time": "the sum over ride legs of (depart − board)",
    "total_hold_time": "the sum over hold legs of (end − start)",
    "expected_payment": "the sum over ride legs on unscheduled routes of payment(from)",
}
_OPTIONAL_METRICS = tuple(_METRIC_RULES)
_METRICS = ("makespan", "delivered", "failed", *_OPTIONAL_METRICS)
#: Records of an executed run (a plan with ``execution``): what happened during the
#: run (random prices, the policy's replans, moves, re-routes and ground holds), not
#: recomputable from the file; only their type and sign are checked. ``True``: an
#: integer count.
_EXECUTION_RECORDS = {
    "planned_makespan": False,
    "payment": False,
    "replans": True,
    "moves": True,
    "reroutes": True,
    "ground_hold_time": False,
}


@dataclass(frozen=True)
class VerificationReport:
    """What :func:`verify_report` found: the violations and the recomputed metrics.

    ``delivered``, ``failed`` and ``makespan`` are recomputed from the plan's content
    (the number of delivering subtasks, of ``failed`` entries, and the latest subtask
    end), not copied from its ``metrics``.
    """

    violations: tuple[str, ...]
    delivered: int
    failed: int
    makespan: float

    @property
    def valid(self) -> bool:
        """True when the plan breaks no rule."""
        return not self.violations

    def summary(self) -> str:
        """One line: ``valid: N delivered, F failed, makespan X s`` or the violation count."""
        if self.valid:
            return (
                f"valid: {self.delivered} delivered, {self.failed} failed, "
                f"makespan {_fmt(self.makespan)} s"
            )
        n = len(self.violations)
        return f"invalid: {n} violation{'s' if n != 1 else ''}"


def verify_plan(plan: PlanSource, *, rel_tol: float = 1e-6, abs_tol: float = 1e-6) -> list[str]:
    """List every rule of the plan format that ``plan`` breaks (empty list: valid).

    Parameters
    ----------
    plan
        A :class:`~uavhitch.plan.Plan`, its JSON object (a mapping), JSON text, or the
        path of a plan file. A ``str`` that starts with ``{`` or ``[`` is JSON text, any
        other ``str`` a path.
    rel_tol
        Relative tolerance on durations (flights, rides, waits, budgets, makespan).
    abs_tol
        Absolute tolerance on time stamps, and the floor of the tolerance on durations
        (so that zero-length flights have one).

    Returns
    -------
    list[str]
        One message per violation, each naming the place, e.g.
        ``uavs[2] (u2) subtask 3 leg 1 (fly i4→g7): arrive − depart = 12.0 s but
        distance/speed = 13.5 s``.

    Raises
    ------
    InvalidInputError
        When ``plan`` cannot be read, is not JSON, or is not a ``uavhitch-plan`` object
        at all (top level not an object, ``format`` missing or different); also for
        negative or non-finite tolerances.

    Examples
    --------
    >>> verify_plan('{"format": "uavhitch-plan"}')[:2]
    ["plan: 'version' is missing", "plan: 'planner' is missing"]
    """
    return list(verify_report(plan, rel_tol=rel_tol, abs_tol=abs_tol).violations)


def check_plan(plan: PlanSource, *, rel_tol: float = 1e-6, abs_tol: float = 1e-6) -> None:
    """Raise :class:`~uavhitch.errors.PlanInvalidError` listing every violation, if any.

    Parameters are those of :func:`verify_plan`, which this wraps.

    Raises
    ------
    PlanInvalidError
        When the plan breaks at least one rule; ``violations`` holds the messages.
    InvalidInputError
        When ``plan`` is not a readable ``uavhitch-plan`` object at all.
    """
    violations = verify_plan(plan, rel_tol=rel_tol, abs_tol=abs_tol)
    if violations:
        raise PlanInvalidError(violations)


@collect_less()
def verify_report(
    plan: PlanSource, *, rel_tol: float = 1e-6, abs_tol: float = 1e-6
) -> VerificationReport:
    """Verify ``plan`` and also return the recomputed delivered / failed / makespan.

    Parameters and errors are those of :func:`verify_plan`.
    """
    for name, value in (("rel_tol", rel_tol), ("abs_tol", abs_tol)):
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
            or value < 0
        ):
            raise InvalidInputError(f"{name} must be a finite number >= 0, got {value!r}")
    data = load_plan_data(plan)
    report = _Checker(data, float(rel_tol), float(abs_tol)).run()
    logger.debug("verified plan: %d violations", len(report.violations))
    return report


def load_plan_data(plan: PlanSource) -> Mapping[str, Any]:
    """The raw JSON object of a plan given as a Plan, mapping, JSON text or path.

    Only checks that the result is an object whose ``format`` is ``uavhitch-plan``;
    everything else is left to :func:`verify_plan`.

    Raises
    ------
    InvalidInputError
        The file cannot be read, is not JSON, or is not a ``uavhitch-plan`` object.
    """
    source: str
    data: Any
    if isinstance(plan, Plan):
        data, source = plan.to_dict(), "plan"
    elif type(plan) is dict or isinstance(plan, Mapping):
        data, source = plan, "plan"
    elif isinstance(plan, Path) or (
        isinstance(plan, str) and not plan.lstrip().startswith(("{", "["))
    ):
        path = Path(plan)
        source = str(path)
        try:
            text = path.read_text(encoding="utf-8-sig")
        except UnicodeDecodeError:
            raise InvalidInputError(f"{source} is not a plan: it is not UTF-8 text") from None
        except OSError as exc:
            raise InvalidInputError(
                f"cannot read plan file {source}: {exc.strerror or exc}"
            ) from None
        data = _parse_json(text, source)
    elif isinstance(plan, str):
        source = "plan text"
        data = _parse_json(plan, source)
    else:
        raise InvalidInputError(
            f"cannot verify a {type(plan).__name__}: give a Plan, a mapping, JSON text or a path"
        )
    if not (type(data) is dict or isinstance(data, Mapping)):
        raise InvalidInputError(
            f"{source} is not a uavhitch plan: its top level is {_json_type(data)}, not an object"
        )
    if "format" not in data:
        raise InvalidInputError(f"{source} is not a uavhitch plan: it has no 'format' field")
    if data["format"] != _FORMAT:
        raise InvalidInputError(
            f"{source} is not a uavhitch plan: format is {_show(data['format'])}, "
            f"expected {_FORMAT!r}"
        )
    return data


# --------------------------------------------------------------------- helpers


def _parse_json(text: str, source: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidInputError(
            f"{source} is not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})"
        ) from None
    except RecursionError:
        raise InvalidInputError(f"{source} is not a plan: JSON nested too deeply") from None
    except ValueError as exc:  # e.g. an integer beyond Python's int conversion limit
        raise InvalidInputError(f"{source} is not valid JSON: {exc}") from None


def _fmt(x: float) -> str:
    """A number for messages: up to 10 significant digits, always with a decimal point."""
    s = f"{x:.10g}"
    if s.lstrip("-").isdigit():
        s += ".0"
    return s


def _a(word: str) -> str:
    """``word`` with its indefinite article: "a depot", "an interchange"."""
    return f"{'an' if word[:1] in 'aeiou' else 'a'} {word}"


def _json_type(x: Any) -> str:
    if x is None:
        return "null"
    if isinstance(x, bool):
        return "a boolean"
    if isinstance(x, (int, float)):
        return "a number"
    if isinstance(x, str):
        return "a string"
    if type(x) is dict or isinstance(x, Mapping):
        return "an object"
    if isinstance(x, (list, tuple)):
        return "an array"
    return f"a {type(x).__name__}"


def _show(x: Any) -> str:
    """A short description of a JSON value for messages."""
    if x is None:
        return "null"
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, str):
        r = repr(x)
        return r if len(r) <= 40 else r[:37] + "...'"
    if isinstance(x, (int, float)):
        return repr(x)
    return _json_type(x)


def _is_num(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _finite(x: float) -> bool:
    try:
        return math.isfinite(float(x))
    except OverflowError:
        return False


def _is_array(x: Any) -> bool:
    return isinstance(x, (list, tuple))


@dataclass
class _Params:
    speed: float | None = None
    budget: float | None = None
    mode: str | None = None
    capacity: int | None = None


@dataclass
class _Node:
    kind: str | None
    x: float | None
    y: float | None
    wait: float | None
    payment: float | None = None
    release: float | None = None


@dataclass
class _Route:
    stops: list[str] | None
    times: list[float] | None
    wait: list[float] | None = None  # a scheduled route: recomputed from its timetable
    departures: list[float] | None = None  # a scheduled route's trips (first stop)
    window: float | None = None
    scheduled: bool = False  # has a timetable: a bus, not a paid crowdsourced vehicle


_BEGIN_KEY = {"fly": "depart", "hold": "start", "ride": "board"}
_FINISH_KEY = {"fly": "arrive", "hold": "end", "ride": "arrive"}


class _Leg:
    """One leg as read: its kind, the well-formed fields, and where it is.

    ``label`` (``uavs[2] (u2) subtask 3 leg 1 (fly i4→g7)``) is made only when a
    message needs it: a plan of 100,000 deliveries has 200,000 legs and, when valid,
    not one message.
    """

    __slots__ = (
        "_label",
        "_where",
        "begin",
        "begin_at",
        "end_at",
        "fields",
        "finish",
        "flight",
        "kind",
    )
    _label: str | None
    _where: tuple[tuple[str, int] | None, Mapping[str, Any] | None]

    def __init__(
        self,
        kind: str | None,
        fields: dict[str, Any],
        *,
        label: str | None = None,
        where: tuple[str, int] | None = None,
        raw: Mapping[str, Any] | None = None,
    ) -> None:
        self.kind = kind
        self.fields = fields  # well-formed fields only (strings and finite floats)
        self._label = label
        self._where = (where, raw)
        # fields holds strings under string keys and floats under number keys only
        get = fields.get
        if kind == "hold":
            self.begin_at: str | None = get("at")
            self.end_at: str | None = self.begin_at
        else:
            self.begin_at, self.end_at = get("from"), get("to")
        self.begin: float | None = get(_BEGIN_KEY[kind]) if kind in _BEGIN_KEY else None
        self.finish: float | None = get(_FINISH_KEY[kind]) if kind in _FINISH_KEY else None
        self.flight: float | None = None  # distance / speed of a fly leg, once checked

    @property
    def label(self) -> str:
        if self._label is None:
            (w, i), raw = self._where  # type: ignore[misc]
            self._label = _leg_label(f"{w} leg {i}", self.kind, raw or {})
        return self._label

    def s(self, key: str) -> str | None:
        value = self.fields.get(key)
        return value if isinstance(value, str) else None

    def t(self, key: str) -> float | None:
        value = self.fields.get(key)
        return value if isinstance(value, float) else None


def _leg_label(w: str, kind: str | None, ld: Mapping[str, Any]) -> str:
    """``w`` with what the leg is: ``(fly i4→g7)``, ``(hold at i4)``, ``(ride r1 i4→i9)``."""

    def name(key: str) -> str:
        value = ld.get(key)
        return value if isinstance(value, str) else "?"

    if kind == "fly":
        return f"{w} (fly {name('from')}→{name('to')})"
    if kind == "hold":
        return f"{w} (hold at {name('at')})"
    if kind == "ride":
        return f"{w} (ride {name('route')} {name('from')}→{name('to')})"
    return w


@dataclass
class _Subtask:
    label: str
    depot_from: str | None
    package: str | None
    package_ok: bool  # the field is present and is a string or null
    depot_to: str | None
    start: float | None
    end: float | None
    legs: list[_Leg] | None  # None when "legs" is not an array


@dataclass
class _Uav:
    index: int
    id: str | None
    label: str
    subtasks: list[_Subtask] | None  # None when "subtasks" is not an array


class _Checker:
    """One verification run over a raw plan object; collects violations in order."""

    def __init__(self, data: Mapping[str, Any], rel_tol: float, abs_tol: float) -> None:
        self.data = data
        self.rel = rel_tol
        self.abs = abs_tol
        self.v: list[str] = []
        self.slot: float | None = None  # executed runs: the slot length (s), when given
        self.executed = False
        self.nodes_ok = True  # False when "nodes" is unreadable: no "not a node" reports

    # ------------------------------------------------------------ primitives
    def add(self, message: str) -> None:
        self.v.append(message)

    def dur_tol(self, expected: float) -> float:
        return max(self.rel * abs(expected), self.abs)

    def number(
        self, obj: Mapping[str, Any], key: str, where: str, *, required: bool = True
    ) -> float | None:
        """A finite number field, or None after reporting why it is not one."""
        value = obj.get(key)
        if type(value) is float and value - value == 0.0:  # the common case: finite float
            return value
        if key not in obj:
            if required:
                self.add(f"{where}: '{key}' is missing")
            return None
        value = obj[key]
        if not _is_num(value):
            self.add(f"{where}: {key} must be a number, got {_show(value)}")
            return None
        try:
            x = float(value)
        except OverflowError:
            x = math.inf
        if not math.isfinite(x):
            self.add(f"{where}: {key} must be a finite number, got {_show(value)}")
            return None
        return x

    def string(self, obj: Mapping[str, Any], key: str, where: str) -> str | None:
        value = obj.get(key)
        if type(value) is str:  # the common case
            return value
        if key not in obj:
            self.add(f"{where}: '{key}' is missing")
            return None
        value = obj[key]
        if not isinstance(value, str):
            self.add(f"{where}: {key} must be a string, got {_show(value)}")
            return None
        return value

    def obj(self, parent: Mapping[str, Any], key: str, where: str) -> Mapping[str, Any] | None:
        """An object field (missing is reported by the caller's required-keys check)."""
        if key not in parent:
            return None
        value = parent[key]
        if not (type(value) is dict or isinstance(value, Mapping)):
            self.add(f"{where}: {key} must be an object, got {_show(value)}")
            return None
        return value

    def array(self, parent: Mapping[str, Any], key: str, where: str) -> Sequence[Any] | None:
        if key not in parent:
            self.add(f"{where}: '{key}' is missing")
            return None
        value = parent[key]
        if not _is_array(value):
            self.add(f"{where}: {key} must be an array, got {_show(value)}")
            return None
        return value

    # --------------------------------------------------------------- driver
    def run(self) -> VerificationReport:
        d = self.data
        for key in _TOP_KEYS:
            if key not in d:
                self.add(f"plan: '{key}' is missing")
        if "version" in d and (not _is_num(d["version"]) or d["version"] != _VERSION):
            self.add(f"plan: version must be {_VERSION}, got {_show(d['version'])}")
        if "planner" in d and not isinstance(d["planner"], str):
            self.add(f"plan: planner must be a string, got {_show(d['planner'])}")

        self.read_execution()
        params = self.read_params()
        nodes = self.read_nodes()
        routes = self.read_routes(nodes)
        uavs = self.read_uavs()
        failed = self.read_failed()

        self.check_uav_ids(uavs)
        self.check_packages(nodes, uavs, failed)
        uav_ids = {u.id for u in uavs if u.id is not None}
        self.check_failed_uavs(failed, uav_ids)
        for u in uavs:
            self.check_timeline(u, nodes)
            for sub in u.subtasks or ():
                self.check_subtask(sub, nodes, routes, params)
        self.check_capacity(uavs, params)
        self.v.extend(check_geometry(self.data, rel_tol=self.rel, abs_tol=self.abs))
        delivered, n_failed, makespan = self.check_metrics(uavs, failed)
        self.check_totals(uavs, nodes, routes)
        return VerificationReport(tuple(self.v), delivered, n_failed, makespan)

    # -------------------------------------------------------------- reading
    def read_execution(self) -> None:
        raw = self.obj(self.data, "execution", "plan")
        if "execution" not in self.data:
            return
        self.executed = True
        if raw is not None and "slot_seconds" in raw:
            slot = self.number(raw, "slot_seconds", "execution")
            if slot is not None and slot <= 0:
                self.add(f"execution: slot_seconds must be > 0, got {_fmt(slot)}")
                slot = None
            self.slot = slot

    def read_params(self) -> _Params:
        p = _Params()
        raw = self.obj(self.data, "params", "plan")
        if raw is None:
            return p
        w = "params"
        for key in ("uav_speed", "flight_budget", "budget_mode", "capacity"):
            if key not in raw:
                self.add(f"{w}: '{key}' is missing")
        for key in ("uav_speed", "flight_budget"):
            if key in raw:
                x = self.number(raw, key, w)
                if x is not None and x <= 0:
                    self.add(f"{w}: {key} must be > 0, got {_fmt(x)}")
                    x = None
                if key == "uav_speed":
                    p.speed = x
                else:
                    p.budget = x
        if "budget_mode" in raw:
            mode = raw["budget_mode"]
            if isinstance(mode, str) and mode in BUDGET_MODES:
                p.mode = mode
            else:
                self.add(f"{w}: budget_mode must be 'per_leg' or 'round_trip', got {_show(mode)}")
        if "capacity" in raw:
            cap = raw["capacity"]
            if isinstance(cap, bool) or not isinstance(cap, int) or cap < 1:
                self.add(f"{w}: capacity must be an integer >= 1, got {_show(cap)}")
            else:
                p.capacity = cap
        return p

    def read_nodes(self) -> dict[str, _Node]:
        nodes: dict[str, _Node] = {}
        raw = self.obj(self.data, "nodes", "plan")
        if raw is None:
            self.nodes_ok = False
            return nodes
        for nid, nd in raw.items():
            w = f"nodes.{nid}"
            if not (type(nd) is dict or isinstance(nd, Mapping)):
                self.add(f"{w} must be an object, got {_show(nd)}")
                nodes[nid] = _Node(None, None, None, None)
                continue
            kind = nd.get("kind")
            if "kind" not in nd:
                self.add(f"{w}: 'kind' is missing")
                kind = None
            elif not isinstance(kind, str) or kind not in _NODE_KINDS:
                self.add(f"{w}: kind must be depot, package or interchange, got {_show(kind)}")
                kind = None
            x = self.number(nd, "x", w)
            y = self.number(nd, "y", w)
            wait = self.number(nd, "wait", w, required=False)
            if wait is not None and wait < 0:
                self.add(f"{w}: wait must be >= 0, got {_fmt(wait)}")
                wait = None
            payment = self.number(nd, "payment", w, required=False)
            if payment is not None and payment < 0:
                self.add(f"{w}: payment must be >= 0, got {_fmt(payment)}")
                payment = None
            release = self.number(nd, "release", w, required=False)
            if release is not None and (release < 0 or kind != "package"):
                self.add(f"{w}: release must be >= 0 and only on a package, got {_fmt(release)}")
                release = None
            nodes[nid] = _Node(kind, x, y, wait, payment, release)
        return nodes

    def read_routes(self, nodes: Mapping[str, _Node]) -> dict[str, _Route]:
        routes: dict[str, _Route] = {}
        raw = self.obj(self.data, "routes", "plan")
        if raw is None:
            return routes
        for rid, rd in raw.items():
            w = f"routes.{rid}"
            if not (type(rd) is dict or isinstance(rd, Mapping)):
                self.add(f"{w} must be an object, got {_show(rd)}")
                routes[rid] = _Route(None, None)
                continue
            stops: list[str] | None = None
            raw_stops = self.array(rd, "stops", w)
            if raw_stops is not None:
                stops = []
                for k, s in enumerate(raw_stops):
                    if not isinstance(s, str):
                        self.add(f"{w}: stops[{k}] must be a string, got {_show(s)}")
                        stops = None
                        break
                    stops.append(s)
            times: list[float] | None = None
            raw_times = self.array(rd, "times", w)
            if raw_times is not None:
                times = []
                for k in range(len(raw_times)):
                    t = self.number({"t": raw_times[k]}, "t", f"{w}.times[{k}]")
                    if t is None:
                        times = None
                        break
                    times.append(t)
            if stops is not None:
                if len(stops) < 2:
                    self.add(f"{w}: has {len(stops)} stop(s), a route needs at least 2")
                for s in stops:
                    self.is_kind(s, "interchange", nodes, f"{w}: stop {s}")
            if times is not None:
                for k, t in enumerate(times):
                    if t < 0:
                        self.add(f"{w}: times[{k}] = {_fmt(t)} s is negative")
                for k in range(1, len(times)):
                    if times[k] < times[k - 1]:
                        self.add(
                            f"{w}: times decrease from times[{k - 1}] = {_fmt(times[k - 1])} s "
                            f"to times[{k}] = {_fmt(times[k])} s"
                        )
            if stops is not None and times is not None and len(stops) != len(times):
                self.add(f"{w}: {len(stops)} stops but {len(times)} times")
            wait = self.read_timetable(rd, w, times) if stops is not None else None
            route = _Route(stops, times, wait)
            route.scheduled = any(k in rd for k in ("departures", "window", "wait"))
            if wait is not None:
                route.departures = [float(d) for d in rd["departures"]]
                route.window = float(rd["window"])
            routes[rid] = route
        return routes

    def read_timetable(
        self, rd: Mapping[str, Any], w: str, times: list[float] | None
    ) -> list[float] | None:
        """A scheduled route's waits, recomputed from ``departures`` and ``window``.

        The expected wait at stop k of an arrival uniform over ``[0, window]``:
        sum(h^2) / (2 sum(h)) over the gaps h between the departures at the stop
        (``departures + times[k]``) inside the window; window / 2 with fewer than two.
        A given ``wait`` list must agree with it.
        """
        if "departures" not in rd and "wait" not in rd and "window" not in rd:
            return None
        if "departures" not in rd or "window" not in rd:
            self.add(f"{w}: a scheduled route needs both departures and window")
            return None
        raw = self.array(rd, "departures", w)
        window = self.number(rd, "window", w)
        if raw is None or window is None or times is None:
            return None
        departures = []
        for k in range(len(raw)):
            d = self.number({"d": raw[k]}, "d", f"{w}.departures[{k}]")
            if d is None:
                return None
            departures.append(d)
        if not departures:
            self.add(f"{w}: departures is empty")
            return None
        if window <= 0:
            self.add(f"{w}: window must be > 0, got {_fmt(window)}")
            return None
        waits = []
        for t in times:
            at = sorted(d + t for d in departures if 0.0 <= d + t <= window)
            gaps = [b - a for a, b in itertools.pairwise(at)]
            total = sum(gaps)
            if len(at) < 2:
                waits.append(window / 2.0)
            else:
                waits.append(sum(g * g for g in gaps) / (2.0 * total) if total > 0 else 0.0)
        if "wait" in rd:
            given = self.array(rd, "wait", w)
            if given is not None:
                if len(given) != len(waits):
                    self.add(f"{w}: {len(given)} waits for {len(waits)} stops")
                for k, (g, e) in enumerate(zip(given, waits, strict=False)):
                    if not isinstance(g, int | float) or abs(g - e) > self.dur_tol(e):
                        self.add(
                            f"{w}: wait[{k}] = {_show(g)} s but its timetable gives {_fmt(e)} s"
                        )
        return waits

    def read_uavs(self) -> list[_Uav]:
        uavs: list[_Uav] = []
        if "uavs" not in self.data:
            return uavs
        raw = self.data["uavs"]
        if not _is_array(raw):
            self.add(f"plan: uavs must be an array, got {_show(raw)}")
            return uavs
        for k, ud in enumerate(raw):
            w = f"uavs[{k}]"
            if not (type(ud) is dict or isinstance(ud, Mapping)):
                self.add(f"{w} must be an object, got {_show(ud)}")
                continue
            uid = self.string(ud, "id", w)
            label = f"{w} ({uid})" if uid is not None else w
            raw_subs = self.array(ud, "subtasks", label)
            subs: list[_Subtask] | None = None
            if raw_subs is not None:
                subs = []
                for j, sd in enumerate(raw_subs):
                    sub = self.read_subtask(sd, f"{label} subtask {j}")
                    if sub is not None:
                        subs.append(sub)
            uavs.append(_Uav(k, uid, label, subs))
        return uavs

    def read_subtask(self, sd: Any, w: str) -> _Subtask | None:
        if not (type(sd) is dict or isinstance(sd, Mapping)):
            self.add(f"{w} must be an object, got {_show(sd)}")
            return None
        depot_from = self.string(sd, "depot_from", w)
        depot_to = self.string(sd, "depot_to", w)
        package: str | None = None
        package_ok = False
        if "package" not in sd:
            self.add(f"{w}: 'package' is missing (use null for a reposition)")
        elif sd["package"] is not None and not isinstance(sd["package"], str):
            self.add(f"{w}: package must be a string or null, got {_show(sd['package'])}")
        else:
            package, package_ok = sd["package"], True
        start = self.number(sd, "start", w)
        end = self.number(sd, "end", w)
        raw_legs = self.array(sd, "legs", w)
        legs: list[_Leg] | None = None
        if raw_legs is not None:
            legs = [self.read_leg(ld, w, i) for i, ld in enumerate(raw_legs)]
        return _Subtask(w, depot_from, package, package_ok, depot_to, start, end, legs)

    def read_leg(self, ld: Any, sub: str, i: int) -> _Leg:
        """Leg ``i`` of the subtask labelled ``sub``."""
        if not (type(ld) is dict or isinstance(ld, Mapping)):
            w = f"{sub} leg {i}"
            self.add(f"{w} must be an object, got {_show(ld)}")
            return _Leg(None, {}, label=w)
        kind = ld.get("kind")
        if not isinstance(kind, str) or kind not in _LEG_FIELDS:
            w = f"{sub} leg {i}"
            got = _show(kind) if "kind" in ld else "nothing"
            self.add(f"{w}: kind must be fly, hold or ride, got {got}")
            return _Leg(None, {}, label=w)
        if kind == "fly":  # most legs: the four fields well-formed, nothing to report
            a, b, t0, t1 = ld.get("from"), ld.get("to"), ld.get("depart"), ld.get("arrive")
            if (
                type(a) is str
                and type(b) is str
                and type(t0) is float
                and type(t1) is float
                and t0 - t0 == 0.0
                and t1 - t1 == 0.0
            ):
                f = {"from": a, "to": b, "depart": t0, "arrive": t1}
                return _Leg(kind, f, where=(sub, i), raw=ld)
        str_keys, num_keys = _LEG_FIELDS[kind]
        fields: dict[str, Any] = {}
        fast = True  # every field well-formed: no label, no message
        for key in str_keys:
            value = ld.get(key)
            if type(value) is not str:
                fast = False
                break
            fields[key] = value
        if fast:
            for key in num_keys:
                value = ld.get(key)
                if type(value) is not float or value - value != 0.0:
                    fast = False
                    break
                fields[key] = value
        if not fast:
            label = _leg_label(f"{sub} leg {i}", kind, ld)
            fields = {}
            for key in str_keys:
                text = self.string(ld, key, label)
                if text is not None:
                    fields[key] = text
            for key in num_keys:
                x = self.number(ld, key, label)
                if x is not None:
                    fields[key] = x
        if kind == "ride" and "slots" in ld:
            slots = ld["slots"]
            if isinstance(slots, bool) or not isinstance(slots, int) or slots < 0:
                label = _leg_label(f"{sub} leg {i}", kind, ld)
                self.add(f"{label}: slots must be an integer >= 0, got {_show(slots)}")
            else:
                fields["slots"] = slots
        return _Leg(kind, fields, where=(sub, i), raw=ld)

    def read_failed(self) -> list[tuple[str, str | None, str | None, bool]] | None:
        """Entries of ``failed`` as (where, package, uav, uav_ok); None if not an array."""
        if "failed" not in self.data:
            return None
        raw = self.data["failed"]
        if not _is_array(raw):
            self.add(f"plan: failed must be an array, got {_show(raw)}")
            return None
        out: list[tuple[str, str | None, str | None, bool]] = []
        for k, fd in enumerate(raw):
            w = f"failed[{k}]"
            if not (type(fd) is dict or isinstance(fd, Mapping)):
                self.add(f"{w} must be an object, got {_show(fd)}")
                out.append((w, None, None, False))
                continue
            package = self.string(fd, "package", w)
            if package is not None:
                w = f"{w} ({package})"
            reason = self.string(fd, "reason", w)
            if reason is not None and not reason.strip():
                self.add(f"{w}: reason is empty")
            uav: str | None = None
            uav_ok = True
            if "uav" in fd and fd["uav"] is not None:
                if isinstance(fd["uav"], str):
                    uav = fd["uav"]
                else:
                    self.add(f"{w}: uav must be a string or null, got {_show(fd['uav'])}")
                    uav_ok = False
            out.append((w, package, uav, uav_ok))
        return out

    # ---------------------------------------------------------------- rules
    def check_uav_ids(self, uavs: Sequence[_Uav]) -> None:
        first: dict[str, int] = {}
        for u in uavs:
            if u.id is None:
                continue
            if u.id in first:
                self.add(f"{u.label}: id {u.id} is used again (first by uavs[{first[u.id]}])")
            else:
                first[u.id] = u.index

    def check_packages(
        self,
        nodes: Mapping[str, _Node],
        uavs: Sequence[_Uav],
        failed: Sequence[tuple[str, str | None, str | None, bool]] | None,
    ) -> None:
        """Rule 1: every package node delivered once or failed once, never both."""
        delivered_at: dict[str, list[str]] = {}
        failed_at: dict[str, list[str]] = {}
        for u in uavs:
            for sub in u.subtasks or ():
                if sub.package is None:
                    continue
                node = nodes.get(sub.package)  # the common case first: no message to build
                if (node is not None and node.kind == "package") or self.is_package(
                    sub.package, nodes, sub.label
                ):
                    delivered_at.setdefault(sub.package, []).append(sub.label)
        for w, package, _, _ in failed or ():
            if package is not None and self.is_package(package, nodes, w):
                failed_at.setdefault(package, []).append(w)
        complete = failed is not None and all(u.subtasks is not None for u in uavs)
        for pid, node in nodes.items():
            if node.kind != "package":
                continue
            d = delivered_at.get(pid, [])
            f = failed_at.get(pid, [])
            if d and f:
                self.add(
                    f"package {pid} is both delivered ({'; '.join(d)}) and failed ({'; '.join(f)})"
                )
            elif len(d) > 1:
                self.add(f"package {pid} is delivered {len(d)} times: {'; '.join(d)}")
            elif len(f) > 1:
                self.add(f"package {pid} is listed as failed {len(f)} times: {'; '.join(f)}")
            elif not d and not f and complete:
                self.add(f"package {pid} is neither delivered nor failed")

    def is_package(self, pid: str, nodes: Mapping[str, _Node], where: str) -> bool:
        return self.is_kind(pid, "package", nodes, f"{where}: package {pid}", noun=" node")

    def is_kind(
        self, nid: str, kind: str, nodes: Mapping[str, _Node], what: str, *, noun: str = ""
    ) -> bool:
        """Whether node ``nid`` is of ``kind``; if not, say so unless its kind is unknown.

        Messages: ``"<what> is not a node"`` (only when the nodes could be read) and
        ``"<what> is a <its kind><noun>, not a <kind>"``.
        """
        node = nodes.get(nid)
        if node is None:
            if self.nodes_ok:
                self.add(f"{what} is not a node")
            return False
        if node.kind is not None and node.kind != kind:
            self.add(f"{what} is {_a(node.kind)}{noun}, not {_a(kind)}")
            return False
        return node.kind == kind

    def check_start_end(self, label: str, start: float | None, end: float | None) -> None:
        """``end`` no earlier than ``start`` (both known)."""
        if start is not None and end is not None and end < start - self.abs:
            self.add(f"{label}: ends at t = {_fmt(end)} s, before it starts at t = {_fmt(start)} s")

    def check_failed_uavs(
        self,
        failed: Sequence[tuple[str, str | None, str | None, bool]] | None,
        uav_ids: set[str],
    ) -> None:
        for w, _, uav, _ in failed or ():
            if uav is not None and uav not in uav_ids:
                self.add(f"{w}: uav {uav} is not one of the plan's UAVs")

    def check_timeline(self, u: _Uav, nodes: Mapping[str, _Node]) -> None:
        """Rule 2: depots, start <= end, time order, no overlap, depot continuity."""
        subs = u.subtasks or []
        for sub in subs:
            for key, depot in (("depot_from", sub.depot_from), ("depot_to", sub.depot_to)):
                if depot is not None:
                    node = nodes.get(depot)  # the common case first: no message to build
                    if node is None or node.kind != "depot":
                        self.is_kind(depot, "depot", nodes, f"{sub.label}: {key} {depot}")
            if sub.start is not None and sub.start < -self.abs:
                self.add(f"{sub.label}: starts at t = {_fmt(sub.start)} s, before t = 0")
            self.check_start_end(sub.label, sub.start, sub.end)
        for j in range(1, len(subs)):
            prev, cur = subs[j - 1], subs[j]
            if prev.end is not None and cur.start is not None and cur.start < prev.end - self.abs:
                self.add(
                    f"{cur.label}: starts at t = {_fmt(cur.start)} s, before the previous "
                    f"subtask ends at t = {_fmt(prev.end)} s (overlap or out of time order)"
                )
            if (
                prev.depot_to is not None
                and cur.depot_from is not None
                and cur.depot_from != prev.depot_to
            ):
                self.add(
                    f"{cur.label}: departs from {cur.depot_from} but the previous subtask "
                    f"ended at {prev.depot_to}"
                )

    def flight_time(
        self, a: str | None, b: str | None, nodes: Mapping[str, _Node], params: _Params
    ) -> float | None:
        """Straight-line distance / speed, or None when it cannot be computed."""
        if a is None or b is None or params.speed is None:
            return None
        na, nb = nodes.get(a), nodes.get(b)
        if na is None or nb is None:
            return None
        xa, ya, xb, yb = na.x, na.y, nb.x, nb.y
        if xa is None or ya is None or xb is None or yb is None:
            return None
        return math.hypot(xb - xa, yb - ya) / params.speed

    def check_subtask(
        self,
        sub: _Subtask,
        nodes: Mapping[str, _Node],
        routes: Mapping[str, _Route],
        params: _Params,
    ) -> None:
        """Rules 3–7 for one subtask."""
        if sub.legs is None:
            return
        legs = sub.legs
        if not legs:
            noop = (
                sub.package_ok
                and sub.package is None
                and sub.depot_from is not None
                and sub.depot_from == sub.depot_to
                and sub.start is not None
                and sub.end is not None
                and abs(sub.end - sub.start) <= self.abs
            )
            if not noop:
                self.add(
                    f"{sub.label}: has no legs; only a reposition with depot_from == depot_to "
                    "and start == end may have none"
                )
            return
        # a package is served no earlier than its release
        node = nodes.get(sub.package) if sub.package is not None else None
        release = node.release if node is not None else None
        if release is not None and sub.start is not None and sub.start < release - self.abs:
            self.add(
                f"{sub.label}: starts at t = {_fmt(sub.start)} s, before {sub.package} is "
                f"released at t = {_fmt(release)} s"
            )
        # rule 3: chain
        pos, t = sub.depot_from, sub.start
        reached: int | None = None
        for j, leg in enumerate(legs):
            a, t0 = leg.begin_at, leg.begin
            # the first leg departs where and when the subtask starts, the others begin
            # where and when the previous leg ended
            place_off = a is not None and pos is not None and a != pos
            time_off = t0 is not None and t is not None and t0 < t - self.abs
            if place_off or (time_off and t0 is not None and t is not None):
                verb, at_verb, before = (
                    ("departs", "departs from", "the subtask starts")
                    if j == 0
                    else ("begins", "begins at", f"leg {j - 1} ended")
                )
                if place_off:
                    self.add(f"{leg.label}: {at_verb} {a} but {before} at {pos}")
                if time_off and t0 is not None and t is not None:
                    self.add(
                        f"{leg.label}: {verb} at t = {_fmt(t0)} s, before {before} at "
                        f"t = {_fmt(t)} s"
                    )
            pos, t = leg.end_at, leg.finish
            if sub.package is not None and reached is None and pos == sub.package:
                reached = j
            self.check_leg(leg, nodes, routes, params)
        if pos is not None and sub.depot_to is not None and pos != sub.depot_to:
            self.add(f"{sub.label}: the last leg arrives at {pos}, not at depot_to {sub.depot_to}")
        if t is not None and sub.end is not None and abs(t - sub.end) > self.abs:
            self.add(
                f"{sub.label}: the last leg arrives at t = {_fmt(t)} s but the subtask ends at "
                f"t = {_fmt(sub.end)} s"
            )
        if sub.package is not None and reached is None:
            self.add(f"{sub.label}: no leg arrives at its package {sub.package}")
        self.check_budget(sub, reached, nodes, params)

    def check_leg(
        self,
        leg: _Leg,
        nodes: Mapping[str, _Node],
        routes: Mapping[str, _Route],
        params: _Params,
    ) -> None:
        """Rules 4 (flights), 5 (holds) and 6 (rides) for one leg."""
        if leg.kind == "fly":
            f = leg.fields  # strings under "from"/"to", floats under "depart"/"arrive"
            a, b = f.get("from"), f.get("to")
            for key, n in (("from", a), ("to", b)):
                if n is not None and n not in nodes and self.nodes_ok:
                    self.add(f"{leg.label}: {key} {n} is not a node")
            expected = leg.flight = self.flight_time(a, b, nodes, params)
            depart, arrive = f.get("depart"), f.get("arrive")
            if expected is not None and depart is not None and arrive is not None:
                got = arrive - depart
                if abs(got - expected) > self.dur_tol(expected):
                    self.add(
                        f"{leg.label}: arrive − depart = {_fmt(got)} s but distance/speed = "
                        f"{_fmt(expected)} s"
                    )
        elif leg.kind == "hold":
            at = leg.s("at")
            if at is not None:
                node = nodes.get(at)
                if node is None:
                    if self.nodes_ok:
                        self.add(f"{leg.label}: {at} is not a node")
                elif node.kind is not None and node.kind != "interchange":
                    self.add(f"{leg.label}: holds at {_a(node.kind)}, not at an interchange")
            self.check_start_end(leg.label, leg.t("start"), leg.t("end"))
        elif leg.kind == "ride":
            self.check_ride(leg, nodes, routes)

    def check_ride(
        self, leg: _Leg, nodes: Mapping[str, _Node], routes: Mapping[str, _Route]
    ) -> None:
        rid, a, b = leg.s("route"), leg.s("from"), leg.s("to")
        board, depart, arrive = leg.t("board"), leg.t("depart"), leg.t("arrive")
        # a scheduled route: the wait at `from` comes from its timetable
        scheduled = routes.get(rid) if rid is not None else None
        stop_wait = None
        if scheduled is not None and scheduled.wait is not None and scheduled.stops is not None:
            at = [k for k, s in enumerate(scheduled.stops) if s == a]
            stop_wait = scheduled.wait[at[0]] if at and at[0] < len(scheduled.wait) else None
        # waiting for the vehicle at `from`
        if a is not None:
            node = nodes.get(a)
            wait = node.wait if node is not None and node.kind == "interchange" else None
            if node is None:
                if self.nodes_ok:
                    self.add(f"{leg.label}: from {a} is not a node")
            elif node.kind == "interchange" and node.wait is None and stop_wait is None:
                self.add(f"{leg.label}: interchange {a} has no wait, so the ride cannot be checked")
            if stop_wait is not None:
                wait = stop_wait
            if board is not None and depart is not None:
                if self.executed:
                    self.check_realised_wait(leg, board, depart)
                    if scheduled is not None and scheduled.departures is not None:
                        self.check_departure(leg, scheduled, a, depart)
                elif wait is not None:
                    if depart - board < wait - self.dur_tol(wait):
                        self.add(
                            f"{leg.label}: depart − board = {_fmt(depart - board)} s but "
                            f"wait({a}) = {_fmt(wait)} s"
                        )
                elif depart < board - self.abs:
                    self.add(
                        f"{leg.label}: departs at t = {_fmt(depart)} s, before boarding at "
                        f"t = {_fmt(board)} s"
                    )
        if rid is None:
            return
        route = routes.get(rid)
        if route is None:
            self.add(f"{leg.label}: route {rid} is not in routes")
            return
        if route.stops is None or a is None or b is None:
            return
        ia = [k for k, s in enumerate(route.stops) if s == a]
        ib = [k for k, s in enumerate(route.stops) if s == b]
        if not ia:
            self.add(f"{leg.label}: {a} is not a stop of route {rid}")
        if not ib:
            self.add(f"{leg.label}: {b} is not a stop of route {rid}")
        if not ia or not ib:
            return
        pairs = [(i, k) for i in ia for k in ib if i < k]
        if not pairs:
            self.add(f"{leg.label}: {b} does not come after {a} on route {rid}")
            return
        times = route.times
        if times is None or depart is None or arrive is None:
            return
        expected = [times[k] - times[i] for i, k in pairs if k < len(times)]
        if not expected:
            return
        got = arrive - depart
        if not any(abs(got - e) <= self.dur_tol(e) for e in expected):
            self.add(
                f"{leg.label}: arrive − depart = {_fmt(got)} s but times[{b}] − times[{a}] = "
                f"{_fmt(expected[0])} s on route {rid}"
            )

    def check_realised_wait(self, leg: _Leg, board: float, depart: float) -> None:
        """Executed runs: the realised wait is ``>= 0`` and, with ``slots``, whole slots."""
        if depart < board - self.abs:
            self.add(
                f"{leg.label}: departs at t = {_fmt(depart)} s, before boarding at "
                f"t = {_fmt(board)} s"
            )
        slots = leg.fields.get("slots")
        if slots is None or self.slot is None:
            return
        expected = slots * self.slot
        if abs((depart - board) - expected) > self.dur_tol(expected):
            self.add(
                f"{leg.label}: depart − board = {_fmt(depart - board)} s but {slots} slots × "
                f"{_fmt(self.slot)} s = {_fmt(expected)} s"
            )

    def check_departure(self, leg: _Leg, route: _Route, a: str | None, depart: float) -> None:
        """Executed runs on a scheduled route leave at one of its departures from ``a``.

        The timetable repeats with the period of its ``window`` (as the executor
        assumes past the last departure).
        """
        if route.stops is None or route.times is None or route.window is None or a is None:
            return
        window = route.window
        for k, s in enumerate(route.stops):
            if s != a or k >= len(route.times):
                continue
            for d in route.departures or ():
                x = (depart - route.times[k] - d) / window
                n = round(x)
                if n >= 0 and abs(x - n) * window <= max(self.abs, self.rel * abs(depart)):
                    return
        self.add(
            f"{leg.label}: departs at t = {_fmt(depart)} s, which is no departure of its "
            f"route from {a}"
        )

    def check_budget(
        self, sub: _Subtask, reached: int | None, nodes: Mapping[str, _Node], params: _Params
    ) -> None:
        """Rule 7: per_leg / round_trip flight budget; repositions within T̄."""
        if params.budget is None or params.mode is None or not sub.package_ok or sub.legs is None:
            return
        flights: list[float] = []
        for leg in sub.legs:
            if leg.kind is None:
                return
            if leg.kind == "fly":
                ft = leg.flight  # check_leg's distance / speed (it checks every leg first)
                if ft is None:
                    return
                flights.append(ft)
            else:
                flights.append(0.0)
        budget = params.budget
        if sub.package is None:
            total = sum(flights)
            if total > budget + self.dur_tol(budget):
                self.add(
                    f"{sub.label} (reposition {sub.depot_from}→{sub.depot_to}): flight time "
                    f"{_fmt(total)} s exceeds flight_budget = {_fmt(budget)} s"
                )
            return
        if reached is None:
            return
        out, back = sum(flights[: reached + 1]), sum(flights[reached + 1 :])
        route = f"{sub.depot_from}→{sub.package}→{sub.depot_to}"
        if params.mode == "per_leg":
            half = budget / 2
            for what, value in (
                (f"from {sub.depot_from} to package {sub.package}", out),
                (f"from package {sub.package} to {sub.depot_to}", back),
            ):
                if value > half + self.dur_tol(half):
                    self.add(
                        f"{sub.label} ({route}): flight time {what} is {_fmt(value)} s, more "
                        f"than flight_budget/2 = {_fmt(half)} s (per_leg)"
                    )
        elif out + back > budget + self.dur_tol(budget):
            self.add(
                f"{sub.label} ({route}): flight time {_fmt(out)} s + {_fmt(back)} s = "
                f"{_fmt(out + back)} s, more than flight_budget = {_fmt(budget)} s (round_trip)"
            )

    def check_capacity(self, uavs: Sequence[_Uav], params: _Params) -> None:
        """Rule 8: sweep over the half-open occupancy intervals [board, depart) per interchange."""
        if params.capacity is None:
            return
        cap = params.capacity
        names = {u.index: u.id if u.id is not None else f"uavs[{u.index}]" for u in uavs}
        # interchange -> events (time, 0 = leave / 1 = arrive, uav index)
        events: dict[str, list[tuple[float, int, int]]] = {}
        for u in uavs:
            for sub in u.subtasks or ():
                for leg in sub.legs or ():
                    if leg.kind != "ride":
                        continue
                    at, board, depart = leg.s("from"), leg.t("board"), leg.t("depart")
                    if at is None or board is None or depart is None:
                        continue
                    leave = depart - self.abs  # overlaps shorter than abs_tol do not count
                    if leave <= board:
                        continue  # empty interval: occupies nothing
                    ev = events.setdefault(at, [])
                    ev.append((board, 1, u.index))
                    ev.append((leave, 0, u.index))
        for at in sorted(events):
            ev = sorted(events[at], key=lambda e: (e[0], e[1]))  # leaves before arrivals
            active: dict[int, int] = {}
            over = False
            for time, kind, ui in ev:
                if kind == 1:
                    active[ui] = active.get(ui, 0) + 1
                    if len(active) > cap and not over:
                        who = ", ".join(names[k] for k in sorted(active))
                        self.add(
                            f"capacity: interchange {at} is occupied by {len(active)} UAVs "
                            f"({who}) at t = {_fmt(time)} s, more than capacity {cap}"
                        )
                        over = True
                else:
                    active[ui] -= 1
                    if active[ui] == 0:
                        del active[ui]
                    if len(active) <= cap:
                        over = False

    def check_metrics(
        self,
        uavs: Sequence[_Uav],
        failed: Sequence[tuple[str, str | None, str | None, bool]] | None,
    ) -> tuple[int, int, float]:
        """Rule 9; returns the recomputed (delivered, failed, makespan)."""
        subs = [s for u in uavs for s in (u.subtasks or ())]
        ends = [s.end for s in subs if s.end is not None]
        makespan = max(ends) if ends else 0.0
        delivered = sum(1 for s in subs if s.package is not None)
        n_failed = len(failed) if failed is not None else 0
        complete_subs = all(u.subtasks is not None for u in uavs) and "uavs" in self.data
        raw = self.obj(self.data, "metrics", "plan")
        if raw is None:
            return delivered, n_failed, makespan
        w = "metrics"
        if "makespan" not in raw:
            self.add(f"{w}: 'makespan' is missing")
        else:
            m = self.number(raw, "makespan", w)
            if m is not None and m < 0:
                self.add(f"{w}: makespan must be >= 0, got {_fmt(m)}")
            elif (
                m is not None
                and complete_subs
                and len(ends) == len(subs)
                and abs(m - makespan) > self.dur_tol(makespan)
            ):
                self.add(
                    f"{w}: makespan = {_fmt(m)} s but the latest subtask end is {_fmt(makespan)} s"
                )
        for key, value, known in (
            ("delivered", delivered, complete_subs and all(s.package_ok for s in subs)),
            ("failed", n_failed, failed is not None),
        ):
            if key not in raw:
                self.add(f"{w}: '{key}' is missing")
                continue
            x = raw[key]
            if isinstance(x, bool) or not isinstance(x, int) or x < 0:
                self.add(f"{w}: {key} must be an integer >= 0, got {_show(x)}")
            elif known and x != value:
                what = "delivering subtasks" if key == "delivered" else "entries in failed"
                self.add(f"{w}: {key} = {x} but the plan has {value} {what}")
        return delivered, n_failed, makespan

    def check_totals(
        self, uavs: Sequence[_Uav], nodes: Mapping[str, _Node], routes: Mapping[str, _Route]
    ) -> None:
        """Rule 9, optional metrics: each recomputed from the legs (``plan-format.md``).

        A metric that is not one of the format's is reported, since it cannot be
        checked; so is ``expected_payment`` when a boarding interchange has no
        ``payment``. A total that cannot be recomputed because a leg or subtask is
        malformed is not compared (the malformation is already a violation).
        """
        raw = self.data.get("metrics")
        if not (type(raw) is dict or isinstance(raw, Mapping)):
            return
        w = "metrics"
        executed = "execution" in self.data
        for key in raw:
            if executed and key in _EXECUTION_RECORDS:
                x = raw[key]
                count = _EXECUTION_RECORDS[key]
                ok = _is_num(x) and (not count or isinstance(x, int)) and _finite(x) and x >= 0
                if not ok:
                    what = "an integer" if count else "a finite number"
                    self.add(f"{w}: {key} must be {what} >= 0, got {_show(x)}")
                continue
            if key not in _METRICS:
                self.add(
                    f"{w}: {_show(key)} is not a metric of the plan format, so it cannot be "
                    f"checked (known: {', '.join(_METRICS)})"
                )
        present = [k for k in _OPTIONAL_METRICS if k in raw]
        if not present:
            return
        values: dict[str, float] = {}
        for key in present:
            x = raw[key]
            if key == "rides":
                if isinstance(x, bool) or not isinstance(x, int) or x < 0:
                    self.add(f"{w}: rides must be an integer >= 0, got {_show(x)}")
                    continue
                values[key] = float(x)
                continue
            value = self.number(raw, key, w)
            if value is None:
                continue
            if value < 0:
                self.add(f"{w}: {key} must be >= 0, got {_fmt(value)}")
                continue
            values[key] = value
        expected = self.recompute_totals(uavs, nodes, routes, set(values))
        for key, value in values.items():
            got = expected.get(key)
            if got is None:
                continue
            want, scale = got
            if key == "rides":
                if int(value) != int(want):
                    self.add(f"{w}: rides = {int(value)} but the plan has {int(want)} ride legs")
                continue
            if abs(value - want) > max(self.rel * scale, self.abs):
                self.add(f"{w}: {key} = {_fmt(value)} but {_METRIC_RULES[key]} = {_fmt(want)}")

    def recompute_totals(
        self,
        uavs: Sequence[_Uav],
        nodes: Mapping[str, _Node],
        routes: Mapping[str, _Route],
        wanted: set[str],
    ) -> dict[str, tuple[float, float]]:
        """``metric -> (recomputed value, scale of its tolerance)`` where computable."""
        out: dict[str, tuple[float, float]] = {}
        if "uavs" not in self.data or any(u.subtasks is None for u in uavs):
            return out
        subs = [s for u in uavs for s in (u.subtasks or ())]
        if any(s.legs is None for s in subs):
            return out
        legs = [leg for s in subs for leg in (s.legs or ())]
        if any(leg.kind is None for leg in legs):
            return out
        out["rides"] = (float(sum(leg.kind == "ride" for leg in legs)), 0.0)
        spans = {
            "total_flight_time": ("fly", "depart", "arrive"),
            "total_ride_time": ("ride", "depart", "arrive"),
            "total_wait_time": ("ride", "board", "depart"),
            "total_hold_time": ("hold", "start", "end"),
        }
        for key, (kind, a, b) in spans.items():
            terms: list[float] = []
            for leg in legs:
                if leg.kind != kind:
                    continue
                t0, t1 = leg.t(a), leg.t(b)
                if t0 is None or t1 is None:
                    break
                terms.append(t1 - t0)
            else:
                out[key] = (math.fsum(terms), math.fsum(abs(x) for x in terms))
        if all(s.package_ok for s in subs):
            deliveries = [s for s in subs if s.package is not None]
            reach: list[float] = []
            whole: list[float] = []
            for s in deliveries:
                arrive = next((leg.finish for leg in s.legs or () if leg.end_at == s.package), None)
                if s.start is None or s.end is None or arrive is None:
                    break
                reach.append(arrive - s.start)
                whole.append(s.end - s.start)
            else:
                for key, terms in (("mean_delivery_time", reach), ("mean_subtask_time", whole)):
                    mean = math.fsum(terms) / len(terms) if terms else 0.0
                    out[key] = (mean, abs(mean))
        if "expected_payment" in wanted:
            rides = [leg for leg in legs if leg.kind == "ride"]
            missing: list[str] = []
            pays: list[float] = []
            for leg in rides:
                stop, rid = leg.s("from"), leg.s("route")
                node = nodes.get(stop) if stop is not None else None
                route = routes.get(rid) if rid is not None else None
                if stop is None or node is None or route is None:
                    break  # reported by the ride rule
                if route.scheduled:
                    continue  # a timetabled vehicle (a bus) is not paid by Stage I
                if node.payment is None:
                    missing.append(stop)
                else:
                    pays.append(node.payment)
            else:
                if missing:
                    names = sorted(set(missing))
                    more = f" and {len(names) - 3} more" if len(names) > 3 else ""
                    self.add(
                        "metrics: expected_payment cannot be checked: "
                        f"{len(names)} boarding interchange(s) have no payment "
                        f"({', '.join(str(n) for n in names[:3])}{more})"
                    )
                else:
                    out["expected_payment"] = (math.fsum(pays), math.fsum(pays))
        return out
