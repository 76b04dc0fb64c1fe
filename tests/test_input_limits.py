"""Inputs beyond what the tools can hold get one clear line, never a traceback or an OOM.

Found by an adversarial review: each case below once printed a traceback, was killed
for memory, or gave a wrong result.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from uavhitch import pricing
from uavhitch.cli import main


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["plan", "--packages", "2000000"], "GiB on the plan path"),
        (["plan", "--uavs", "1000000000000"], "--uavs must be <= 100,000"),
        (["plan", "--plot", "plan.txt"], "unsupported figure format '.txt'"),
        (["network", "--plot", "."], "is a directory"),
        (["pricing", "--plot", "fig.txt"], "unsupported figure format"),
        (["pricing", "--horizon", "100000000"], "horizon must be <= 1,000,000"),
        (["pricing", "--b", "1e300"], "b must be <="),
    ],
)
def test_too_large_or_wrong_is_one_line(
    argv: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    extra = ["--out", str(tmp_path / "p.json")] if argv[0] == "plan" else []
    assert main([*argv, *extra]) == 2
    err = capsys.readouterr().err
    assert needle in err
    assert "Traceback" not in err


def test_non_utf8_scenario_and_config(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    binary = tmp_path / "bin.toml"
    binary.write_bytes(bytes(range(256)) * 2)
    assert main(["plan", "--scenario", str(binary), "--out", str(tmp_path / "p.json")]) == 2
    assert "not a UTF-8 text file" in capsys.readouterr().err
    assert main(["reproduce", "pricing", "--config", str(binary), "--out", str(tmp_path)]) == 2
    assert "not a UTF-8 text file" in capsys.readouterr().err


def test_slot_seconds_beyond_an_hour_is_refused() -> None:
    with pytest.raises(ValueError, match="slot_seconds must be <= 3600"):
        pricing.PricingParams(slot_seconds=1e12)


@pytest.mark.parametrize("alpha", [1e-12, 1e-9])
def test_expected_payment_never_exceeds_the_cost_bound(alpha: float) -> None:
    for horizon in (None, 100):
        assert pricing.expected_payment(alpha, b=2.0, rho=0.9, horizon=horizon) <= 2.0


def test_reproduce_fails_when_every_run_fails(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from importlib.resources import files

    text = files("uavhitch.experiments").joinpath("configs", "pricing.toml").read_text()
    assert "mc_uavs" in text
    lines = [
        "mc_uavs = -5" if line.strip().startswith("mc_uavs") else line for line in text.splitlines()
    ]
    config = tmp_path / "bad.toml"
    config.write_text("\n".join(lines) + "\n")
    args = ["reproduce", "pricing", "--config", str(config), "--runs", "1", "--workers", "1"]
    code = main([*args, "--out", str(tmp_path / "out"), "--no-progress"])
    assert code == 1
    assert "every run of pricing failed" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["plan", "network"])
def test_a_directory_given_as_graph_file(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    extra = ["--out", str(tmp_path / "p.json")] if command == "plan" else []
    assert main([command, "--graphml", str(tmp_path), *extra]) == 2
    assert "is a directory, not a file" in capsys.readouterr().err
