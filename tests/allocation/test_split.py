"""The optimal cyclic split against brute force, and against the paper's split."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.allocation.split import piece_cost, split_optimal, split_paper


def brute(cost: np.ndarray, real: np.ndarray, n: int) -> float:
    ln = cost.size
    best = np.inf
    for r in range(1, min(n, ln) + 1):
        for cuts in itertools.combinations(range(ln), r):
            pieces = [
                np.arange(cuts[i], cuts[(i + 1) % r] + (ln if i + 1 == r else 0)) % ln
                for i in range(r)
            ]
            if r == 1:
                pieces = [np.arange(cuts[0], cuts[0] + ln) % ln]
            best = min(best, max(piece_cost(cost, real, p) for p in pieces))
    return best


@settings(max_examples=80, deadline=None)
@given(
    st.lists(st.tuples(st.integers(0, 20), st.booleans()), min_size=1, max_size=8),
    st.integers(1, 4),
)
def test_optimal_split(items, n) -> None:
    cost = np.array([c for c, _ in items], float)
    real = np.array([r for _, r in items])
    if not real.any():
        real[0] = True
    pieces = split_optimal(cost, real, n)
    assert len(pieces) <= n
    covered = sorted(i for p in pieces for i in p.tolist())
    assert set(covered) <= set(range(cost.size))
    assert sorted(i for i in covered if real[i]) == np.flatnonzero(real).tolist()
    got = max(piece_cost(cost, real, p) for p in pieces)
    assert abs(got - brute(cost, real, n)) <= 1e-7 * max(1.0, got)
    paper = split_paper(cost, real, n)
    assert len(paper) <= n
    assert got <= max(piece_cost(cost, real, p) for p in paper) + 1e-9


def test_paper_split_fills_to_average() -> None:
    cost = np.array([3.0, 3, 3, 3, 3, 3])
    real = np.ones(6, bool)
    pieces = split_paper(cost, real, 3)
    assert [p.tolist() for p in pieces] == [[0, 1], [2, 3], [4, 5]]
    # an empty move crossing a boundary is dropped from both pieces
    real2 = np.array([True, False, True, True])
    pieces = split_paper(np.array([4.0, 5, 4, 4]), real2, 2)
    assert [p.tolist() for p in pieces] == [[0], [2, 3]]
