"""Shared helpers for the allocation tests: instance generators and a tour checker."""

from __future__ import annotations

import math

import numpy as np

from uavhitch.allocation import Allocation


def euclid_instance(
    m: int, k: int, *, seed: int, asym: float = 0.0, side: float = 10_000.0, speed: float = 15.0
) -> tuple[np.ndarray, list[int], list[int]]:
    """Random points in a square, times = distance / speed (optionally asymmetric)."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, side, (m + k, 2))
    t = np.linalg.norm(xy[:, None] - xy[None], axis=2) / speed
    if asym:
        t = t * rng.uniform(1.0, 1.0 + asym, t.shape)
    np.fill_diagonal(t, 0.0)
    order = rng.permutation(m + k)
    return t, sorted(order[:k].tolist()), sorted(order[k:].tolist())


def check_allocation(
    times: np.ndarray,
    depots: list[int],
    packages: list[int],
    n_uavs: int,
    alloc: Allocation,
    *,
    unreachable: tuple[int, ...] = (),
) -> None:
    """Raise AssertionError unless ``alloc`` is a valid allocation of the instance."""
    dep = set(depots)
    assert len(alloc.tours) == n_uavs
    assert tuple(sorted(alloc.unreachable)) == tuple(sorted(unreachable))
    served: list[int] = []
    costs = []
    for tour in alloc.tours:
        c = 0.0
        for i, (d, g, d2) in enumerate(tour):
            assert d in dep and d2 in dep
            if i:
                assert tour[i - 1][2] == d, "tour not continuous"
            if g is None:
                assert d != d2
                c += times[d, d2]
            else:
                served.append(g)
                c += times[d, g] + times[g, d2]
        costs.append(c)
    expect = sorted(set(packages) - set(unreachable))
    assert sorted(served) == expect, "every reachable package exactly once"
    assert np.allclose(costs, alloc.costs, rtol=1e-12, atol=1e-9)
    assert math.isclose(alloc.makespan, max(costs), rel_tol=1e-12, abs_tol=1e-9)
    assert alloc.lower_bound <= alloc.makespan * (1 + 1e-9) + 1e-9
    assert all(math.isfinite(c) for c in costs)
