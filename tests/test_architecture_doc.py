"""docs/architecture.md names files and functions that exist (it must not drift)."""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "uavhitch"
DOC = ROOT / "docs" / "architecture.md"


def _defined(path: Path) -> set[str]:
    names = {path.stem}
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.FunctionDef | ast.ClassDef):
            names.add(node.name)
        elif isinstance(node, ast.Assign):
            names |= {t.id for t in node.targets if isinstance(t, ast.Name)}
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    return names


def _importable(ref: str) -> bool:
    """``allocation.allocate`` → ``uavhitch.allocation.allocate`` exists."""
    head, *rest = ref.split(".")
    try:
        obj: object = importlib.import_module(f"uavhitch.{head}")
    except ImportError:
        return False
    for part in rest:
        if not hasattr(obj, part):
            return False
        obj = getattr(obj, part)
    return bool(rest)


def test_algorithm_table_points_at_real_code() -> None:
    text = DOC.read_text(encoding="utf-8")
    table = text.split("## Where the paper's algorithms live", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in table.splitlines() if line.startswith("| ") and "---" not in line]
    checked = 0
    for row in rows[1:]:  # skip the header
        _, files_col, funcs_col = [c.strip() for c in row.strip("|").split("|")]
        names: set[str] = set()
        for entry in re.findall(r"`([^`]+)`", files_col):
            path = PACKAGE / entry
            assert path.exists(), f"{entry} does not exist ({row})"
            for py in [path] if path.is_file() else sorted(path.glob("*.py")):
                names |= _defined(py)
        for ref in re.findall(r"`([^`]+)`", funcs_col):
            ref = ref.split("(")[0].strip()
            if not re.fullmatch(r"[A-Za-z_][\w.]*", ref):
                continue  # e.g. method="mct_paper"
            assert ref.split(".")[0] in names or _importable(ref), (
                f"{ref} is not defined in {files_col} ({row})"
            )
            checked += 1
    assert checked >= 30


def test_layer_table_matches_the_layer_test() -> None:
    from test_layers import LAYERS

    text = DOC.read_text(encoding="utf-8")
    table = text.split("## The layers", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in table.splitlines() if line.startswith("| ") and "---" not in line]
    documented = []
    for row in rows[1:]:
        comps = re.findall(r"`([^`]+)`", row.strip("|").split("|")[1])
        documented += [c.strip("/").removeprefix("uavhitch/") for c in comps]
    assert documented == [c for layer in LAYERS for c in layer]
