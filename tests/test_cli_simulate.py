"""``uavhitch simulate`` and ``uavhitch plan --simulate --policy``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from uavhitch.cli import main
from uavhitch.verify import verify_plan

SMALL = [
    "--packages",
    "12",
    "--uavs",
    "3",
    "--depots",
    "2",
    "--interchanges",
    "30",
    "--routes",
    "20",
]


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sim") / "plan.json"
    assert main(["plan", *SMALL, "--out", str(out), "--json"]) == 0
    return out


def test_simulate_compares_policies_and_writes_a_verified_executed_run(
    plan_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    capsys.readouterr()
    executed = tmp_path / "executed.json"
    args = ["simulate", str(plan_file), "--runs", "6", "--json", "--executed-out", str(executed)]
    code = main([*args, "--policy", "open_loop", "--policy", "ordered", "--policy", "replan"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["simulation"]["policy"] == "open_loop"
    assert set(out["simulations"]) == {"open_loop", "ordered", "replan"}
    for sim in out["simulations"].values():
        assert sim["invalid_runs"] == 0
        assert sim["makespan"]["planned"] == pytest.approx(out["simulation"]["makespan"]["planned"])
    assert set(out["paired"]) == {"ordered", "replan"}
    data = json.loads(executed.read_text())
    assert data["execution"]["policy"] == "open_loop"
    assert verify_plan(data) == []
    assert main(["verify", str(executed)]) == 0


def test_plan_simulate_with_a_policy(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "p.json"
    args = ["plan", *SMALL, "--out", str(out), "--simulate", "4", "--policy", "replan"]
    assert main([*args, "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    sim = s["simulation"]
    assert sim["policy"] == "replan" and sim["runs"] == 4 and sim["invalid_runs"] == 0
    assert {"mean", "ci95", "planned"} <= set(sim["makespan"])
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "policy replan" in text


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--policy", "fastest"], "--policy 'fastest' is not a policy"),
        (["--runs", "0"], "--runs must be >= 1, got 0"),
        (["--replan-interval", "-5", "--policy", "replan"], "interval"),
    ],
)
def test_bad_options_exit_2_with_one_line(
    plan_file: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    capsys.readouterr()
    assert main(["simulate", str(plan_file), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_an_executed_run_is_not_simulated_again(
    plan_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    executed = tmp_path / "e.json"
    assert main(["simulate", str(plan_file), "--runs", "1", "--executed-out", str(executed)]) == 0
    capsys.readouterr()
    assert main(["simulate", str(executed), "--runs", "1"]) == 2
    assert "is an executed run" in capsys.readouterr().err
