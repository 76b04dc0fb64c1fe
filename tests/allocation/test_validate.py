"""Bad input gives a clear InvalidInputError naming the problem."""

from __future__ import annotations

import numpy as np
import pytest

from uavhitch.allocation import allocate
from uavhitch.errors import InfeasibleError, InvalidInputError


def _t(n: int = 4) -> np.ndarray:
    return np.ones((n, n)) - np.eye(n)


@pytest.mark.parametrize(
    ("times", "depots", "packages", "n", "match"),
    [
        (np.ones((3, 4)), [0], [1], 1, "square"),
        (np.ones(4), [0], [1], 1, "square"),
        (np.array([[0, -1.0], [1, 0]]), [0], [1], 1, "negative"),
        (np.array([[0, np.nan], [1, 0]]), [0], [1], 1, "NaN"),
        (_t(), [], [1], 1, "depots is empty"),
        (_t(), [0], [], 1, "packages is empty"),
        (_t(), [0], [1], 0, "n_uavs must be >= 1"),
        (_t(), [0], [1], -2, "n_uavs must be >= 1"),
        (_t(), [0], [1], 1.5, "n_uavs must be an integer"),
        (_t(), [0, 7], [1], 1, "out of range"),
        (_t(), [0], [-1], 1, "out of range"),
        (_t(), [0, 1], [1, 2], 1, "both depot and package"),
        (_t(), [0, 0], [1], 1, "duplicate"),
        (_t(), [0], [1, 2, 2], 1, "duplicate"),
        (_t(), [0], [1.0], 1, "non-integer"),
        ([["a", "b"], ["c", "d"]], [0], [1], 1, "numeric"),
    ],
)
def test_bad_input(times, depots, packages, n, match) -> None:
    with pytest.raises(InvalidInputError, match=match):
        allocate(times, depots, packages, n)


def test_every_problem_reported_at_once() -> None:
    t = _t()
    t[2, 3] = -5
    with pytest.raises(InvalidInputError) as err:
        allocate(t, [0, 9], [0], 0)
    msg = str(err.value)
    for part in ("negative", "out of range", "n_uavs", "both depot and package"):
        assert part in msg


def test_unknown_method() -> None:
    with pytest.raises(InvalidInputError, match="unknown allocation method"):
        allocate(_t(), [0], [1], 1, method="nope")


def test_all_unreachable_raises_infeasible() -> None:
    t = _t()
    t[0, 1] = t[0, 2] = np.inf
    with pytest.raises(InfeasibleError, match="unreachable"):
        allocate(t, [0], [1, 2], 1)


def test_exact_refuses_large_instances() -> None:
    n = 13
    with pytest.raises(InvalidInputError, match="at most"):
        allocate(_t(n), [0], list(range(1, n)), 2, method="exact")
