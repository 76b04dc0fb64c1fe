"""``uavhitch.queues.interchange_load``: where a plan queues, read from the plan alone."""

from __future__ import annotations

import json

import pytest

import uavhitch as uh
from uavhitch.cli import main
from uavhitch.errors import InvalidInputError
from uavhitch.plan import (
    FlyLeg,
    HoldLeg,
    Plan,
    PlanNode,
    PlanParams,
    PlanRoute,
    RideLeg,
    Subtask,
    UavSchedule,
    read_plan,
    write_plan,
)
from uavhitch.queues import interchange_load
from uavhitch.verify import verify_plan


@pytest.fixture(scope="module", params=[1, 2])
def congested(request: pytest.FixtureRequest) -> uh.Solution:
    """A plan that queues: far packages, few interchanges, capacity 1 or 2."""
    net = uh.build_network("coquimbo", n_interchanges=6, n_routes=4, seed=3)
    scen = uh.make_scenario(
        net,
        n_depots=1,
        n_packages=30,
        n_uavs=10,
        uav=uh.UavParams(speed=15.0, flight_budget=400.0),
        capacity=request.param,
        seed=1,
    )
    return uh.solve(scen)


def test_the_loads_add_up_to_the_plans_own_metrics(congested: uh.Solution) -> None:
    plan = congested.plan
    assert verify_plan(plan) == []
    loads = interchange_load(plan)
    rides = [leg for u in plan.uavs for s in u.subtasks for leg in s.legs if leg.kind == "ride"]
    assert rides, "the scenario must ride"
    assert sum(q.boardings for q in loads) == len(rides) == plan.metrics["rides"]
    assert sum(q.occupied_s for q in loads) == pytest.approx(plan.metrics["total_wait_time"])
    # every hold comes before a boarding or is left over at the end of a subtask
    assert 0.0 <= sum(q.held_s for q in loads) <= plan.metrics["total_hold_time"] + 1e-9
    for q in loads:
        own = [leg for leg in rides if leg.from_ == q.interchange]
        assert q.boardings == len(own)
        assert q.first_board_s == min(leg.board for leg in own)
        assert q.last_depart_s == max(leg.depart for leg in own)
        assert q.capacity == plan.params.capacity
        # a plan that verifies never holds more than C̄ at once: saturation <= 1
        assert 0.0 <= q.saturation <= 1.0 + 1e-9
    assert [q.occupied_s for q in loads] == sorted((q.occupied_s for q in loads), reverse=True)


def test_the_same_from_the_plan_file(congested: uh.Solution, tmp_path) -> None:
    path = tmp_path / "plan.json"
    write_plan(congested.plan, path)
    assert interchange_load(read_plan(path)) == interchange_load(congested.plan)


def test_solution_reports_the_busiest(congested: uh.Solution) -> None:
    d = congested.to_dict()
    busiest = d["busiest_interchanges"]
    assert busiest == [q.to_dict() for q in interchange_load(congested.plan)[:5]]
    assert 0 < len(busiest) <= 5
    assert json.loads(json.dumps(busiest)) == busiest
    top = busiest[0]
    assert f"queues      {top['interchange']} {top['saturation']:.0%} busy" in congested.summary()


def _plan(uavs: list[UavSchedule], capacity: int = 1) -> Plan:
    nodes = {
        "d": PlanNode("depot", 0.0, 0.0),
        "i": PlanNode("interchange", 10.0, 0.0, wait=10.0),
        "j": PlanNode("interchange", 90.0, 0.0, wait=10.0),
        "g": PlanNode("package", 100.0, 0.0),
        "h": PlanNode("package", 100.0, 0.0),
    }
    return Plan.build(
        planner="hand",
        params=PlanParams(10.0, 100.0, "per_leg", capacity),
        nodes=nodes,
        routes={"r": PlanRoute(("i", "j"), (0.0, 8.0)), "s": PlanRoute(("j", "i"), (0.0, 8.0))},
        uavs=uavs,
        failed=[],
    )


def _trip(hold_out: float, hold_back: float, t0: float = 0.0, pkg: str = "g") -> Subtask:
    """d -> i (hold) ride to j -> pkg, pkg -> j (hold) ride to i -> d; flights 1 s."""
    t = t0
    legs: list = [FlyLeg("d", "i", t, t + 1.0)]
    t += 1.0
    if hold_out:
        legs.append(HoldLeg("i", t, t + hold_out))
        t += hold_out
    legs += [RideLeg("r", "i", "j", t, t + 10.0, t + 18.0), FlyLeg("j", pkg, t + 18.0, t + 19.0)]
    t += 19.0
    legs.append(FlyLeg(pkg, "j", t, t + 1.0))
    t += 1.0
    if hold_back:
        legs.append(HoldLeg("j", t, t + hold_back))
        t += hold_back
    legs += [RideLeg("s", "j", "i", t, t + 10.0, t + 18.0), FlyLeg("i", "d", t + 18.0, t + 19.0)]
    return Subtask("d", pkg, "d", t0, t + 19.0, tuple(legs))


def test_known_queues_on_a_hand_built_plan() -> None:
    # u0 boards i at 1; u1 holds 10 s and boards at 11: i busy [1, 21), saturated;
    # back at j: u0 boards at 21, u1 at 31 (it arrives then): j busy [21, 41)
    plan = _plan(
        [UavSchedule("u0", (_trip(0.0, 0.0),)), UavSchedule("u1", (_trip(10.0, 0.0, pkg="h"),))]
    )
    assert verify_plan(plan) == []
    i, j = sorted(interchange_load(plan), key=lambda q: q.interchange)
    assert (i.boardings, i.occupied_s, i.first_board_s, i.last_depart_s) == (2, 20.0, 1.0, 21.0)
    assert (i.span_s, i.saturation, i.held_s) == (20.0, 1.0, 10.0)
    assert (j.boardings, j.occupied_s, j.first_board_s, j.last_depart_s) == (2, 20.0, 21.0, 41.0)
    assert (j.saturation, j.held_s) == (1.0, 0.0)
    # u1 starts at 40: i is idle in [11, 41); a hold before the back ride counts at j
    plan = _plan(
        [UavSchedule("u0", (_trip(0.0, 0.0),)), UavSchedule("u1", (_trip(0.0, 5.0, 40.0, "h"),))]
    )
    i, j = sorted(interchange_load(plan), key=lambda q: q.interchange)
    assert i.span_s == 50.0 and i.saturation == pytest.approx(20.0 / 50.0)
    assert (j.held_s, i.held_s) == (5.0, 0.0)
    # capacity 2: two at once fill it, one alone uses half of it
    plan = _plan(
        [UavSchedule(f"u{k}", (_trip(0.0, 0.0, pkg=p),)) for k, p in enumerate("gh")], capacity=2
    )
    assert verify_plan(plan) == []
    assert [q.saturation for q in interchange_load(plan)] == [1.0, 1.0]
    plan = _plan([UavSchedule("u0", (_trip(0.0, 0.0),))], capacity=2)
    assert [q.saturation for q in interchange_load(plan)] == [0.5, 0.5]


def test_a_plan_without_rides_has_no_queues() -> None:
    legs = (FlyLeg("d", "g", 0.0, 10.0), FlyLeg("g", "d", 10.0, 20.0))
    plan = _plan([UavSchedule("u0", (Subtask("d", "g", "d", 0.0, 20.0, legs),))])
    assert interchange_load(plan) == []


def test_not_a_plan_is_an_input_error(tmp_path) -> None:
    with pytest.raises(InvalidInputError, match="plan must be a Plan, got dict"):
        interchange_load({"uavs": []})  # type: ignore[arg-type]
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(InvalidInputError):
        interchange_load(read_plan(bad))


def test_plan_json_lists_the_busiest(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "p.json"
    args = ["plan", "--uavs", "10", "--depots", "5", "--packages", "100", "--out", str(out)]
    assert main([*args, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["busiest_interchanges"] == [
        q.to_dict() for q in interchange_load(read_plan(out))[:5]
    ]


def test_verify_lists_the_busiest_of_a_plan_file(
    congested: uh.Solution, tmp_path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "plan.json"
    write_plan(congested.plan, path)
    loads = interchange_load(congested.plan)
    assert main(["verify", str(path), "--queues", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("valid: ") and lines[1] == "queues: the 2 busiest interchanges"
    assert [line.split()[0] for line in lines[2:]] == [q.interchange for q in loads[:2]]
    assert f"{loads[0].saturation:.1%} busy" in lines[2]
    assert main(["verify", str(path), "--queues", "100", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["valid"] and out["busiest_interchanges"] == [q.to_dict() for q in loads]
    assert main(["verify", str(path), "--json"]) == 0  # not asked: not there
    assert "busiest_interchanges" not in json.loads(capsys.readouterr().out)
    with pytest.raises(SystemExit) as exc:
        main(["verify", str(path), "--queues", "-1"])
    assert exc.value.code == 2
    assert "expected an integer >= 0, got -1" in capsys.readouterr().err


def test_verify_lists_no_queues_of_an_invalid_plan(
    tmp_path, capsys: pytest.CaptureFixture[str]
) -> None:
    # u1 boards i while u0 still occupies it (capacity 1): invalid
    plan = _plan(
        [UavSchedule("u0", (_trip(0.0, 0.0),)), UavSchedule("u1", (_trip(0.0, 0.0, 5.0, "h"),))]
    )
    path = tmp_path / "bad.json"
    write_plan(plan, path)
    assert main(["verify", str(path), "--queues", "3"]) == 1
    out = capsys.readouterr().out
    assert out.startswith("invalid: ") and "capacity" in out and "busiest" not in out
