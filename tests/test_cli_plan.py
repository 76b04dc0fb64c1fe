"""``uavhitch plan`` end to end on the bundled city."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from uavhitch.cli import main
from uavhitch.verify import verify_plan

SMALL = [
    "--packages",
    "15",
    "--uavs",
    "3",
    "--depots",
    "2",
    "--interchanges",
    "30",
    "--routes",
    "20",
]


def run_json(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, dict]:
    code = main(["plan", *args, "--json"])
    out = capsys.readouterr().out
    return code, json.loads(out)


def test_plan_writes_a_valid_plan_and_reports_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "plan.json"
    code, summary = run_json([*SMALL, "--out", str(out)], capsys)
    assert code == 0
    assert summary["violations"] == []
    assert summary["delivered"] + summary["failed"] == 15
    assert summary["delivered"] > 0
    assert verify_plan(out) == []
    plan = json.loads(out.read_text())
    assert plan["metrics"]["delivered"] == summary["delivered"]
    assert summary["makespan_s"] == plan["metrics"]["makespan"]


def test_same_seed_gives_the_same_bytes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["plan", *SMALL, "--seed", "3", "--out", str(a)]) == 0
    assert main(["plan", *SMALL, "--seed", "3", "--out", str(b)]) == 0
    capsys.readouterr()
    assert a.read_bytes() == b.read_bytes()


def test_multi_hop_serves_more_than_flying_only(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # one UAV: no congestion, so the multi-hop planner's search space contains the
    # direct flights and must serve every package that direct serves
    args = [*SMALL, "--uavs", "1", "--flight-budget", "500"]
    _, direct = run_json([*args, "--planner", "direct", "--out", str(tmp_path / "d.json")], capsys)
    _, cabps = run_json([*args, "--planner", "cabps", "--out", str(tmp_path / "c.json")], capsys)
    assert cabps["delivered"] >= direct["delivered"]
    assert cabps["delivered"] > direct["delivered"]  # 500 s of flight cannot reach the city
    assert cabps["rides"] > 0 and direct["rides"] == 0


def test_budget_too_small_records_every_failure(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, s = run_json([*SMALL, "--flight-budget", "1", "--out", str(tmp_path / "p.json")], capsys)
    assert code == 0
    assert s["delivered"] == 0 and s["failed"] == 15
    assert sum(s["failure_reasons"].values()) == 15


def test_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "plan.png"
    assert main(["plan", *SMALL, "--out", str(tmp_path / "p.json"), "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--planner", "teleport"], "unknown planner 'teleport'"),
        (["--capacity", "0"], "--capacity"),
        (["--speed", "-3"], "--speed"),
        (["--flight-budget", "nan"], "--flight-budget"),
        (["--scenario", "/nonexistent/s.toml"], "no such file"),
    ],
)
def test_bad_input_is_one_line_without_traceback(
    args: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["plan", *args, "--out", str(tmp_path / "p.json")])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err
    assert "Traceback" not in err


def test_simulate_reports_realised_beside_planned(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, s = run_json([*SMALL, "--simulate", "20", "--out", str(tmp_path / "p.json")], capsys)
    assert code == 0
    sim = s["simulation"]
    assert sim["runs"] == 20
    assert sim["makespan"]["planned"] == s["makespan_s"]
    lo, hi = sim["makespan"]["ci95"]
    assert lo <= sim["makespan"]["mean"] <= hi


def test_planner_aware_estimate_gives_direct_only_what_it_can_fly(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = [*SMALL, "--planner", "direct", "--flight-budget", "600"]
    _, paper = run_json([*args, "--out", str(tmp_path / "a.json")], capsys)
    _, own = run_json([*args, "--estimate", "planner", "--out", str(tmp_path / "b.json")], capsys)
    # with flight-only passage times Layer 1 allocates only what direct flight reaches,
    # so every failure is a Layer 1 exclusion and none is a path the planner could not find
    assert own["failed"] > 0
    assert not any(r.startswith("no path") for r in own["failure_reasons"])
    assert own["delivered"] >= paper["delivered"]
    assert verify_plan(tmp_path / "b.json") == []


def test_unknown_estimate_is_an_input_error() -> None:
    from uavhitch.errors import InvalidInputError
    from uavhitch.scenario import build_network, make_scenario
    from uavhitch.solver import solve

    net = build_network("coquimbo", n_interchanges=10, n_routes=5, seed=0)
    scenario = make_scenario(net, n_depots=1, n_packages=2, n_uavs=1, seed=0)
    with pytest.raises(InvalidInputError, match="unknown estimate 'exact'"):
        solve(scenario, estimate="exact")


def test_round_trip_layer1_uses_half_battery_legs_where_they_fit() -> None:
    import numpy as np

    from uavhitch.planning import SearchSpace, estimate_passage_times
    from uavhitch.scenario import UavParams, build_network, make_scenario
    from uavhitch.solver import solve

    net = build_network("coquimbo", n_interchanges=30, n_routes=20, seed=0)
    uav = UavParams(flight_budget=600.0, budget_mode="round_trip")
    scenario = make_scenario(net, n_depots=2, n_packages=15, n_uavs=3, uav=uav, seed=4)
    result = solve(scenario)
    assert verify_plan(result.plan) == []
    space = SearchSpace.from_scenario(scenario)
    half = estimate_passage_times(space, leg_budget=300.0)
    whole = estimate_passage_times(space)
    times = result.times.dense()
    assert np.array_equal(times, np.where(np.isfinite(half), half, whole))
    assert (times >= whole).all()  # never more optimistic than the whole-battery bound


def test_round_trip_allocation_bound_is_not_called_a_bound_on_plans() -> None:
    from uavhitch.scenario import UavParams, build_network, make_scenario
    from uavhitch.solver import solve

    net = build_network("coquimbo", n_interchanges=30, n_routes=20, seed=0)
    uav = UavParams(flight_budget=600.0, budget_mode="round_trip")
    scenario = make_scenario(net, n_depots=2, n_packages=15, n_uavs=3, uav=uav, seed=5)
    result = solve(scenario)
    assert verify_plan(result.plan) == []
    makespan = result.plan.metrics["makespan"]
    # Layer 1's bound on its half-battery estimates lies above a verified plan here ...
    assert result.allocation_lower_bound > makespan
    assert not result.allocation_bound_is_plan_bound
    assert result.to_dict()["allocation_bound_is_plan_bound"] is False
    assert "on those times only: no bound on plans" in result.summary()
    # ... while the whole-battery congestion bound does bound it
    assert result.congestion_bound().bound_s <= makespan
    per_leg = solve(make_scenario(net, n_depots=2, n_packages=15, n_uavs=3, seed=5))
    assert per_leg.allocation_bound_is_plan_bound
    assert per_leg.allocation_lower_bound <= per_leg.plan.metrics["makespan"] + 1e-6
    assert "no bound on plans" not in per_leg.summary()


def test_progress_bar_only_on_a_terminal_and_peak_memory_in_json(tmp_path, capsys) -> None:
    import io

    from uavhitch.cli import main
    from uavhitch.cli._progress import ProgressBar

    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty, pipe = Tty(), io.StringIO()
    for stream in (tty, pipe):
        bar = ProgressBar(stream)
        bar("planning", 5, 10)
        bar("planning", 10, 10)
        bar.close()
    assert "planning" in tty.getvalue() and "100% 10/10" in tty.getvalue()
    assert tty.getvalue().endswith("\n")
    assert pipe.getvalue() == ""  # not a terminal: nothing drawn
    argv = ["plan", "--packages", "20", "--uavs", "3", "--progress", "--json"]
    assert main([*argv, "--out", str(tmp_path / "p.json")]) == 0
    out = capsys.readouterr()
    assert out.err == ""  # stderr is not a terminal under pytest
    summary = json.loads(out.out)
    assert summary["peak_rss_mb"] > 10


def test_solve_reports_progress_of_both_long_stages() -> None:
    from uavhitch.scenario import build_network, make_scenario
    from uavhitch.solver import solve

    net = build_network("coquimbo", n_interchanges=10, n_routes=5, seed=0)
    scenario = make_scenario(net, n_depots=2, n_packages=12, n_uavs=3, seed=0)
    calls: list[tuple[str, int, int]] = []
    solution = solve(scenario, progress=lambda *a: calls.append(a))
    est = [c for c in calls if c[0] == "estimate"]
    pla = [c for c in calls if c[0] == "planning"]
    assert est == [("estimate", 1, 2), ("estimate", 2, 2)]
    assert pla and pla[-1][1] == pla[-1][2] == sum(len(t) for t in solution.allocation.tours)
    assert [c[1] for c in pla] == sorted(c[1] for c in pla)
