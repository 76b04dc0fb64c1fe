"""PassageTimes: Layer 1's input in blocks, accepted by allocate like the dense matrix."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.allocation import allocate
from uavhitch.errors import InvalidInputError
from uavhitch.passage import PassageTimes


def _random_blocks(seed: int, k: int, m: int) -> PassageTimes:
    rng = np.random.default_rng(seed)
    dxy, gxy = rng.uniform(0, 100, (k, 2)), rng.uniform(0, 100, (m, 2))
    dg = np.linalg.norm(dxy[:, None] - gxy[None], axis=2) * rng.uniform(1.0, 1.3, (k, m))
    gd = np.linalg.norm(gxy[:, None] - dxy[None], axis=2) * rng.uniform(1.0, 1.3, (m, k))
    dd = np.linalg.norm(dxy[:, None] - dxy[None], axis=2)
    dg[rng.random((k, m)) < 0.2] = math.inf
    return PassageTimes(dd, dg, gd)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10**6), st.integers(1, 4), st.integers(1, 40), st.integers(1, 6))
def test_allocate_on_blocks_equals_allocate_on_the_dense_matrix(seed, k, m, n) -> None:
    blocks = _random_blocks(seed, k, m)
    dense = blocks.dense()
    depots, packages = list(range(k)), list(range(k, k + m))
    if not (np.isfinite(blocks.dg).any(axis=0) & np.isfinite(blocks.gd).any(axis=1)).any():
        return
    a = allocate(blocks, depots, packages, n, seed=seed)
    b = allocate(dense, depots, packages, n, seed=seed)
    assert a.tours == b.tours
    assert a.costs == b.costs and a.lower_bound == b.lower_bound
    assert a.unreachable == b.unreachable


def test_bad_blocks_are_named() -> None:
    with pytest.raises(InvalidInputError, match="dd must be square"):
        PassageTimes(np.zeros((2, 3)), np.zeros((2, 1)), np.zeros((1, 2)))
    with pytest.raises(InvalidInputError, match="gd must be"):
        PassageTimes(np.zeros((2, 2)), np.zeros((2, 3)), np.zeros((2, 2)))
    bad = PassageTimes(np.zeros((1, 1)), np.array([[-1.0, np.nan]]), np.ones((2, 1)))
    with pytest.raises(
        InvalidInputError, match=r"times\.dg contains NaN.*\n.*times\.dg contains neg"
    ):
        allocate(bad, [0], [1, 2], 1)
    ok = PassageTimes(np.zeros((1, 1)), np.ones((1, 2)), np.ones((2, 1)))
    with pytest.raises(InvalidInputError, match="same shape"):
        ok.where_finite(PassageTimes(np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1))))


def test_where_finite_and_read_only() -> None:
    a = PassageTimes(np.zeros((1, 1)), np.array([[1.0, math.inf]]), np.array([[math.inf], [2.0]]))
    b = PassageTimes(np.zeros((1, 1)), np.array([[5.0, 6.0]]), np.array([[7.0], [8.0]]))
    c = a.where_finite(b)
    assert c.dg.tolist() == [[1.0, 6.0]] and c.gd.tolist() == [[7.0], [2.0]]
    with pytest.raises(ValueError):
        c.dg[0, 0] = 3.0
