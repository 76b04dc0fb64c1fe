"""The plan model: JSON round trip, determinism and structural errors."""

from __future__ import annotations

import json

import pytest

from uavhitch.errors import InvalidInputError
from uavhitch.plan import (
    Failure,
    FlyLeg,
    HoldLeg,
    Plan,
    PlanNode,
    PlanParams,
    PlanRoute,
    RideLeg,
    Subtask,
    UavSchedule,
)


def example_plan() -> Plan:
    nodes = {
        "d0": PlanNode("depot", 0.0, 0.0),
        "g7": PlanNode("package", 3000.0, 400.0),
        "i3": PlanNode("interchange", 300.0, 400.0, wait=15.0),
        "i9": PlanNode("interchange", 2700.0, 400.0, wait=20.0),
    }
    legs = (
        FlyLeg("d0", "i3", 0.0, 500.0 / 15.0),
        HoldLeg("i3", 500.0 / 15.0, 40.0),
        RideLeg("r1", "i3", "i9", 40.0, 55.0, 255.0),
        FlyLeg("i9", "g7", 255.0, 275.0),
        FlyLeg("g7", "d0", 275.0, 275.0 + (3000.0**2 + 400.0**2) ** 0.5 / 15.0),
    )
    sub = Subtask("d0", "g7", "d0", 0.0, legs[-1].arrive, legs)
    return Plan.build(
        planner="cabps",
        params=PlanParams(15.0, 1200.0, "round_trip", 1),
        nodes=nodes,
        routes={"r1": PlanRoute(("i3", "i9"), (0.0, 200.0))},
        uavs=[UavSchedule("u0", (sub,)), UavSchedule("u1", ())],
        failed=[Failure("g9", "u1", "no path within the flight budget")],
    )


def test_round_trip_is_exact_and_deterministic() -> None:
    plan = example_plan()
    text = plan.to_json()
    again = Plan.from_json(text)
    assert again == plan
    assert again.to_json() == text


def test_metrics_are_computed_from_content() -> None:
    plan = example_plan()
    assert plan.metrics["delivered"] == 1
    assert plan.metrics["failed"] == 1
    assert plan.metrics["makespan"] == pytest.approx(275.0 + 3026.549190084311 / 15.0)


def test_extra_metric_cannot_overwrite_required() -> None:
    p = example_plan()
    with pytest.raises(InvalidInputError, match="makespan"):
        Plan.build(
            planner="x",
            params=p.params,
            nodes=p.nodes,
            routes=p.routes,
            uavs=p.uavs,
            failed=p.failed,
            extra_metrics={"makespan": 0.0},
        )


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d.pop("nodes"), r"plan\.nodes is missing"),
        (lambda d: d.update(format="other"), "format"),
        (lambda d: d.update(version=2), "version"),
        (lambda d: d["params"].update(budget_mode="both"), "budget_mode"),
        (lambda d: d["nodes"]["d0"].update(x="east"), r"plan\.nodes\.d0\.x"),
        (lambda d: d["uavs"][0]["subtasks"][0]["legs"][0].update(kind="swim"), "kind"),
        (lambda d: d["metrics"].pop("makespan"), "makespan"),
        (lambda d: d["params"].update(capacity=True), "capacity"),
    ],
)
def test_structural_errors_name_the_field(mutate, message) -> None:  # type: ignore[no-untyped-def]
    data = json.loads(example_plan().to_json())
    mutate(data)
    with pytest.raises(InvalidInputError, match=message):
        Plan.from_dict(data)


def test_malformed_json_is_a_clear_error() -> None:
    with pytest.raises(InvalidInputError, match="not valid JSON"):
        Plan.from_json("{not json")


def test_plan_json_satisfies_the_packaged_schema() -> None:
    jsonschema = pytest.importorskip("jsonschema")
    from importlib.resources import files

    schema = json.loads(files("uavhitch").joinpath("data/plan.schema.json").read_text())
    jsonschema.validate(json.loads(example_plan().to_json()), schema)


def test_packaged_schema_matches_the_design_contract() -> None:
    from importlib.resources import files
    from pathlib import Path

    shared = Path(__file__).resolve().parents[2] / "shared" / "plan.schema.json"
    if not shared.exists():
        pytest.skip("../shared is absent")
    packaged = json.loads(files("uavhitch").joinpath("data/plan.schema.json").read_text())
    # the project's copy may only add optional fields (e.g. an executed run's
    # "execution" and a ride's "slots"); everything of the contract stays as it is
    assert _extends(packaged, json.loads(shared.read_text()), "schema") == []


def _extends(ours: object, theirs: object, where: str) -> list[str]:
    """Where ``ours`` differs from ``theirs`` other than by added optional properties."""
    if isinstance(theirs, dict):
        if not isinstance(ours, dict):
            return [where]
        out = []
        for key, value in theirs.items():
            if key not in ours:
                out.append(f"{where}.{key} missing")
            else:
                out += _extends(ours[key], value, f"{where}.{key}")
        extra = set(ours) - set(theirs)
        if extra and not where.endswith(".properties"):
            out.append(f"{where}: added {sorted(extra)}")
        return out
    if isinstance(theirs, list):
        if not isinstance(ours, list) or len(ours) != len(theirs):
            return [where]
        return [
            d
            for k, (a, b) in enumerate(zip(ours, theirs, strict=True))
            for d in _extends(a, b, f"{where}[{k}]")
        ]
    return [] if ours == theirs else [where]
