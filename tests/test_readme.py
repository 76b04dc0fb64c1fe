"""The README's library example runs as written and prints what it promises."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from uavhitch.verify import verify_plan

README = Path(__file__).resolve().parents[1] / "README.md"


def _library_example() -> str:
    text = README.read_text(encoding="utf-8")
    section = text.split("## Library", 1)[1]
    match = re.search(r"```python\n(.*?)```", section, re.S)
    assert match, "README has no python block under '## Library'"
    return match.group(1)


def test_library_example_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    code = _library_example()
    assert "import uavhitch as uh" in code and "uh.solve(" in code
    assert "print(solution.summary())" in code
    monkeypatch.chdir(tmp_path)
    exec(compile(code, str(README), "exec"), {"__name__": "readme_example"})
    out = capsys.readouterr().out.splitlines()
    assert out[2] == "planner     cabps"
    assert out[3] == "delivered   98 of 100, failed 2"  # the default run of the README
    assert verify_plan(tmp_path / "plan.json") == []
