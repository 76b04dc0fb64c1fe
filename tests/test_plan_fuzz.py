"""Property tests: nothing but InvalidInputError (or violations) from any file (issue 14).

``read_plan`` and ``verify`` are fed random bytes and random mutations of valid plans
(values replaced by arbitrary JSON, keys deleted or added, list items dropped or
duplicated). ``read_plan`` may only succeed or raise ``InvalidInputError``;
``verify_plan`` may only return violations or raise ``InvalidInputError`` (for input
that is not a plan at all). Any other exception is a bug.
"""

from __future__ import annotations

import contextlib
import copy
import json
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uavhitch.errors import InvalidInputError
from uavhitch.plan import Plan, read_plan
from uavhitch.verify import verify_plan, verify_report

DATA = Path(__file__).parent / "data" / "plans"
VALID = [
    json.loads((DATA / name).read_text()) for name in ("format-example.json", "capacity-two.json")
]

json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**30), max_value=10**30)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4)
    ),
    max_leaves=10,
)

FUZZ = settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def _read_bytes(path: Path, data: bytes) -> None:
    path.write_bytes(data)
    with contextlib.suppress(InvalidInputError):
        read_plan(path)
    with contextlib.suppress(InvalidInputError):
        verify_plan(path)


@FUZZ
@given(st.binary(max_size=400))
def test_random_bytes(tmp_path: Path, data: bytes) -> None:
    _read_bytes(tmp_path / "p.json", data)


@FUZZ
@given(st.binary(max_size=200), st.sampled_from(VALID))
def test_valid_plan_with_random_bytes_spliced_in(tmp_path: Path, junk: bytes, plan: Any) -> None:
    text = json.dumps(plan).encode()
    cut = len(junk) % (len(text) + 1)
    _read_bytes(tmp_path / "p.json", text[:cut] + junk + text[cut:])


def _paths(obj: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out += _paths(v, (*prefix, i))
    return out


def _parent(obj: Any, path: tuple[Any, ...]) -> Any:
    for key in path[:-1]:
        obj = obj[key]
    return obj


@st.composite
def mutated_plans(draw: st.DrawFn) -> Any:
    plan = copy.deepcopy(draw(st.sampled_from(VALID)))
    for _ in range(draw(st.integers(1, 4))):
        paths = [p for p in _paths(plan) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent, key = _parent(plan, path), path[-1]
        op = draw(st.sampled_from(["replace", "delete", "add", "duplicate", "number"]))
        if op == "replace":
            parent[key] = draw(json_values)
        elif op == "delete":
            del parent[key]
        elif op == "add" and isinstance(parent, dict):
            parent[draw(st.text(max_size=6))] = draw(json_values)
        elif op == "duplicate" and isinstance(parent, list):
            parent.insert(key, copy.deepcopy(parent[key]))
        elif op == "number":
            parent[key] = draw(st.sampled_from([0, -1, 1e308, -1e308, 10**400, 1e-320, 2**63, 0.5]))
    return plan


@FUZZ
@given(mutated_plans())
def test_mutated_plans(tmp_path: Path, plan: Any) -> None:
    # as an object
    try:
        violations = verify_plan(plan)
    except InvalidInputError:
        violations = None
    assert violations is None or all(isinstance(v, str) and v for v in violations)
    # as a file, through both readers
    path = tmp_path / "p.json"
    path.write_text(json.dumps(plan), encoding="utf-8")
    try:
        parsed = read_plan(path)
    except InvalidInputError:
        parsed = None
    try:
        report = verify_report(path)
    except InvalidInputError:
        report = None
    if parsed is not None and report is not None and report.valid:
        # a plan both readers accept round-trips to the same verdict
        assert verify_plan(parsed) == []


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        (b"[" * 100_000 + b"]" * 100_000, "nested too deeply"),
        (b'{"a":' * 100_000 + b"1" + b"}" * 100_000, "nested too deeply"),
        (b"\xff\xfe{}", "not UTF-8"),
        (bytes(range(256)), "not UTF-8"),
        (b"", "not valid JSON"),
        (b'{"format": 1' + b"0" * 5000 + b"}", "not valid JSON"),
        (b"NaN", "must be a JSON object"),
    ],
)
def test_garbage_files_name_the_problem(tmp_path: Path, data: bytes, needle: str) -> None:
    path = tmp_path / "p.json"
    path.write_bytes(data)
    with pytest.raises(InvalidInputError, match=needle):
        read_plan(path)


def test_a_byte_order_mark_is_accepted_by_both_readers(tmp_path: Path) -> None:
    path = tmp_path / "bom.json"
    path.write_bytes(b"\xef\xbb\xbf" + (DATA / "format-example.json").read_bytes())
    assert isinstance(read_plan(path), Plan)
    assert verify_plan(path) == []


def test_a_folder_or_missing_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match="is a directory"):
        read_plan(tmp_path)
    with pytest.raises(InvalidInputError, match="cannot read plan file"):
        read_plan(tmp_path / "missing.json")
