"""Argument checks shared by the Stage I modules (private)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from uavhitch._limits import MIN_ALPHA
from uavhitch.errors import InvalidInputError


def _check_float(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InvalidInputError(f"{name} must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise InvalidInputError(f"{name} must be finite, got {x!r}")
    return x


def _check_alpha(alpha: object) -> float:
    a = _check_float("alpha", alpha)
    if not 0.0 < a <= 1.0:
        raise InvalidInputError(f"alpha must be in (0, 1], got {a!r}")
    if a < MIN_ALPHA:
        raise InvalidInputError(
            f"alpha must be >= {MIN_ALPHA:g} (below it the recursions divide by 1 − (1 − "
            f"alpha) = 0 in float64; a vehicle would pass once in 10^15 slots), got {a!r}"
        )
    return a


#: Largest accepted cost bound: far above any price, well inside the float range of
#: the squared terms of the recursions.
_MAX_B = 1e9
#: Largest accepted horizon: the schedules hold a few arrays of this length.
_MAX_HORIZON = 1_000_000


def _check_b(b: object) -> float:
    x = _check_float("b", b)
    if x <= 0.0:
        raise InvalidInputError(f"b must be > 0, got {x!r}")
    if x > _MAX_B:
        raise InvalidInputError(f"b must be <= {_MAX_B:g} (floating-point range), got {x!r}")
    return x


def _check_rho(rho: object) -> float:
    x = _check_float("rho", rho)
    if not 0.0 < x < 1.0:
        raise InvalidInputError(f"rho must be in (0, 1), got {x!r}")
    return x


def _check_horizon(horizon: object) -> int:
    if isinstance(horizon, bool) or not isinstance(horizon, int | np.integer):
        raise InvalidInputError(f"horizon must be an integer, got {horizon!r}")
    h = int(horizon)
    if h < 0:
        raise InvalidInputError(f"horizon must be >= 0, got {h}")
    if h > _MAX_HORIZON:
        raise InvalidInputError(
            f"horizon must be <= {_MAX_HORIZON:,} slots (memory grows with it), got {h:,}"
        )
    return h


def _check_all(alpha: object, b: object, rho: object) -> tuple[float, float, float]:
    return _check_alpha(alpha), _check_b(b), _check_rho(rho)


def _ro(values: ArrayLike) -> np.ndarray:
    arr = np.array(values, dtype=np.float64)
    arr.setflags(write=False)
    return arr
