"""The plan writer's fast indented JSON equals ``json.dumps(indent=1)`` byte for byte."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.plan import _dumps_slow, _Inline, dumps_plan_dict

_scalars = (
    st.none()
    | st.booleans()
    | st.integers(-(10**20), 10**20)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=8)
)
_values = st.recursive(
    _scalars,
    lambda kids: (
        st.lists(kids, max_size=4)
        | st.dictionaries(st.text(max_size=6), kids, max_size=4)
        | st.lists(_scalars, max_size=4).map(_Inline)
    ),
    max_leaves=30,
)


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(st.text(max_size=6), _values, max_size=6))
def test_same_bytes_as_json_dumps(data) -> None:
    """Random nested dicts, lists, unicode and escapes, big integers, floats of every
    size, and one-line arrays: the same text as the placeholder route through
    ``json.dumps(indent=1)``."""
    assert dumps_plan_dict(data) == _dumps_slow(data)
    assert json.loads(dumps_plan_dict(data)) == json.loads(_dumps_slow(data))


def test_plain_dict_is_json_dumps_indent_1() -> None:
    data = {"a": [1, 2.5, {"b": None, "c": []}], "é": {}, "t": True, "s": 'q"\n'}
    assert dumps_plan_dict(data) == json.dumps(data, indent=1) + "\n"


def test_unusual_values_go_through_json_dumps() -> None:
    """Tuples, non-string keys and float subclasses are what json.dumps makes of them."""
    import numpy as np

    data = {"t": (1, 2), "k": {3: "x"}, "f": np.float64(0.1)}
    assert dumps_plan_dict(data) == json.dumps(data, indent=1) + "\n"


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_numbers_are_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="not JSON compliant"):
        dumps_plan_dict({"x": [1.0, {"y": bad}]})


# ---- the schedules written straight from the Plan (Plan.to_json's fast path)

from uavhitch.plan import (  # noqa: E402
    FlyLeg,
    HoldLeg,
    Plan,
    PlanNode,
    PlanParams,
    RideLeg,
    Subtask,
    UavSchedule,
)

_ids = st.text(max_size=5)  # any unicode, quotes and escapes included
_times = st.floats(allow_nan=False, allow_infinity=False) | st.integers(-(10**6), 10**6)
_legs = st.one_of(
    st.builds(FlyLeg, _ids, _ids, _times, _times),
    st.builds(HoldLeg, _ids, _times, _times),
    st.builds(
        RideLeg,
        _ids,
        _ids,
        _ids,
        _times,
        _times,
        _times,
        slots=st.none() | st.integers(0, 10**12),
        path=st.none() | st.lists(_ids, max_size=4).map(tuple),
    ),
)
_subtasks = st.builds(
    Subtask,
    _ids,
    st.none() | _ids,
    _ids,
    _times,
    _times,
    st.lists(_legs, max_size=4).map(tuple),
)
_uavs = st.lists(
    st.builds(UavSchedule, _ids, st.lists(_subtasks, max_size=3).map(tuple)), max_size=3
)


def _plan_with(uavs: list[UavSchedule]) -> Plan:
    return Plan(
        planner="cabps",
        params=PlanParams(uav_speed=15.0, flight_budget=600.0, budget_mode="per_leg", capacity=1),
        nodes={"d0": PlanNode("depot", 0.0, 0.0)},
        routes={},
        uavs=tuple(uavs),
        failed=(),
        metrics={"makespan": 1.0},
    )


@settings(max_examples=300, deadline=None)
@given(_uavs)
def test_schedules_written_directly_are_the_dicts_text(uavs) -> None:
    """Random schedules (every leg kind, slots, paths, null packages, ints for times,
    unicode ids, empty lists at each level): ``Plan.to_json`` writes the very text of
    ``json.dumps(indent=1)`` of ``Plan.to_dict`` (paths on one line)."""
    plan = _plan_with(uavs)
    assert plan.to_json() == _dumps_slow(plan.to_dict())
    assert plan.to_json() == dumps_plan_dict(plan.to_dict())


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_schedules_with_non_finite_times_are_refused(bad: float) -> None:
    plan = _plan_with([UavSchedule("u0", (Subtask("d0", None, "d0", 0.0, bad, ()),))])
    with pytest.raises(ValueError, match="not JSON compliant"):
        plan.to_json()


def test_a_leg_subclass_goes_through_its_dict() -> None:
    """A leg type the direct writer does not know exactly falls back to the dict route."""

    class Later(FlyLeg):
        pass

    leg = Later("d0", "d0", 0.0, 1.0)
    plan = _plan_with([UavSchedule("u0", (Subtask("d0", None, "d0", 0.0, 1.0, (leg,)),))])
    assert plan.to_json() == json.dumps(plan.to_dict(), indent=1) + "\n"
