"""``uavhitch verify``: exit codes and messages."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from uavhitch.cli import main

DATA = Path(__file__).resolve().parent / "data" / "plans"


def test_valid_plan_exits_0(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["verify", str(DATA / "format-example.json")]) == 0
    out = capsys.readouterr().out
    assert out == "valid: 1 delivered, 1 failed, makespan 811.0 s\n"


def test_valid_plan_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["verify", str(DATA / "capacity-two.json"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"valid": True, "violations": []}


def test_invalid_plan_lists_violations_and_exits_1(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["verify", str(DATA / "broken-flight.json")]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"invalid: 2 violations in {DATA / 'broken-flight.json'}"
    assert lines[1] == (
        "  - uavs[0] (u0) subtask 0 leg 3 (fly i12→g7): arrive − depart = 94.5 s but "
        "distance/speed = 93.0 s"
    )
    assert len(lines) == 3


def test_invalid_plan_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["verify", "--json", str(DATA / "broken-capacity.json")]) == 1
    assert json.loads(capsys.readouterr().out) == {
        "valid": False,
        "violations": [
            "capacity: interchange i0 is occupied by 2 UAVs (u0, u1) at t = 30.0 s, more than "
            "capacity 1"
        ],
    }


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("not-json.json", "is not valid JSON"),
        ("not-a-plan.json", "is not a uavhitch plan: it has no 'format' field"),
        ("no-such-file.json", "cannot read plan file"),
    ],
)
def test_not_a_plan_is_one_line_exit_2(
    name: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["verify", str(DATA / name)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    err = captured.err.splitlines()
    assert len(err) == 1
    assert err[0].startswith("uavhitch verify: error: ")
    assert message in err[0]


def test_directory_is_not_a_plan(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["verify", str(tmp_path)]) == 2
    assert "cannot read plan file" in capsys.readouterr().err


def test_binary_file_is_not_a_plan(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "plan.json"
    path.write_bytes(b"\xff\xfe\x00\x01garbage")
    assert main(["verify", str(path)]) == 2
    assert "not UTF-8 text" in capsys.readouterr().err


def test_console_script_has_no_traceback() -> None:
    """The real process: exit status and a one-line message, never a traceback."""
    result = subprocess.run(
        [sys.executable, "-m", "uavhitch", "verify", str(DATA / "not-json.json")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert len(result.stderr.splitlines()) == 1
    result = subprocess.run(
        [sys.executable, "-m", "uavhitch", "verify", str(DATA / "format-example.json")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0
    assert result.stdout.startswith("valid: 1 delivered")
