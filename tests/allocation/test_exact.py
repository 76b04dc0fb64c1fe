"""Exact optimum on tiny instances: brute force, the DP solver, bounds and heuristics."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from _alloc_helpers import check_allocation, euclid_instance
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import shortest_path

from uavhitch.allocation import allocate, validate_instance
from uavhitch.allocation.exact import solve_exact
from uavhitch.allocation.model import WalkModel


def _walk_cost(t, dd, order, closed):
    """Cheapest walk for ``order``: brute force over every start/return depot."""
    k = dd.shape[0]
    if not order:
        return 0.0
    best = np.inf
    for depots in itertools.product(range(k), repeat=2 * len(order)):
        s, r = depots[0::2], depots[1::2]
        c = sum(t[s[i], g] + t[g, r[i]] for i, g in enumerate(order))
        c += sum(dd[r[i], s[i + 1]] for i in range(len(order) - 1))
        if closed:
            c += dd[r[-1], s[0]]
        best = min(best, c)
    return best


def brute_force(t, depots, packages, n, closed=False):
    """min over assignments and orders of the largest walk cost (independent of the DP)."""
    sub = t[np.ix_(depots, depots)].copy()
    np.fill_diagonal(sub, 0.0)
    dd = shortest_path(sub, method="FW", directed=True)
    tl = np.zeros((len(depots) + len(packages),) * 2)
    idx = list(depots) + list(packages)
    tl[:, :] = t[np.ix_(idx, idx)]
    k = len(depots)
    pk = list(range(k, k + len(packages)))
    best = np.inf
    cache: dict[tuple[int, ...], float] = {}
    for assign in itertools.product(range(n), repeat=len(pk)):
        worst = 0.0
        for u in range(n):
            mine = tuple(p for p, a in zip(pk, assign, strict=True) if a == u)
            if mine not in cache:
                cache[mine] = (
                    min(_walk_cost(tl, dd, list(o), closed) for o in itertools.permutations(mine))
                    if mine
                    else 0.0
                )
            worst = max(worst, cache[mine])
            if worst >= best:
                break
        best = min(best, worst)
    return best


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("closed", [False, True])
def test_dp_equals_brute_force(seed: int, closed: bool) -> None:
    rng = np.random.default_rng(seed)
    m, k, n = int(rng.integers(1, 5)), int(rng.integers(1, 3)), int(rng.integers(1, 3))
    t = rng.integers(1, 50, (m + k, m + k)).astype(float)  # asymmetric, not metric
    depots, packages = list(range(k)), list(range(k, k + m))
    model = WalkModel.build(validate_instance(t, depots, packages, n))
    res = solve_exact(model, closed=closed)
    assert res.makespan == pytest.approx(brute_force(t, depots, packages, n, closed))
    assert sorted(g for o in res.orders for g in o) == list(range(m))
    assert max(model.order_cost(list(o)) for o in res.orders) <= res.makespan + 1e-9


def test_known_optimum() -> None:
    # two depots far apart, two packages near each: with 2 UAVs one per depot, cost 2 each
    t, far = np.full((4, 4), 100.0), 100.0
    np.fill_diagonal(t, 0)
    t[0, 2] = t[2, 0] = 1.0
    t[1, 3] = t[3, 1] = 1.0
    t[0, 1] = t[1, 0] = far
    a = allocate(t, [0, 1], [2, 3], 2, method="exact")
    assert a.makespan == 2.0
    b = allocate(t, [0, 1], [2, 3], 2)
    assert b.makespan == 2.0
    assert b.status.value == "optimal"
    # one UAV serves both: d1 -> g3 -> d0 (1 + 100), then d0 -> g2 -> d0 (2)
    c = allocate(t, [0, 1], [2, 3], 1, method="exact")
    assert c.makespan == 103.0
    assert c.tours == (((1, 3, 0), (0, 2, 0)),)


matrices = st.builds(
    lambda seed, m, k, n, kind: (seed, m, k, n, kind),
    st.integers(0, 10_000),
    st.integers(1, 6),
    st.integers(1, 3),
    st.integers(1, 3),
    st.sampled_from(["euclid", "asym", "random"]),
)


def _make(seed, m, k, kind):
    if kind == "random":
        rng = np.random.default_rng(seed)
        t = rng.integers(0, 100, (m + k, m + k)).astype(float)
        return t, list(range(k)), list(range(k, k + m))
    return euclid_instance(m, k, seed=seed, asym=0.6 if kind == "asym" else 0.0)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(matrices)
def test_heuristics_against_exact(params) -> None:
    seed, m, k, n, kind = params
    t, depots, packages = _make(seed, m, k, kind)
    model = WalkModel.build(validate_instance(t, depots, packages, n))
    opt = solve_exact(model).makespan
    opt_closed = solve_exact(model, closed=True).makespan
    tol = 1e-9 * max(1.0, opt_closed)
    ex = allocate(t, depots, packages, n, method="exact")
    check_allocation(t, depots, packages, n, ex)
    assert ex.makespan == pytest.approx(opt, abs=tol)
    assert ex.lower_bound <= opt + tol
    paper = allocate(t, depots, packages, n, method="mct_paper")
    mct = allocate(t, depots, packages, n, method="mct")
    for a in (paper, mct):
        check_allocation(t, depots, packages, n, a)
        assert a.makespan >= opt - tol, "a heuristic cannot beat the optimum"
        assert a.lower_bound <= opt + tol, "the lower bound must not exceed the optimum"
        pb = a.paper_bound
        assert pb is not None
        # the paper's guarantee (Sec. IV-B) holds against the closed-walk optimum ...
        assert a.makespan <= opt_closed + pb.beta + pb.gamma + tol
        # ... and against the free-start optimum with the closing term
        assert a.makespan <= opt + pb.beta + pb.gamma + pb.closing + tol
    assert mct.makespan <= paper.makespan + tol
    assert opt <= opt_closed + tol
