"""Rule 9 in full: every metric of a plan is recomputed from its legs (issue 14).

The audit found that ``uavhitch verify`` accepted tampered ``rides``,
``expected_payment`` and ``mean_delivery_time``; each is now recomputed as
``docs/plan-format.md`` says, on a real plan of the bundled city.
"""

from __future__ import annotations

import copy
import json
import math
from typing import Any

import pytest

from uavhitch.cli import main
from uavhitch.verify import verify_plan

SMALL = ["--packages", "15", "--uavs", "3", "--depots", "2", "--interchanges", "30"]


@pytest.fixture(scope="module")
def plan(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("metrics") / "plan.json"
    assert main(["plan", *SMALL, "--routes", "20", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["metrics"]["rides"] > 0  # the checks below need rides
    return data


def _legs(plan: dict[str, Any], kind: str) -> list[dict[str, Any]]:
    return [
        leg for u in plan["uavs"] for s in u["subtasks"] for leg in s["legs"] if leg["kind"] == kind
    ]


def test_every_metric_agrees_with_an_independent_recomputation(plan: dict[str, Any]) -> None:
    m = plan["metrics"]
    rides = _legs(plan, "ride")
    assert m["rides"] == len(rides)
    assert math.isclose(m["total_ride_time"], sum(r["arrive"] - r["depart"] for r in rides))
    assert math.isclose(m["total_wait_time"], sum(r["depart"] - r["board"] for r in rides))
    flights = _legs(plan, "fly")
    assert math.isclose(m["total_flight_time"], sum(f["arrive"] - f["depart"] for f in flights))
    paid = [r for r in rides if "departures" not in plan["routes"][r["route"]]]
    pay = sum(plan["nodes"][r["from"]]["payment"] for r in paid)
    assert math.isclose(m["expected_payment"], pay)
    deliveries = [s for u in plan["uavs"] for s in u["subtasks"] if s["package"] is not None]
    reach = [
        next(
            leg for leg in s["legs"] if leg["to" if leg["kind"] != "hold" else "at"] == s["package"]
        )
        for s in deliveries
    ]
    mean = sum(leg["arrive"] - s["start"] for leg, s in zip(reach, deliveries, strict=True))
    assert math.isclose(m["mean_delivery_time"], mean / len(deliveries))
    assert verify_plan(plan) == []


@pytest.mark.parametrize(
    ("key", "delta", "needle"),
    [
        ("rides", 1, "rides = "),
        ("rides", -1, "ride legs"),
        ("expected_payment", 0.5, "of payment(from)"),
        ("expected_payment", -0.01, "expected_payment"),
        ("mean_delivery_time", 10.0, "first arrival at the package"),
        ("mean_subtask_time", -3.0, "mean over deliveries of (end − start)"),
        ("total_flight_time", 1.0, "sum over fly legs"),
        ("total_ride_time", 1.0, "sum over ride legs of (arrive − depart)"),
        ("total_wait_time", -1.0, "sum over ride legs of (depart − board)"),
        ("total_hold_time", 1.0, "sum over hold legs"),
    ],
)
def test_a_tampered_metric_is_a_violation(
    plan: dict[str, Any], key: str, delta: float, needle: str
) -> None:
    bad = copy.deepcopy(plan)
    bad["metrics"][key] += delta
    violations = verify_plan(bad)
    assert len(violations) == 1, violations
    assert needle in violations[0] and key in violations[0]


@pytest.mark.parametrize(
    ("value", "needle"),
    [(-1, "integer >= 0"), (1.5, "integer >= 0"), (True, "integer >= 0"), ("3", "integer")],
)
def test_rides_must_be_a_count(plan: dict[str, Any], value: Any, needle: str) -> None:
    bad = copy.deepcopy(plan)
    bad["metrics"]["rides"] = value
    assert any(needle in v for v in verify_plan(bad))


def test_an_unknown_metric_cannot_be_checked(plan: dict[str, Any]) -> None:
    bad = copy.deepcopy(plan)
    bad["metrics"]["speedup"] = 3.0
    (violation,) = verify_plan(bad)
    assert "'speedup' is not a metric of the plan format" in violation


def test_payment_without_its_data_cannot_be_checked(plan: dict[str, Any]) -> None:
    bad = copy.deepcopy(plan)
    for node in bad["nodes"].values():
        node.pop("payment", None)
    (violation,) = verify_plan(bad)
    assert "expected_payment cannot be checked" in violation
    assert "have no payment" in violation


def test_a_tampered_payment_per_hitch_changes_the_expected_payment(plan: dict[str, Any]) -> None:
    bad = copy.deepcopy(plan)
    first = _legs(bad, "ride")[0]["from"]
    bad["nodes"][first]["payment"] += 1.0
    (violation,) = verify_plan(bad)
    assert "expected_payment" in violation


def test_a_negative_payment_is_refused(plan: dict[str, Any]) -> None:
    bad = copy.deepcopy(plan)
    first = _legs(bad, "ride")[0]["from"]
    bad["nodes"][first]["payment"] = -1.0
    assert any("payment must be >= 0" in v for v in verify_plan(bad))


@pytest.mark.parametrize("key", ["replans", "moves", "payment", "planned_makespan"])
def test_execution_records_only_in_an_executed_run(plan: dict[str, Any], key: str) -> None:
    bad = copy.deepcopy(plan)
    bad["metrics"][key] = 1
    (violation,) = verify_plan(bad)
    assert f"'{key}' is not a metric of the plan format" in violation
    executed = copy.deepcopy(bad)
    executed["execution"] = {"policy": "open_loop", "seed": 0, "run": 0}
    assert verify_plan(executed) == []
    executed["metrics"][key] = -1
    (violation,) = verify_plan(executed)
    assert f"{key} must be" in violation
