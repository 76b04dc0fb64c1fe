"""``uavhitch.feedback``: Layer 1 ↔ Layer 2 feedback (LNS on the realised plan)."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import uavhitch as uh
from uavhitch.cli import main
from uavhitch.errors import InvalidInputError
from uavhitch.feedback import FeedbackReport, improve_plan
from uavhitch.planning import (
    SearchSpace,
    SpaceRoute,
    passage_times,
    plan_tours,
    resolve_planner,
)
from uavhitch.verify import verify_plan

sys.path.insert(0, str(Path(__file__).parent / "planning"))
from _planning_synth import assert_never_worse, improved_twice

CABPS = resolve_planner("cabps")

#: The congested case: depot d0 at the origin; interchange i0 100 m east, i1 10 km east,
#: joined by a vehicle both ways in 200 s; W = 60 s at both; capacity 1. The packages
#: g0, g1 lie 500 m from i1 (far beyond the 4,500 m a leg may fly: a ride each way),
#: g2, g3 1,500 m from d0 (100 s each way).
W = 60.0


def congested_space() -> SearchSpace:
    return SearchSpace(
        depot_xy=np.array([[0.0, 0.0]]),
        package_xy=np.array([[10_000.0, 500.0], [10_000.0, -500.0], [0.0, 1500.0], [0.0, -1500.0]]),
        interchange_xy=np.array([[100.0, 0.0], [10_000.0, 0.0]]),
        wait=np.array([W, W]),
        routes=(
            SpaceRoute("out", (0, 1), np.array([0.0, 200.0])),
            SpaceRoute("back", (1, 0), np.array([0.0, 200.0])),
        ),
        uav_speed=15.0,
        flight_budget=600.0,
        budget_mode="per_leg",
        capacity=1,
        n_uavs=2,
    )


#: Layer 1's balanced tours as Algorithm 2 may order them: each UAV first flies its far
#: package, so both reach i0 at once and the second holds for W.
CONGESTED_TOURS = [[(0, 1, 0), (0, 3, 0)], [(0, 2, 0), (0, 4, 0)]]


def far_and_near(space: SearchSpace) -> tuple[float, float]:
    """Estimated durations of a far and a near subtask (no reservations)."""
    times = passage_times(space)
    far = float(times.dg[0, 0] + times.gd[0, 0])
    near = float(times.dg[0, 2] + times.gd[2, 0])
    return far, near


def test_feedback_removes_the_hold_and_reaches_the_lower_bound() -> None:
    """Two far subtasks at once queue at i0; re-ordering one tour removes the hold.

    Every realised subtask lasts at least its estimate, so (2 far + 2 near) / 2 UAVs is
    a lower bound on any plan's makespan; the feedback reaches it: optimal.
    """
    space = congested_space()
    times = passage_times(space)
    far, near = far_and_near(space)
    assert near >= W  # a near subtask first lets the other UAV leave i0 in time
    first = plan_tours(space, CONGESTED_TOURS, planner=CABPS)
    assert first.plan.metrics["total_hold_time"] == pytest.approx(W)
    assert first.plan.metrics["makespan"] == pytest.approx(far + near + W)

    best, report = improve_plan(space, CONGESTED_TOURS, first, times, planner=CABPS, rounds=10)

    assert verify_plan(best.plan) == []
    assert best.plan.delivered == 4
    assert best.plan.metrics["makespan"] == pytest.approx(far + near, abs=1e-6)
    assert best.plan.metrics["total_hold_time"] == 0
    assert report.makespan_before == pytest.approx(far + near + W)
    assert report.makespan_after == pytest.approx(far + near, abs=1e-6)
    assert report.hold_before == pytest.approx(W) and report.hold_after == 0
    assert report.accepted >= 1 and report.moved_packages >= 1
    assert report.stopped == "converged" and report.rounds == report.accepted + 1


def test_budgets_are_honoured() -> None:
    space = congested_space()
    times = passage_times(space)
    first = plan_tours(space, CONGESTED_TOURS, planner=CABPS)
    same, report = improve_plan(space, CONGESTED_TOURS, first, times, planner=CABPS, rounds=0)
    assert same is first and report.rounds == 0 and report.accepted == 0
    assert report.stopped == "rounds"
    one, report = improve_plan(space, CONGESTED_TOURS, first, times, planner=CABPS, rounds=1)
    assert report.rounds == 1 and report.stopped == "rounds"
    assert one.plan.metrics["makespan"] <= first.plan.metrics["makespan"]
    # a wall-clock budget spent before the first round: the first plan, untouched
    same, report = improve_plan(
        space, CONGESTED_TOURS, first, times, planner=CABPS, rounds=10, seconds=1e-12
    )
    assert same is first and report.rounds == 0 and report.stopped == "seconds"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"rounds": -1}, "rounds"),
        ({"rounds": True}, "rounds"),
        ({"rounds": 1.5}, "rounds"),
        ({"seconds": 0.0}, "seconds"),
        ({"seconds": math.nan}, "seconds"),
        ({"seconds": math.inf}, "seconds"),
    ],
)
def test_bad_budgets_are_input_errors(kwargs: dict, match: str) -> None:
    space = congested_space()
    first = plan_tours(space, CONGESTED_TOURS, planner=CABPS)
    with pytest.raises(InvalidInputError, match=match):
        improve_plan(space, CONGESTED_TOURS, first, passage_times(space), planner=CABPS, **kwargs)


def test_tours_must_match_the_result() -> None:
    space = congested_space()
    first = plan_tours(space, CONGESTED_TOURS, planner=CABPS)
    with pytest.raises(InvalidInputError, match="tours"):
        improve_plan(space, CONGESTED_TOURS[:1], first, passage_times(space), planner=CABPS)


@settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    seed=st.integers(0, 10_000),
    n_packages=st.integers(3, 9),
    n_uavs=st.integers(1, 4),
    capacity=st.sampled_from([1, 1, 2]),
    mode=st.sampled_from(["per_leg", "round_trip"]),
    planner=st.sampled_from(["cabps", "cabps", "single_hop", "direct"]),
)
def test_never_worse_always_valid_and_deterministic(
    seed: int, n_packages: int, n_uavs: int, capacity: int, mode: str, planner: str
) -> None:
    """On random congested instances: the plan never ends later, never delivers fewer
    packages (nor other ones lost), always verifies, and is the same twice."""
    space, first, best, report, again = improved_twice(
        seed,
        n_packages=n_packages,
        n_uavs=n_uavs,
        capacity=capacity,
        mode=mode,
        planner=planner,
        rounds=6,
    )
    assert_never_worse(space, first, best, again)
    m0, m1 = first.plan.metrics["makespan"], best.plan.metrics["makespan"]
    assert report.makespan_before == m0 and report.makespan_after == m1
    assert 0 <= report.rounds <= 6 and report.accepted <= report.rounds
    if report.accepted == 0 and (report.rides is None or report.rides.status != "applied"):
        assert best is first


@pytest.fixture(scope="module")
def scenario():
    net = uh.build_network("coquimbo", n_interchanges=20, n_routes=10, seed=1)
    return uh.make_scenario(
        net,
        n_depots=2,
        n_packages=14,
        n_uavs=3,
        uav=uh.UavParams(speed=15.0, flight_budget=600.0),
        seed=2,
    )


def test_solve_runs_the_feedback_only_when_asked(scenario) -> None:
    plain = uh.solve(scenario)
    assert plain.feedback is None and plain.to_dict()["feedback"] is None
    assert plain.seconds.feedback == 0.0
    fed = uh.solve(scenario, improve_rounds=5)
    assert isinstance(fed.feedback, FeedbackReport)
    assert verify_plan(fed.plan) == []
    assert fed.plan.metrics["makespan"] <= plain.plan.metrics["makespan"] + 1e-9
    assert fed.feedback.makespan_before == pytest.approx(plain.plan.metrics["makespan"])
    d = fed.to_dict()["feedback"]
    assert d["rounds"] == fed.feedback.rounds and d["stopped"] in {"rounds", "converged"}
    assert "feedback    makespan" in fed.summary()
    # deterministic for a number of rounds: the same plan, byte for byte
    assert uh.solve(scenario, improve_rounds=5).plan.to_json() == fed.plan.to_json()
    with pytest.raises(InvalidInputError, match="rounds"):
        uh.solve(scenario, improve_rounds=-2)


def test_cli_reports_the_feedback(tmp_path: Path, capsys) -> None:
    out = tmp_path / "plan.json"
    args = ["plan", "--packages", "20", "--uavs", "3", "--out", str(out), "--json"]
    assert main([*args, "--improve-rounds", "2"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["violations"] == []
    fb = report["feedback"]
    assert 0 < fb["rounds"] <= 2 and fb["makespan_after_s"] <= fb["makespan_before_s"]
    assert report["makespan_s"] == pytest.approx(fb["makespan_after_s"])
    assert "feedback" in report["compute_s"]


@pytest.mark.parametrize(
    "flag", [["--improve-rounds", "-1"], ["--improve-seconds", "0"], ["--improve-seconds", "nan"]]
)
def test_cli_refuses_bad_budgets(flag: list[str], capsys) -> None:
    assert main(["plan", *flag]) == 2
    err = capsys.readouterr().err
    assert flag[0] in err and "Traceback" not in err
