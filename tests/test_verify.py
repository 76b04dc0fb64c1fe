"""The independent plan checker: every rule of the plan format, broken on purpose."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from uavhitch.errors import InvalidInputError, PlanInvalidError
from uavhitch.plan import Plan
from uavhitch.verify import check_plan, load_plan_data, verify_plan, verify_report

DATA = Path(__file__).resolve().parent / "data" / "plans"
SCHEMA = json.loads(
    resources.files("uavhitch").joinpath("data/plan.schema.json").read_text(encoding="utf-8")
)
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)

Plan_ = dict[str, Any]


def load(name: str) -> Plan_:
    return json.loads((DATA / name).read_text(encoding="utf-8"))


def example() -> Plan_:
    """The plan of plan-format.md with consistent numbers (per_leg, capacity 1)."""
    return load("format-example.json")


def shared() -> Plan_:
    """Three UAVs sharing interchange i0 under capacity 2, round_trip, a reposition."""
    return load("capacity-two.json")


def schema_valid(plan: Any) -> bool:
    return VALIDATOR.is_valid(plan)


def reported(plan: Any) -> bool:
    """True when verify reports the plan (a violation, or 'not a plan' at all)."""
    try:
        return bool(verify_plan(plan))
    except InvalidInputError:
        return True


# ---------------------------------------------------------------- valid plans


@pytest.mark.parametrize("name", ["format-example.json", "capacity-two.json"])
def test_hand_made_plans_are_valid_in_every_input_form(name: str) -> None:
    data = load(name)
    assert schema_valid(data)
    assert verify_plan(data) == []
    assert verify_plan(DATA / name) == []
    assert verify_plan(str(DATA / name)) == []
    assert verify_plan(json.dumps(data)) == []
    assert verify_plan(Plan.from_dict(data)) == []
    check_plan(data)


def test_report_recomputes_metrics() -> None:
    report = verify_report(shared())
    assert report.valid
    assert (report.delivered, report.failed, report.makespan) == (3, 1, 550.0)
    assert report.summary() == "valid: 3 delivered, 1 failed, makespan 550.0 s"


def test_example_message_names_the_place() -> None:
    plan = example()
    leg = plan["uavs"][0]["subtasks"][0]["legs"][3]
    leg["arrive"] = 401.5
    plan["uavs"][0]["subtasks"][0]["legs"][4]["depart"] = 401.5
    violations = verify_plan(plan)
    assert (
        "uavs[0] (u0) subtask 0 leg 3 (fly i12→g7): arrive − depart = 94.5 s but "
        "distance/speed = 93.0 s"
    ) in violations
    assert verify_plan(DATA / "broken-flight.json") == violations
    with pytest.raises(PlanInvalidError) as exc:
        check_plan(plan)
    assert exc.value.violations == tuple(violations)


# --------------------------------------------------- one broken plan per rule


def _legs(plan: Plan_, u: int = 0, s: int = 0) -> list[dict[str, Any]]:
    return plan["uavs"][u]["subtasks"][s]["legs"]


def _sub(plan: Plan_, u: int = 0, s: int = 0) -> dict[str, Any]:
    return plan["uavs"][u]["subtasks"][s]


def _set(path: str, value: Any) -> Callable[[Plan_], None]:
    """A mutation that sets the value at a dotted path ('uavs.0.subtasks.0.end')."""

    def mutate(plan: Plan_) -> None:
        *head, last = path.split(".")
        obj: Any = plan
        for key in head:
            obj = obj[int(key)] if isinstance(obj, list) else obj[key]
        if isinstance(obj, list):
            obj[int(last)] = value
        else:
            obj[last] = value

    return mutate


def _pop(path: str) -> Callable[[Plan_], None]:
    def mutate(plan: Plan_) -> None:
        *head, last = path.split(".")
        obj: Any = plan
        for key in head:
            obj = obj[int(key)] if isinstance(obj, list) else obj[key]
        del obj[int(last) if isinstance(obj, list) else last]

    return mutate


def _all(*mutations: Callable[[Plan_], None]) -> Callable[[Plan_], None]:
    def mutate(plan: Plan_) -> None:
        for m in mutations:
            m(plan)

    return mutate


L = "uavs.0.subtasks.0.legs"  # the example's five legs
S = "uavs.0.subtasks.0"

# (base plan, mutation, a regex that some violation must match)
CASES: dict[str, tuple[Callable[[], Plan_], Callable[[Plan_], None], str]] = {
    # rule 1: every package once
    "1-both": (
        example,
        lambda p: p["failed"].append({"package": "g7", "uav": "u0", "reason": "x"}),
        r"package g7 is both delivered \(uavs\[0\] \(u0\) subtask 0\) and failed \(failed\[1\]",
    ),
    "1-neither": (example, _set("failed", []), r"package g9 is neither delivered nor failed"),
    "1-failed-twice": (
        example,
        lambda p: p["failed"].append(dict(p["failed"][0])),
        r"package g9 is listed as failed 2 times",
    ),
    "1-delivered-twice": (
        shared,
        _set("uavs.1.subtasks.0.package", "g0"),
        r"package g0 is delivered 2 times: uavs\[0\] \(u0\) subtask 0; uavs\[1\] \(u1\) subtask 0",
    ),
    "1-empty-reason": (
        example,
        _set("failed.0.reason", "  "),
        r"failed\[0\] \(g9\): reason is empty",
    ),
    "1-unknown-package": (
        example,
        _set("failed.0.package", "g99"),
        r"failed\[0\] \(g99\): package g99 is not a node",
    ),
    "1-package-is-depot": (
        example,
        _set(f"{S}.package", "d0"),
        r"uavs\[0\] \(u0\) subtask 0: package d0 is a depot node, not a package",
    ),
    "1-failed-unknown-uav": (
        example,
        _set("failed.0.uav", "u7"),
        r"failed\[0\] \(g9\): uav u7 is not one of the plan's UAVs",
    ),
    # rule 2: timelines
    "2-overlap": (
        shared,
        _set("uavs.0.subtasks.1.start", 250.0),
        r"uavs\[0\] \(u0\) subtask 1: starts at t = 250.0 s, before the previous subtask ends "
        r"at t = 260.0 s",
    ),
    "2-depot-chain": (
        shared,
        _set("uavs.0.subtasks.1.depot_from", "d0"),
        r"subtask 1: departs from d0 but the previous subtask ended at d1",
    ),
    "2-depot-is-interchange": (
        example,
        _set(f"{S}.depot_to", "i3"),
        r"subtask 0: depot_to i3 is an interchange, not a depot",
    ),
    "2-depot-unknown": (
        example,
        _set(f"{S}.depot_from", "d5"),
        r"subtask 0: depot_from d5 is not a node",
    ),
    "2-end-before-start": (
        shared,
        _set("uavs.1.subtasks.1.end", 299.0),
        r"uavs\[1\] \(u1\) subtask 1: ends at t = 299.0 s, before it starts at t = 300.0 s",
    ),
    "2-negative-start": (
        example,
        _all(_set(f"{S}.start", -5.0), _set(f"{L}.0.depart", -5.0), _set(f"{L}.0.arrive", 35.0)),
        r"subtask 0: starts at t = -5.0 s, before t = 0",
    ),
    "2-duplicate-uav-id": (
        shared,
        _set("uavs.2.id", "u0"),
        r"uavs\[2\] \(u0\): id u0 is used again \(first by uavs\[0\]\)",
    ),
    # rule 3: legs chain
    "3-leg-location": (
        example,
        _set(f"{L}.3.from", "i9"),
        r"leg 3 \(fly i9→g7\): begins at i9 but leg 2 ended at i12",
    ),
    "3-leg-earlier": (
        example,
        _set(f"{L}.1.start", 39.0),
        r"leg 1 \(hold at i3\): begins at t = 39.0 s, before leg 0 ended at t = 40.0 s",
    ),
    "3-first-before-start": (
        example,
        _set(f"{S}.start", 1.0),
        r"leg 0 \(fly d0→i3\): departs at t = 0.0 s, before the subtask starts at t = 1.0 s",
    ),
    "3-first-elsewhere": (
        example,
        _set(f"{L}.0.from", "i9"),
        r"leg 0 \(fly i9→i3\): departs from i9 but the subtask starts at d0",
    ),
    "3-last-elsewhere": (
        shared,
        _set("uavs.0.subtasks.0.depot_to", "d0"),
        r"uavs\[0\] \(u0\) subtask 0: the last leg arrives at d1, not at depot_to d0",
    ),
    "3-last-not-at-end": (
        example,
        _set(f"{S}.end", 812.0),
        r"subtask 0: the last leg arrives at t = 811.0 s but the subtask ends at t = 812.0 s",
    ),
    "3-package-not-reached": (
        shared,
        _all(_set("uavs.0.subtasks.0.package", "g3"), _set("failed", [])),
        r"uavs\[0\] \(u0\) subtask 0: no leg arrives at its package g3",
    ),
    "3-no-legs-moving": (
        shared,
        _all(
            _set("uavs.1.subtasks.1.depot_to", "d0"),
        ),
        r"uavs\[1\] \(u1\) subtask 1: has no legs; only a reposition",
    ),
    "3-no-legs-delivery": (
        shared,
        _all(_set("uavs.1.subtasks.1.package", "g3"), _set("failed", [])),
        r"uavs\[1\] \(u1\) subtask 1: has no legs",
    ),
    "3-unknown-leg-kind": (
        example,
        _set(f"{L}.1.kind", "teleport"),
        r"leg 1: kind must be fly, hold or ride, got 'teleport'",
    ),
    # rule 4: flights
    "4-arrival": (
        example,
        _all(_set(f"{L}.0.arrive", 40.5), _set(f"{L}.1.start", 40.5)),
        r"leg 0 \(fly d0→i3\): arrive − depart = 40.5 s but distance/speed = 40.0 s",
    ),
    "4-node-moved": (
        example,
        _set("nodes.i3.x", 615.0),
        r"leg 0 \(fly d0→i3\): arrive − depart = 40.0 s but distance/speed = 41.0 s",
    ),
    "4-speed": (
        example,
        _set("params.uav_speed", 12.0),
        r"leg 0 \(fly d0→i3\): arrive − depart = 40.0 s but distance/speed = 50.0 s",
    ),
    "4-unknown-node": (
        example,
        _set(f"{L}.4.to", "d9"),
        r"leg 4 \(fly g7→d9\): to d9 is not a node",
    ),
    # rule 5: holds
    "5-hold-backwards": (
        example,
        _set(f"{L}.1.end", 39.0),
        r"leg 1 \(hold at i3\): ends at t = 39.0 s, before it starts at t = 40.0 s",
    ),
    "5-hold-at-depot": (
        example,
        _all(
            _set(f"{L}.0.to", "d0"),
            _set(f"{L}.0.arrive", 0.0),
            _set(f"{L}.1.at", "d0"),
        ),
        r"leg 1 \(hold at d0\): holds at a depot, not at an interchange",
    ),
    # rule 6: rides
    "6-wait": (
        example,
        _all(_set(f"{L}.2.depart", 96.0), _set(f"{L}.2.arrive", 306.0)),
        r"leg 2 \(ride r1 i3→i12\): depart − board = 41.0 s but wait\(i3\) = 42.0 s",
    ),
    "6-ride-time": (
        example,
        _all(_set(f"{L}.2.arrive", 306.0)),
        r"leg 2 \(ride r1 i3→i12\): arrive − depart = 209.0 s but times\[i12\] − times\[i3\] = "
        r"210.0 s on route r1",
    ),
    "6-wrong-direction": (
        example,
        _set("routes.r1.stops", ["i12", "i9", "i3"]),
        r"leg 2 \(ride r1 i3→i12\): i12 does not come after i3 on route r1",
    ),
    "6-not-a-stop": (
        example,
        _set("routes.r1", {"stops": ["i3", "i9"], "times": [0.0, 95.0]}),
        r"leg 2 \(ride r1 i3→i12\): i12 is not a stop of route r1",
    ),
    "6-unknown-route": (
        example,
        _set(f"{L}.2.route", "r2"),
        r"leg 2 \(ride r2 i3→i12\): route r2 is not in routes",
    ),
    "6-times-decrease": (
        example,
        _set("routes.r1.times", [0.0, 300.0, 210.0]),
        r"routes\.r1: times decrease from times\[1\] = 300.0 s to times\[2\] = 210.0 s",
    ),
    "6-lengths": (
        example,
        _set("routes.r1.times", [0.0, 210.0]),
        r"routes\.r1: 3 stops but 2 times",
    ),
    "6-stop-not-interchange": (
        example,
        _set("routes.r1.stops.1", "g9"),
        r"routes\.r1: stop g9 is a package, not an interchange",
    ),
    "6-stop-unknown": (
        example,
        _set("routes.r1.stops.1", "i99"),
        r"routes\.r1: stop i99 is not a node",
    ),
    "6-no-wait": (
        example,
        _pop("nodes.i3.wait"),
        r"leg 2 \(ride r1 i3→i12\): interchange i3 has no wait",
    ),
    "6-negative-time": (
        example,
        _set("routes.r1.times.0", -1.0),
        r"routes\.r1: times\[0\] = -1.0 s is negative",
    ),
    # rule 7: flight budget
    "7-per-leg": (
        example,
        _set("params.flight_budget", 800.0),
        r"subtask 0 \(d0→g7→d0\): flight time from package g7 to d0 is 411.0 s, more than "
        r"flight_budget/2 = 400.0 s \(per_leg\)",
    ),
    "7-round-trip": (
        example,
        _all(_set("params.budget_mode", "round_trip"), _set("params.flight_budget", 543.0)),
        r"subtask 0 \(d0→g7→d0\): flight time 133.0 s \+ 411.0 s = 544.0 s, more than "
        r"flight_budget = 543.0 s \(round_trip\)",
    ),
    "7-reposition": (
        shared,
        _set("params.flight_budget", 280.0),
        r"uavs\[0\] \(u0\) subtask 1 \(reposition d1→d0\): flight time 290.0 s exceeds "
        r"flight_budget = 280.0 s",
    ),
    # rule 8: capacity
    "8-capacity-1": (
        shared,
        _set("params.capacity", 1),
        r"capacity: interchange i0 is occupied by 2 UAVs \(u0, u1\) at t = 30.0 s, more than "
        r"capacity 1",
    ),
    "8-capacity-2-overlap": (
        shared,
        _all(
            _set("uavs.2.subtasks.0.legs.1.end", 49.5), _set("uavs.2.subtasks.0.legs.2.board", 49.5)
        ),
        r"capacity: interchange i0 is occupied by 3 UAVs \(u0, u1, u2\) at t = 49.5 s, more "
        r"than capacity 2",
    ),
    # rule 9: metrics
    "9-makespan": (
        example,
        _set("metrics.makespan", 800.0),
        r"metrics: makespan = 800.0 s but the latest subtask end is 811.0 s",
    ),
    "9-delivered": (
        example,
        _set("metrics.delivered", 2),
        r"metrics: delivered = 2 but the plan has 1 delivering subtasks",
    ),
    "9-failed": (
        example,
        _set("metrics.failed", 0),
        r"metrics: failed = 0 but the plan has 1 entries in failed",
    ),
    # structure: missing or ill-typed fields, non-finite numbers
    "s-missing-routes": (example, _pop("routes"), r"^plan: 'routes' is missing$"),
    "s-version": (example, _set("version", 2), r"^plan: version must be 1, got 2$"),
    "s-planner": (example, _set("planner", 3), r"^plan: planner must be a string, got 3$"),
    "s-capacity-zero": (example, _set("params.capacity", 0), r"capacity must be an integer >= 1"),
    "s-capacity-float": (example, _set("params.capacity", 1.5), r"capacity must be an integer"),
    "s-capacity-bool": (example, _set("params.capacity", True), r"capacity must be an integer"),
    "s-speed-negative": (example, _set("params.uav_speed", -1.0), r"uav_speed must be > 0"),
    "s-speed-string": (
        example,
        _set("params.uav_speed", "fast"),
        r"params: uav_speed must be a number, got 'fast'",
    ),
    "s-budget-mode": (example, _set("params.budget_mode", "both"), r"budget_mode must be"),
    "s-params-missing": (example, _pop("params.capacity"), r"params: 'capacity' is missing"),
    "s-nan": (
        example,
        _set(f"{L}.3.depart", float("nan")),
        r"leg 3 \(fly i12→g7\): depart must be a finite number, got nan",
    ),
    "s-inf": (example, _set(f"{S}.end", float("inf")), r"subtask 0: end must be a finite number"),
    "s-huge-int": (example, _set("nodes.g7.x", 10**400), r"nodes\.g7: x must be a finite number"),
    "s-node-x": (example, _set("nodes.d0.x", "east"), r"nodes\.d0: x must be a number, got 'east'"),
    "s-node-bool": (
        example,
        _set("nodes.d0.y", False),
        r"nodes\.d0: y must be a number, got false",
    ),
    "s-node-kind": (example, _set("nodes.d0.kind", "warehouse"), r"nodes\.d0: kind must be"),
    "s-node-not-object": (example, _set("nodes.g9", [1, 2]), r"nodes\.g9 must be an object"),
    "s-negative-wait": (example, _set("nodes.i9.wait", -3.0), r"nodes\.i9: wait must be >= 0"),
    "s-legs-not-list": (example, _set(f"{S}.legs", {}), r"subtask 0: legs must be an array"),
    "s-subtasks-missing": (example, _pop("uavs.1.subtasks"), r"uavs\[1\] \(u1\): 'subtasks' is"),
    "s-uavs-not-list": (example, _set("uavs", {}), r"plan: uavs must be an array"),
    "s-leg-missing-field": (
        example,
        _pop(f"{L}.2.board"),
        r"leg 2 \(ride r1 i3→i12\): 'board' is missing",
    ),
    "s-package-missing": (example, _pop(f"{S}.package"), r"subtask 0: 'package' is missing"),
    "s-uav-id": (example, _set("uavs.0.id", 0), r"uavs\[0\]: id must be a string, got 0"),
    "s-metric-type": (example, _set("metrics.delivered", "1"), r"delivered must be an integer"),
    "s-metric-negative": (example, _set("metrics.makespan", -1.0), r"makespan must be >= 0"),
    "s-failed-reason-missing": (
        example,
        _pop("failed.0.reason"),
        r"failed\[0\] \(g9\): 'reason' is missing",
    ),
    "s-route-stops-short": (
        example,
        _set("routes.r9", {"stops": ["i3"], "times": [0.0]}),
        r"routes\.r9: has 1 stop\(s\), a route needs at least 2",
    ),
    "s-route-times-type": (
        example,
        _set("routes.r1.times.1", "95"),
        r"routes\.r1\.times\[1\]: t must be a number",
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_broken_plan_is_reported(case: str) -> None:
    base, mutate, pattern = CASES[case]
    plan = base()
    assert verify_plan(plan) == []
    mutate(plan)
    violations = verify_plan(plan)
    assert any(re.search(pattern, v) for v in violations), "\n".join(violations)
    # JSON text round trip gives the same result (NaN/inf survive Python's JSON)
    if not any(isinstance(x, int) and abs(x) > 1e300 for x in _numbers(plan)):
        assert verify_plan(json.dumps(plan)) == violations


@pytest.mark.parametrize("case", sorted(CASES))
def test_schema_invalid_mutations_are_reported(case: str) -> None:
    """Cross-check against the shipped JSON Schema: schema-invalid ⇒ verify reports it."""
    base, mutate, _ = CASES[case]
    plan = base()
    mutate(plan)
    if not schema_valid(plan):
        assert reported(plan)


def test_cases_cover_every_rule() -> None:
    rules = {case.split("-")[0] for case in CASES}
    assert rules == {"1", "2", "3", "4", "5", "6", "7", "8", "9", "s"}


def _numbers(obj: Any) -> list[Any]:
    if isinstance(obj, dict):
        return [x for v in obj.values() for x in _numbers(v)]
    if isinstance(obj, list):
        return [x for v in obj for x in _numbers(v)]
    return [obj] if isinstance(obj, (int, float)) else []


def test_messages_do_not_cascade_for_one_flight() -> None:
    plan = example()
    _legs(plan)[3]["arrive"] = 400.5  # arrives late: its own duration and the next leg's start
    assert verify_plan(plan) == [
        "uavs[0] (u0) subtask 0 leg 3 (fly i12→g7): arrive − depart = 93.5 s but "
        "distance/speed = 93.0 s",
        "uavs[0] (u0) subtask 0 leg 4 (fly g7→d0): begins at t = 400.0 s, before leg 3 ended "
        "at t = 400.5 s",
    ]


def test_many_problems_are_all_listed() -> None:
    plan = example()
    plan["metrics"]["makespan"] = 1.0
    plan["params"]["uav_speed"] = "x"
    plan["nodes"]["d0"]["x"] = None
    plan["failed"][0]["reason"] = ""
    violations = verify_plan(plan)
    assert len(violations) == 4, violations


def test_tolerances() -> None:
    plan = example()
    _legs(plan)[0]["arrive"] = 40.0 + 30e-6  # relative error 7.5e-7 < 1e-6
    _legs(plan)[1]["start"] = 40.0 + 30e-6
    assert verify_plan(plan) == []
    assert verify_plan(plan, rel_tol=1e-7) != []
    assert verify_plan(plan, rel_tol=0.0, abs_tol=1e-4) == []
    with pytest.raises(InvalidInputError, match="rel_tol"):
        verify_plan(plan, rel_tol=-1.0)
    with pytest.raises(InvalidInputError, match="abs_tol"):
        verify_plan(plan, abs_tol=math.nan)


def test_zero_length_flight_has_an_absolute_floor() -> None:
    plan = example()
    legs = _legs(plan)
    # a zero-length hop i12 → i12 inserted after the ride
    legs.insert(3, {"kind": "fly", "from": "i12", "to": "i12", "depart": 307.0, "arrive": 307.0})
    assert verify_plan(plan) == []
    legs[3]["arrive"] = 307.0 + 5e-7
    legs[4]["depart"] = 307.0 + 5e-7
    legs[4]["arrive"] = 400.0 + 5e-7
    legs[5]["depart"] = 400.0 + 5e-7
    legs[5]["arrive"] = 811.0 + 5e-7
    assert verify_plan(plan) == []
    legs[3]["arrive"] = 307.1
    assert any("leg 3 (fly i12→i12): arrive − depart = 0.1" in v for v in verify_plan(plan))


def test_noop_reposition_without_legs_is_valid_and_others_are_not() -> None:
    plan = shared()
    assert _sub(plan, 1, 1)["legs"] == []
    assert verify_plan(plan) == []
    _sub(plan, 1, 1)["end"] = 310.0
    assert any("has no legs" in v for v in verify_plan(plan))


def test_gaps_between_legs_and_subtasks_are_allowed() -> None:
    plan = shared()
    # u1 waits 20 s at i1 before flying on: shift its last two flights and the subtask end
    legs = _legs(plan, 1, 0)
    for leg in legs[2:]:
        leg["depart"] += 20.0
        leg["arrive"] += 20.0
    _sub(plan, 1, 0)["end"] += 20.0
    _sub(plan, 1, 1)["start"] += 30.0
    _sub(plan, 1, 1)["end"] += 30.0
    assert verify_plan(plan) == []


def test_plan_without_subtasks_has_makespan_zero() -> None:
    plan = example()
    plan["uavs"] = [{"id": "u0", "subtasks": []}, {"id": "u1", "subtasks": []}]
    plan["failed"].append({"package": "g7", "reason": "unreachable"})
    plan["metrics"] = {"makespan": 0.0, "delivered": 0, "failed": 2}
    assert verify_plan(plan) == []
    plan["metrics"]["makespan"] = 5.0
    assert verify_plan(plan) == ["metrics: makespan = 5.0 s but the latest subtask end is 0.0 s"]


def test_extra_metrics_and_fields_are_allowed() -> None:
    plan = example()
    plan["metrics"]["rides"] = 1
    plan["nodes"]["d0"]["name"] = "central"
    assert verify_plan(plan) == []


# ------------------------------------------------------------ not a plan at all


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("not-json.json", r"not-json\.json is not valid JSON: .*line 2"),
        ("not-a-plan.json", r"not-a-plan\.json is not a uavhitch plan: it has no 'format' field"),
        ("missing.json", r"cannot read plan file .*missing\.json"),
    ],
)
def test_files_that_are_not_plans(source: str, message: str) -> None:
    with pytest.raises(InvalidInputError, match=message):
        verify_plan(DATA / source)


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("[1, 2]", r"its top level is an array, not an object"),
        ('{"format": "geojson"}', r"format is 'geojson', expected 'uavhitch-plan'"),
        ("{oops", r"plan text is not valid JSON"),
        (42, r"cannot verify a int"),
        ({"format": None}, r"format is null"),
    ],
)
def test_inputs_that_are_not_plans(source: Any, message: str) -> None:
    with pytest.raises(InvalidInputError, match=message):
        verify_plan(source)


def test_load_plan_data_of_a_plan_object() -> None:
    data = example()
    assert load_plan_data(Plan.from_dict(data)) == data


# ----------------------------------------------------- capacity: half-open sweep


def ride_plan(intervals: list[tuple[float, float]], capacity: int) -> Plan_:
    """One UAV per interval: each occupies interchange i0 during [board, depart).

    i0 has wait 0 and lies on the depot; each UAV flies there (0 s), holds until its
    board time, rides r0 to i1 (100 s), drops its package at i1 and flies home (100 s).
    """
    nodes: dict[str, Any] = {
        "d0": {"kind": "depot", "x": 0.0, "y": 0.0},
        "i0": {"kind": "interchange", "x": 0.0, "y": 0.0, "wait": 0.0},
        "i1": {"kind": "interchange", "x": 1000.0, "y": 0.0, "wait": 0.0},
    }
    uavs = []
    ends = []
    for k, (board, depart) in enumerate(intervals):
        nodes[f"g{k}"] = {"kind": "package", "x": 1000.0, "y": 0.0}
        legs: list[dict[str, Any]] = [
            {"kind": "fly", "from": "d0", "to": "i0", "depart": 0.0, "arrive": 0.0}
        ]
        if board > 0:
            legs.append({"kind": "hold", "at": "i0", "start": 0.0, "end": board})
        arrive = depart + 100.0
        legs += [
            {"kind": "ride", "route": "r0", "from": "i0", "to": "i1", "board": board,
             "depart": depart, "arrive": arrive},
            {"kind": "fly", "from": "i1", "to": f"g{k}", "depart": arrive, "arrive": arrive},
            {"kind": "fly", "from": f"g{k}", "to": "d0", "depart": arrive,
             "arrive": arrive + 100.0},
        ]  # fmt: skip
        ends.append(arrive + 100.0)
        uavs.append(
            {
                "id": f"u{k}",
                "subtasks": [
                    {"depot_from": "d0", "package": f"g{k}", "depot_to": "d0", "start": 0.0,
                     "end": arrive + 100.0, "legs": legs}
                ],
            }
        )  # fmt: skip
    return {
        "format": "uavhitch-plan",
        "version": 1,
        "planner": "test",
        "params": {"uav_speed": 10.0, "flight_budget": 1e6, "budget_mode": "per_leg",
                   "capacity": capacity},
        "nodes": nodes,
        "routes": {"r0": {"stops": ["i0", "i1"], "times": [0.0, 100.0]}},
        "uavs": uavs,
        "failed": [],
        "metrics": {"makespan": max(ends, default=0.0), "delivered": len(uavs), "failed": 0},
    }  # fmt: skip


@pytest.mark.parametrize(
    ("intervals", "capacity", "valid"),
    [
        ([(0, 10), (10, 20)], 1, True),  # touching: half-open
        ([(10, 20), (0, 10)], 1, True),
        ([(0, 10), (9, 20)], 1, False),
        ([(0, 10), (10 - 1e-9, 20)], 1, True),  # overlap below abs_tol
        ([(0, 10), (10 - 1e-3, 20)], 1, False),
        ([(0, 10), (5, 5)], 1, True),  # empty interval occupies nothing
        ([(0, 10), (0, 10)], 2, True),  # capacity 2 allows two
        ([(0, 10), (0, 10), (5, 6)], 2, False),
        ([(0, 10), (0, 5), (5, 10)], 2, True),
        ([(0, 10), (2, 8), (8, 12), (3, 4)], 2, False),
    ],
)
def test_capacity_is_half_open(
    intervals: list[tuple[float, float]], capacity: int, valid: bool
) -> None:
    violations = verify_plan(ride_plan(intervals, capacity))
    assert (violations == []) == valid, violations
    if not valid:
        assert all(v.startswith("capacity: interchange i0 is occupied by") for v in violations)


def test_capacity_message_names_time_and_uavs() -> None:
    assert verify_plan(ride_plan([(0, 10), (9, 20), (30, 40), (35, 36)], 1)) == [
        "capacity: interchange i0 is occupied by 2 UAVs (u0, u1) at t = 9.0 s, more than "
        "capacity 1",
        "capacity: interchange i0 is occupied by 2 UAVs (u2, u3) at t = 35.0 s, more than "
        "capacity 1",
    ]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(0, 30), st.integers(0, 10)).map(lambda t: (t[0], t[0] + t[1])),
        min_size=1,
        max_size=6,
    ),
    st.integers(1, 3),
)
def test_capacity_sweep_matches_brute_force(intervals: list[tuple[int, int]], cap: int) -> None:
    """The sweep line agrees with counting, at every start, the intervals that contain it."""
    nonempty = [(a, b) for a, b in intervals if b > a]
    worst = max((sum(a <= s < b for a, b in nonempty) for s, _ in nonempty), default=0)
    violations = verify_plan(ride_plan([(float(a), float(b)) for a, b in intervals], cap))
    assert (worst > cap) == bool(violations), violations


# --------------------------------------------------------- budget at the boundary


def budget_plan(out: float, back: float, budget: float, mode: str) -> Plan_:
    """d0 → g0 → d1 straight, speed 1 m/s: flight times out and back exactly."""
    return {
        "format": "uavhitch-plan",
        "version": 1,
        "planner": "test",
        "params": {"uav_speed": 1.0, "flight_budget": budget, "budget_mode": mode,
                   "capacity": 1},
        "nodes": {
            "d0": {"kind": "depot", "x": 0.0, "y": 0.0},
            "g0": {"kind": "package", "x": out, "y": 0.0},
            "d1": {"kind": "depot", "x": out, "y": back},
        },
        "routes": {},
        "uavs": [{"id": "u0", "subtasks": [
            {"depot_from": "d0", "package": "g0", "depot_to": "d1", "start": 0.0,
             "end": out + back, "legs": [
                 {"kind": "fly", "from": "d0", "to": "g0", "depart": 0.0, "arrive": out},
                 {"kind": "fly", "from": "g0", "to": "d1", "depart": out, "arrive": out + back},
             ]}]}],
        "failed": [],
        "metrics": {"makespan": out + back, "delivered": 1, "failed": 0},
    }  # fmt: skip


@pytest.mark.parametrize(
    ("out", "back", "budget", "per_leg_ok", "round_trip_ok"),
    [
        (500.0, 500.0, 1000.0, True, True),  # both exactly at the limit
        (500.0, 100.0, 1000.0, True, True),
        (500.001, 100.0, 1000.0, False, True),  # one leg just over T/2
        (100.0, 500.001, 1000.0, False, True),
        (700.0, 100.0, 1000.0, False, True),
        (600.0, 400.01, 1000.0, False, False),  # sum just over T (rel_tol: 1e-3 s)
        (500.0, 500.0, 999.99, False, False),
        (500.0, 500.0, 1000.0 * (1 - 5e-7), True, True),  # within rel_tol
    ],
)
def test_budget_modes_at_the_boundary(
    out: float, back: float, budget: float, per_leg_ok: bool, round_trip_ok: bool
) -> None:
    per_leg = verify_plan(budget_plan(out, back, budget, "per_leg"))
    round_trip = verify_plan(budget_plan(out, back, budget, "round_trip"))
    assert (per_leg == []) == per_leg_ok, per_leg
    assert (round_trip == []) == round_trip_ok, round_trip
    assert all("(per_leg)" in v for v in per_leg)
    assert all("(round_trip)" in v for v in round_trip)


def test_reposition_budget_is_the_whole_battery_in_both_modes() -> None:
    for mode in ("per_leg", "round_trip"):
        plan = budget_plan(300.0, 400.0, 1000.0, mode)
        sub = plan["uavs"][0]["subtasks"][0]
        sub["package"] = None
        plan["nodes"]["g0"]["kind"] = "interchange"  # the turning point is no package now
        plan["nodes"]["g0"]["wait"] = 0.0
        plan["metrics"]["delivered"] = 0
        assert verify_plan(plan) == []  # 700 s <= T even though 400 s > T/2
        plan["params"]["flight_budget"] = 699.0
        assert verify_plan(plan) == [
            "uavs[0] (u0) subtask 0 (reposition d0→d1): flight time 700.0 s exceeds "
            "flight_budget = 699.0 s"
        ]


# --------------------------------------------- property: random valid plans


def _occupancy_ok(busy: list[tuple[float, float, int]], a: float, b: float, cap: int) -> bool:
    """Fewer than ``cap`` UAVs at every instant of [a, b) (b > a), brute force."""
    points = [a] + [s for s, _, _ in busy if a < s < b]
    return all(len({u for s, e, u in busy if s <= p < e}) < cap for p in points)


def random_valid_plan(seed: int) -> Plan_:
    """A plan that satisfies every rule by construction (a CABPS-like reservation table).

    Random depots, packages, interchanges (waits, some 0) and routes (non-decreasing
    times); each UAV serves random packages with 0–2 rides out and back, random idle
    gaps, random repositions; boarding waits (hold legs) until the interchange has a
    free slot for the whole occupancy; the budget is set to just cover the worst
    subtask (sometimes exactly).
    """
    rng = np.random.default_rng(seed)
    crowded = rng.random() < 0.5  # few interchanges, long waits: many boarding conflicts
    n_dep, n_pkg = int(rng.integers(1, 4)), int(rng.integers(1, 9))
    n_ic = 2 if crowded else int(rng.integers(2, 7))
    n_uav, cap = int(rng.integers(1, 7 if crowded else 5)), int(rng.integers(1, 4))
    speed = float(rng.uniform(5.0, 20.0))

    def xy() -> tuple[float, float]:
        x, y = rng.uniform(0.0, 500.0 if crowded else 5000.0, size=2)
        if rng.random() < 0.3:
            x, y = round(x), round(y)
        return float(x), float(y)

    nodes: dict[str, Any] = {}
    for k in range(n_dep):
        nodes[f"d{k}"] = dict(zip(("x", "y"), xy(), strict=True)) | {"kind": "depot"}
    for k in range(n_pkg):
        nodes[f"g{k}"] = dict(zip(("x", "y"), xy(), strict=True)) | {"kind": "package"}
    for k in range(n_ic):
        wait = 0.0 if rng.random() < 0.2 else float(rng.uniform(1.0, 200.0 if crowded else 60.0))
        nodes[f"i{k}"] = dict(zip(("x", "y"), xy(), strict=True)) | {
            "kind": "interchange",
            "wait": wait,
        }
    routes: dict[str, Any] = {}
    for k in range(int(rng.integers(1, 4))):
        size = int(rng.integers(2, min(4, n_ic) + 1))
        stops = [f"i{j}" for j in rng.permutation(n_ic)[:size]]
        steps = [0.0 if rng.random() < 0.15 else float(rng.uniform(5.0, 300.0)) for _ in stops]
        times = [float(t) for t in np.cumsum([0.0, *steps[1:]])]
        routes[f"r{k}"] = {"stops": stops, "times": times}
    busy: dict[str, list[tuple[float, float, int]]] = {}

    def dist(a: str, b: str) -> float:
        return math.hypot(nodes[b]["x"] - nodes[a]["x"], nodes[b]["y"] - nodes[a]["y"]) / speed

    def travel(
        ui: int, pos: str, t: float, goal: str, legs: list[dict[str, Any]]
    ) -> tuple[float, float]:
        """Append legs pos → goal with 0–2 rides; return (time, flight used)."""
        flown = 0.0
        for _ in range(int(rng.integers(0, 3))):
            rid = f"r{int(rng.integers(len(routes)))}"
            stops, times = routes[rid]["stops"], routes[rid]["times"]
            i = int(rng.integers(len(stops) - 1))
            k = int(rng.integers(i + 1, len(stops)))
            a = stops[i]
            if pos != a:
                ft = dist(pos, a)
                legs.append({"kind": "fly", "from": pos, "to": a, "depart": t, "arrive": t + ft})
                t, flown = t + ft, flown + ft
            occupy = nodes[a]["wait"] + (float(rng.uniform(0, 20)) if rng.random() < 0.3 else 0)
            board = t
            if occupy > 0:
                candidates = sorted({t} | {e for _, e, _ in busy.get(a, []) if e > t})
                board = next(
                    c for c in candidates if _occupancy_ok(busy.get(a, []), c, c + occupy, cap)
                )
                busy.setdefault(a, []).append((board, board + occupy, ui))
            if board > t:
                legs.append({"kind": "hold", "at": a, "start": t, "end": board})
            depart = board + occupy
            arrive = depart + (times[k] - times[i])
            legs.append({"kind": "ride", "route": rid, "from": a, "to": stops[k],
                         "board": board, "depart": depart, "arrive": arrive})  # fmt: skip
            t, pos = arrive, stops[k]
            if rng.random() < 0.3:
                t += float(rng.uniform(0, 30))  # idle where it landed
        ft = dist(pos, goal)
        legs.append({"kind": "fly", "from": pos, "to": goal, "depart": t, "arrive": t + ft})
        return t + ft, flown + ft

    order = rng.permutation(n_pkg)
    n_failed = int(rng.integers(0, n_pkg))  # at least one delivery
    failed_ids = [f"g{j}" for j in order[:n_failed]]
    assign = [[] for _ in range(n_uav)]  # type: list[list[str]]
    for j in order[n_failed:]:
        assign[int(rng.integers(n_uav))].append(f"g{j}")
    uavs, needs, repositions, ends = [], [], [], []
    for ui in range(n_uav):
        pos, t = f"d{int(rng.integers(n_dep))}", 0.0
        subtasks = []
        for g in assign[ui]:
            if rng.random() < 0.3:  # a reposition first
                d2 = f"d{int(rng.integers(n_dep))}"
                legs: list[dict[str, Any]] = []
                t1, flown = travel(ui, pos, t, d2, legs) if d2 != pos else (t, 0.0)
                subtasks.append({"depot_from": pos, "package": None, "depot_to": d2,
                                 "start": t, "end": t1, "legs": legs})  # fmt: skip
                repositions.append(flown)
                pos, t = d2, t1
            start = t + (float(rng.uniform(0, 50)) if rng.random() < 0.3 else 0.0)
            legs = []
            t1, out = travel(ui, pos, start, g, legs)
            d2 = f"d{int(rng.integers(n_dep))}"
            t2, back = travel(ui, g, t1, d2, legs)
            subtasks.append({"depot_from": pos, "package": g, "depot_to": d2, "start": start,
                             "end": t2, "legs": legs})  # fmt: skip
            needs.append((out, back))
            pos, t = d2, t2
        ends += [s["end"] for s in subtasks]
        uavs.append({"id": f"u{ui}", "subtasks": subtasks})
    mode = "per_leg" if rng.random() < 0.5 else "round_trip"
    need = max(
        [2 * max(o, b) if mode == "per_leg" else o + b for o, b in needs] + repositions + [1.0]
    )
    budget = need if rng.random() < 0.3 else need * float(rng.uniform(1.0, 2.0))
    failed = [
        {"package": g, "uav": f"u{int(rng.integers(n_uav))}" if rng.random() < 0.5 else None,
         "reason": "no path within the flight budget"}
        for g in failed_ids
    ]  # fmt: skip
    return {
        "format": "uavhitch-plan",
        "version": 1,
        "planner": "random",
        "params": {"uav_speed": speed, "flight_budget": budget, "budget_mode": mode,
                   "capacity": cap},
        "nodes": nodes,
        "routes": routes,
        "uavs": uavs,
        "failed": failed,
        "metrics": {"makespan": max(ends, default=0.0), "delivered": n_pkg - n_failed,
                    "failed": n_failed},
    }  # fmt: skip


SEEDS = st.integers(0, 2**32 - 1)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(SEEDS)
def test_random_valid_plans_pass(seed: int) -> None:
    plan = random_valid_plan(seed)
    assert verify_plan(plan) == []
    assert schema_valid(plan)
    assert verify_plan(Plan.from_dict(json.loads(json.dumps(plan)))) == []


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(SEEDS, st.data())
def test_one_shifted_arrival_is_caught(seed: int, data: st.DataObject) -> None:
    plan = random_valid_plan(seed)
    flights = [
        (ui, si, li)
        for ui, u in enumerate(plan["uavs"])
        for si, s in enumerate(u["subtasks"])
        for li, leg in enumerate(s["legs"])
        if leg["kind"] == "fly"
    ]
    assume(flights)
    ui, si, li = data.draw(st.sampled_from(flights))
    leg = plan["uavs"][ui]["subtasks"][si]["legs"][li]
    duration = leg["arrive"] - leg["depart"]
    tol = max(1e-6 * duration, 1e-6)
    shift = data.draw(st.floats(2.0, 1e4)) * tol * data.draw(st.sampled_from([-1.0, 1.0]))
    leg["arrive"] += shift
    where = f"uavs[{ui}] (u{ui}) subtask {si} leg {li} (fly {leg['from']}→{leg['to']}): "
    violations = verify_plan(plan)
    assert any(v.startswith(where + "arrive − depart") for v in violations), violations


# -------------------------------------- fuzz: structural damage never crashes


def _paths(obj: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix] if prefix else []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out += _paths(v, (*prefix, i))
    return out


JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-3, 3) | st.floats(-1e3, 1e3) | st.text(max_size=3),
    lambda inner: (
        st.lists(inner, max_size=2) | st.dictionaries(st.text(max_size=2), inner, max_size=2)
    ),
    max_leaves=4,
)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(["format-example.json", "capacity-two.json"]), st.data())
def test_structural_damage_is_reported_not_raised(name: str, data: st.DataObject) -> None:
    plan = load(name)
    path = data.draw(st.sampled_from(_paths(plan)))
    parent: Any = plan
    for key in path[:-1]:
        parent = parent[key]
    if data.draw(st.booleans()):
        del parent[path[-1]]
    else:
        parent[path[-1]] = data.draw(JSON_VALUES)
    try:
        violations = verify_plan(plan)
    except InvalidInputError as exc:  # only for "not a plan at all"
        assert "format" in str(exc)
        return
    if not schema_valid(plan):
        assert violations


def test_random_plans_exercise_capacity() -> None:
    """The generator is not vacuous: capacity binds in some plans (holds; a tighter C̄ fails)."""
    holds = tighter_invalid = 0
    for seed in range(60):
        plan = random_valid_plan(seed)
        holds += sum(
            leg["kind"] == "hold" for u in plan["uavs"] for s in u["subtasks"] for leg in s["legs"]
        )
        if plan["params"]["capacity"] > 1:
            plan["params"]["capacity"] -= 1
            tighter_invalid += any(v.startswith("capacity:") for v in verify_plan(plan))
    assert holds >= 3
    assert tighter_invalid >= 3


def test_file_with_byte_order_mark(tmp_path: Path) -> None:
    path = tmp_path / "bom.json"
    path.write_text(json.dumps(example()), encoding="utf-8-sig")
    assert verify_plan(path) == []


def test_missing_nodes_do_not_cascade() -> None:
    plan = example()
    del plan["nodes"]
    assert verify_plan(plan) == ["plan: 'nodes' is missing"]
