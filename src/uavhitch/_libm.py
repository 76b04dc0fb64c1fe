"""Transcendental functions on arrays that give the same bits on every CPU.

numpy chooses the implementation of ``np.sin``, ``np.exp``, ``np.power`` and the like
at run time from the CPU's features: on a CPU with AVX-512 it uses SIMD versions
(SVML) whose last bit differs from the C library's on another CPU. Projected
coordinates and Stage I's probabilities go into every time of a plan, so with numpy's
functions the same inputs and seed gave plans that differed in the last digits from
one machine to the next (seen on the default run: an AVX-512 machine and an AVX2 one
wrote different bytes). These functions apply Python's :mod:`math` (the C library)
element by element instead: a few hundred nanoseconds an element, for the node
coordinates of a city and one probability per interchange. Integer powers are written
as products in the callers for the same reason (``np.power`` with an exponent other
than 2 goes through the same SIMD code).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["arctan", "cos", "expm1", "hypot", "pow15", "sin", "sinh", "tan"]


def _elementwise(f: Callable[[float], float]) -> Callable[[ArrayLike], np.ndarray]:
    def apply(x: ArrayLike) -> np.ndarray:
        a = np.asarray(x, dtype=np.float64)
        out = np.fromiter(map(f, a.ravel().tolist()), dtype=np.float64, count=a.size)
        return out.reshape(a.shape)

    apply.__name__ = f.__name__
    apply.__doc__ = f"``math.{f.__name__}`` element by element (float64 array)."
    return apply


sin = _elementwise(math.sin)
cos = _elementwise(math.cos)
tan = _elementwise(math.tan)
arctan = _elementwise(math.atan)
sinh = _elementwise(math.sinh)
expm1 = _elementwise(math.expm1)


def hypot(x: ArrayLike, y: ArrayLike) -> np.ndarray:
    """``math.hypot`` element by element, broadcast."""
    a, b = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    out = np.fromiter(
        map(math.hypot, a.ravel().tolist(), b.ravel().tolist()), dtype=np.float64, count=a.size
    )
    return out.reshape(a.shape)


def pow15(x: ArrayLike) -> np.ndarray:
    """``x ** 1.5`` as ``x * sqrt(x)`` (IEEE square root: the same bits everywhere)."""
    a = np.asarray(x, dtype=np.float64)
    return a * np.sqrt(a)
