"""Conventions of the public API that hold across the package."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "uavhitch"


def test_every_summary_is_text_and_to_dict_is_a_dict() -> None:
    """``summary()`` returns readable text everywhere; the numbers come from ``to_dict()``."""
    bad = []
    seen = 0
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ClassDef):
                continue
            for item in node.body:
                if isinstance(item, ast.FunctionDef) and item.name in ("summary", "to_dict"):
                    seen += 1
                    want = "str" if item.name == "summary" else "dict"
                    got = ast.unparse(item.returns) if item.returns else "None"
                    if not got.startswith(want):
                        rel = path.relative_to(PACKAGE)
                        bad.append(f"{rel}: {node.name}.{item.name}() -> {got}")
    assert seen >= 10
    assert bad == []


def test_lazy_names_are_the_ones_type_checkers_see() -> None:
    """``uavhitch._LAZY`` and the ``if TYPE_CHECKING`` imports name the same things."""
    import uavhitch

    tree = ast.parse((PACKAGE / "__init__.py").read_text(encoding="utf-8"))
    seen: dict[str, str] = {}
    for node in tree.body:
        if isinstance(node, ast.If) and ast.unparse(node.test) == "TYPE_CHECKING":
            for imp in node.body:
                assert isinstance(imp, ast.ImportFrom) and imp.module
                seen |= {alias.name: imp.module for alias in imp.names}
    assert seen == uavhitch._LAZY
    assert set(uavhitch.__all__) >= set(seen)
