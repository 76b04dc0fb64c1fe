"""Each layer imports only what lies below it (docs/architecture.md).

Every ``import`` of every module under ``src/uavhitch`` is read with :mod:`ast`, also
the ones inside functions and under ``if TYPE_CHECKING``, and mapped to its component
(``uavhitch.planning.cbs`` → ``planning``). A component may import its own modules and
the components of lower layers; components of one layer are independent of each other.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "uavhitch"

#: Bottom to top. The package root (``uavhitch/__init__``, the user's facade) sits
#: above everything and nothing may import from it.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors", "_version", "_gc"),  # the exception tree; the version; GC thresholds
    (
        "_io",
        "_limits",
        "types",
        "_verify_geometry",
        "_libm",
    ),  # atomic writes; input limits; types; geometry rules; CPU-independent math
    ("plan", "pricing", "passage"),  # the plan file; Stage I's mathematics; Layer 1 times
    # multimodal network (W_i from pricing); the plan checker; where a plan queues
    ("network", "verify", "queues"),
    ("scenario", "geometry", "export"),  # a problem; a plan's map; GIS exports
    ("allocation", "planning", "viewer"),  # Layer 1; Layer 2; the HTML viewer
    # the ride subtasks' joint schedule (LNS on dedicated UAVs); the capacity lower
    # bound on the makespan (time-window LP)
    ("rides", "congestion"),
    ("rides_cp",),  # the ride schedule as a flexible job shop (CP-SAT from the LNS's)
    ("feedback",),  # Layer 1 <-> Layer 2 feedback: re-allocation around realised holds
    ("solver", "plotting"),  # solve(): Stage I → Layer 1 → Layer 2; figures
    ("execute", "online"),  # closed-loop execution (replan calls Layer 1/2); rolling horizon
    ("simulate",),  # stochastic replay of a plan, on the executor
    ("experiments",),  # the paper's experiments (call solve)
    ("cli",),  # the command line
    ("__main__",),  # python -m uavhitch
    ("__init__",),  # import uavhitch as uh
)

#: Imports forbidden although the target lies lower: planning turns tours into a plan
#: and knows nothing of how they were allocated or priced (solve composes the three).
FORBIDDEN: dict[str, set[str]] = {"planning": {"allocation", "pricing"}}

LEVEL = {comp: i for i, layer in enumerate(LAYERS) for comp in layer}


def component(module: str) -> str:
    """``uavhitch.planning.cbs`` → ``planning``; ``uavhitch`` → ``__init__``."""
    parts = module.split(".")
    if parts[0] != "uavhitch":
        raise ValueError(module)
    return parts[1] if len(parts) > 1 else "__init__"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_modules(source: str, module: str, *, is_package: bool) -> Iterator[str]:
    """Every uavhitch module ``source`` imports (relative imports resolved).

    ``from uavhitch import x`` counts as importing ``uavhitch.x`` when ``x`` is a
    submodule, and as importing the package root (the facade) otherwise.
    """
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "uavhitch":
                    yield alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "uavhitch":
                continue
            if target == "uavhitch":
                for alias in node.names:
                    sub = PACKAGE / alias.name
                    is_module = sub.is_dir() or sub.with_suffix(".py").is_file()
                    yield f"uavhitch.{alias.name}" if is_module else "uavhitch"
            else:
                yield target


def violations_of(module: str, source: str, *, is_package: bool = False) -> list[str]:
    """The imports of ``module`` that break the layering, as readable lines."""
    own = component(module)
    out = []
    for target in imported_modules(source, module, is_package=is_package):
        other = component(target)
        if other == own:
            continue
        if other in FORBIDDEN.get(own, ()):
            out.append(f"{module} imports {target}: {own} must never import {other}")
        elif LEVEL[other] >= LEVEL[own]:
            rel = "the same layer as" if LEVEL[other] == LEVEL[own] else "a layer above"
            out.append(f"{module} imports {target}, {rel} {own}")
    return out


def _modules() -> list[tuple[str, Path]]:
    return sorted((module_name(p), p) for p in PACKAGE.rglob("*.py"))


def test_every_component_has_a_layer() -> None:
    found = {component(m) for m, _ in _modules()}
    assert found - set(LEVEL) == set(), "place the new component in LAYERS"
    assert set(LEVEL) - found <= {"types"}, "a layer names a component that does not exist"


def test_no_module_imports_from_a_layer_above_or_beside_it() -> None:
    bad = []
    for module, path in _modules():
        is_package = path.name == "__init__.py"
        bad += violations_of(module, path.read_text(encoding="utf-8"), is_package=is_package)
    assert bad == []


def test_the_checker_finds_what_it_must() -> None:
    """The rules above catch a planner importing allocation, even inside a function."""
    lazy = "def f():\n    from uavhitch.allocation import allocate\n"
    assert violations_of("uavhitch.planning.cabps", lazy) == [
        "uavhitch.planning.cabps imports uavhitch.allocation: planning must never import allocation"
    ]
    assert violations_of("uavhitch.planning.space", "import uavhitch.pricing.box\n")
    assert violations_of("uavhitch.planning.x", "from ..pricing import closed_form\n")
    assert violations_of("uavhitch.network.roads", "from uavhitch.scenario import Scenario\n")
    assert violations_of("uavhitch.allocation.mct", "from uavhitch.planning import PLANNERS\n")
    assert violations_of("uavhitch.solver", "from uavhitch import solve\n")  # the facade
    assert violations_of("uavhitch.cli.plan", "from uavhitch import pricing\n") == []
    assert violations_of("uavhitch.solver", "from uavhitch.planning import plan_tours\n") == []
    assert violations_of("uavhitch.planning.cbs", "from .search import multimodal_search\n") == []


@pytest.mark.parametrize(
    ("module", "absent"),
    [
        ("uavhitch.planning", ("uavhitch.allocation", "uavhitch.pricing", "uavhitch.solver")),
        ("uavhitch", ("uavhitch.solver", "uavhitch.planning", "uavhitch.scenario")),
        ("uavhitch.allocation", ("uavhitch.planning", "uavhitch.pricing")),
    ],
)
def test_importing_a_layer_loads_nothing_above_it(module: str, absent: tuple[str, ...]) -> None:
    code = f"import sys, {module}; print(' '.join(sorted(sys.modules)))"
    loaded = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        env={"PYTHONPATH": str(SRC), "PATH": ""},
    ).stdout.split()
    assert module in loaded
    assert [m for m in absent if m in loaded] == []
