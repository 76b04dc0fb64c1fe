"""``uavhitch pricing``: JSON output, plots and error paths."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from uavhitch.cli import main


def _strict_json(text: str) -> dict:
    def reject(name: str) -> None:
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=reject)


def test_json_has_the_documented_keys(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["pricing", "--json"]) == 0
    d = _strict_json(capsys.readouterr().out)
    assert d["params"] == {"alpha": 1.0, "b": 2.0, "rho": 0.9, "horizon": 100}
    assert set(d["closed_form"]) >= {"feasible", "cost", "prices", "response_times", "Q", "M"}
    assert set(d["steady_state"]) >= {"Q", "M", "response_time", "price"}
    assert set(d["constrained"]) >= {"cost", "prices", "response_times"}
    assert set(d["expected_wait_slots"]) >= {"finite_horizon", "infinite_horizon"}
    assert isinstance(d["expected_payment"], float)
    for key in ("prices", "response_times", "Q", "M"):
        assert len(d["closed_form"][key]) == 101
    assert d["closed_form"]["feasible"] is True
    assert d["closed_form"]["prices"][-1] == 0.0
    assert d["closed_form"]["Q"][-1] == 1.0 and d["closed_form"]["M"][-1] == 0.0
    assert d["steady_state"]["price"] == pytest.approx(2.0)
    assert 0 < d["expected_wait_slots"]["infinite_horizon"] < d["steady_state"]["response_time"]


def test_json_alpha_below_one_uses_null(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["pricing", "--alpha", "0.6", "--horizon", "12", "--json"]) == 0
    captured = capsys.readouterr()
    d = _strict_json(captured.out)
    assert d["steady_state"]["response_time"] is None
    assert d["closed_form"]["feasible"] is False
    assert max(d["constrained"]["prices"]) <= 2.0
    assert len(d["constrained"]["prices"]) == 13
    assert d["expected_wait_slots"]["infinite_horizon"] == pytest.approx(0.4 / 0.6)


def test_summary_and_plots(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "three.png"
    figs = tmp_path / "figs"
    assert main(["pricing", "--horizon", "30", "--plot", str(out), "--figures-dir", str(figs)]) == 0
    text = capsys.readouterr().out
    assert "E[N]" in text and "closed form" in text
    assert out.stat().st_size > 10_000
    for name in ("fig2_price.png", "fig3_response_time.png", "fig4_QM.png"):
        assert (figs / name).read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    ("args", "name"),
    [
        (["--rho", "1"], "--rho"),
        (["--rho", "0"], "--rho"),
        (["--rho", "nan"], "--rho"),
        (["--b", "0"], "--b"),
        (["--b", "-2"], "--b"),
        (["--b", "NaN"], "--b"),
        (["--alpha", "0"], "--alpha"),
        (["--alpha", "1.5"], "--alpha"),
        (["--alpha", "nan"], "--alpha"),
        (["--alpha", "abc"], "--alpha"),
        (["--horizon", "-1"], "--horizon"),
        (["--horizon", "3.5"], "--horizon"),
    ],
)
def test_bad_parameters_fail_with_one_line(
    args: list[str], name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["pricing", *args]) != 0
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert name in lines[0]
    assert "Traceback" not in captured.err
    assert captured.out == ""


def test_subprocess_error_has_no_traceback() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "uavhitch", "pricing", "--rho", "1.5", "--json"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and "--rho" in proc.stderr
