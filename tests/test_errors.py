"""The error types: their messages, their fields and their round trip through pickle.

Runs on Dask workers send errors back pickled, so an error must come back with the same
message and the same structured fields (problems, violations, reasons, source).
"""

from __future__ import annotations

import pickle

import pytest

from uavhitch import errors

CASES = [
    errors.InvalidGraphError(["edge (1, 2) has no length"]),
    errors.InvalidGraphError(["node 3 has NaN x", "edge (1, 2) has no length"]),
    errors.InvalidScenarioError("uav.speed: must be a finite number > 0, got -3.0"),
    errors.InvalidScenarioError("uav.speed: bad", "fleet.uavs: bad", source="city.toml"),
    errors.PlanInvalidError(["subtask 0: wait below W_i"]),
    errors.PlanInvalidError([f"violation {i}" for i in range(60)]),
    errors.PlanInvalidError([]),
    errors.UnservableError("no package can be served", {4: "out of range", 2: "no road"}),
]


def _fields(exc: BaseException) -> dict[str, object]:
    names = ("problems", "violations", "reasons", "source")
    return {name: getattr(exc, name) for name in names if hasattr(exc, name)}


@pytest.mark.parametrize("exc", CASES, ids=lambda e: type(e).__name__)
def test_errors_survive_pickle(exc: BaseException) -> None:
    again = pickle.loads(pickle.dumps(exc))
    assert type(again) is type(exc)
    assert str(again) == str(exc)
    assert _fields(again) == _fields(exc)


def test_graph_error_lists_every_problem() -> None:
    exc = errors.InvalidGraphError(["a is wrong", "b is wrong"])
    assert exc.problems == ("a is wrong", "b is wrong")
    assert str(exc).startswith("invalid road graph (2 problems):")
    assert "  - b is wrong" in str(exc)
    assert isinstance(exc, ValueError)


def test_scenario_error_names_its_source_only_with_several_problems() -> None:
    one = errors.InvalidScenarioError("uav.speed: bad", source="city.toml")
    assert str(one) == "uav.speed: bad"
    assert one.source == "city.toml"
    several = errors.InvalidScenarioError("a: bad", "b: bad", source="city.toml")
    assert str(several).startswith("city.toml: invalid scenario (2 problems):")
    with pytest.raises(TypeError):
        errors.InvalidScenarioError()


def test_plan_error_shows_fifty_violations_and_counts_the_rest() -> None:
    exc = errors.PlanInvalidError([f"v{i}" for i in range(60)])
    assert "  - v49" in str(exc)
    assert "  - v50" not in str(exc)
    assert str(exc).endswith("... and 10 more")
    assert str(errors.PlanInvalidError([])) == "plan is invalid (0 violations)"
