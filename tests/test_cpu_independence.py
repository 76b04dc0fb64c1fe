"""Plans do not depend on which SIMD code numpy picks for this CPU.

numpy dispatches its transcendental functions at run time (AVX-512 SVML, AVX2, the
C library); their last bits differ, and the default plan's bytes once differed between
an AVX-512 and an AVX2 machine. The modules whose numbers go into every plan call the
C library instead (``uavhitch._libm``).
"""

from __future__ import annotations

import hashlib
import math
import os
import platform
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uavhitch import _libm

SRC = Path(__file__).resolve().parents[1] / "src" / "uavhitch"
#: Modules whose floating-point results go into plans: projection of the city, Stage
#: I's probabilities, Helsinki's edge lengths.
PLAN_MODULES = ("network/projection.py", "pricing/interchanges.py", "network/_helsinki.py")
_DISPATCHED = re.compile(
    r"np\.(sin|cos|tan|arcsin|arccos|arctan2?|sinh|cosh|tanh|exp|expm1|exp2|log|log1p|"
    r"log2|log10|power|hypot|cbrt)\("
)
#: x**n with a lowercase (array) name or a bracket as base, n other than 2
_POWER = re.compile(r"((?<![A-Za-z0-9_])(?!e1\b)[a-z][a-z0-9_]*|\))\s*\*\*\s*(?!2\b)[0-9.(]")


@pytest.mark.parametrize("module", PLAN_MODULES)
def test_plan_modules_use_no_cpu_dispatched_numpy_function(module: str) -> None:
    text = (SRC / module).read_text(encoding="utf-8")
    code = [line.split("#")[0] for line in text.splitlines()]
    assert not [line for line in code if _DISPATCHED.search(line)]
    # x**n on arrays goes through np.power (scalar constants such as _E2**3, e1**3 may)
    assert not [line for line in code if _POWER.search(line)]
    assert _POWER.search("r = a / w**1.5") and _POWER.search("(1 - s) ** 1.5")


def test_libm_functions_are_the_c_librarys_bit_for_bit() -> None:
    rng = np.random.default_rng(0)
    x = rng.uniform(-3.0, 3.0, size=(7, 11))
    for name, ref in [
        ("sin", math.sin),
        ("cos", math.cos),
        ("tan", math.tan),
        ("arctan", math.atan),
        ("sinh", math.sinh),
        ("expm1", math.expm1),
    ]:
        got = getattr(_libm, name)(x)
        assert got.shape == x.shape and got.dtype == np.float64
        assert [float(v) for v in got.ravel()] == [ref(v) for v in x.ravel().tolist()]
    assert _libm.hypot(x, 2.0).tolist() == [[math.hypot(v, 2.0) for v in r] for r in x.tolist()]
    y = rng.uniform(0.5, 2.0, size=5)
    assert np.allclose(_libm.pow15(y), y**1.5, rtol=1e-15)
    assert _libm.sin([]).shape == (0,)


@pytest.mark.skipif(
    platform.machine().lower() not in {"x86_64", "amd64"},
    reason="numpy's x86-64 feature groups (X86_V3, X86_V4) exist on x86-64 only",
)
def test_default_plan_is_the_same_with_numpy_simd_dispatch_disabled(tmp_path: Path) -> None:
    """The default run with numpy limited to its baseline code gives the same bytes."""
    hashes = []
    for disabled in ("", "X86_V3 X86_V4"):
        out = tmp_path / f"plan{len(hashes)}.json"
        env = {**os.environ, "PYTHONPATH": str(SRC.parent), "NPY_DISABLE_CPU_FEATURES": disabled}
        cmd = [sys.executable, "-m", "uavhitch", "plan", "--out", str(out)]
        subprocess.run(cmd, env=env, check=True, capture_output=True, timeout=300)
        hashes.append(hashlib.sha256(out.read_bytes()).hexdigest())
    assert hashes[0] == hashes[1]
