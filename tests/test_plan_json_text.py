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
