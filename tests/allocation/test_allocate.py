"""allocate(): valid tours on random instances, determinism, edge cases."""

from __future__ import annotations

import numpy as np
import pytest
from _alloc_helpers import check_allocation, euclid_instance
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.allocation import METHODS, AllocationStatus, allocate, tour_cost
from uavhitch.errors import InfeasibleError


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    m=st.integers(1, 120),
    k=st.integers(1, 8),
    n=st.integers(1, 12),
    asym=st.sampled_from([0.0, 0.5]),
)
def test_tours_are_valid(seed: int, m: int, k: int, n: int, asym: float) -> None:
    t, depots, packages = euclid_instance(m, k, seed=seed, asym=asym)
    paper = allocate(t, depots, packages, n, method="mct_paper")
    mct = allocate(t, depots, packages, n, method="mct")
    for a in (paper, mct):
        check_allocation(t, depots, packages, n, a)
        assert a.gap >= -1e-9
    assert mct.makespan <= paper.makespan * (1 + 1e-12)


@pytest.mark.parametrize("method", ["mct", "mct_paper"])
def test_deterministic(method: str) -> None:
    t, depots, packages = euclid_instance(150, 6, seed=3, asym=0.3)
    a = allocate(t, depots, packages, 7, method=method, seed=5)
    b = allocate(t, depots, packages, 7, method=method, seed=5)
    assert a.tours == b.tours
    assert a.costs == b.costs
    assert a.lower_bound == b.lower_bound


def test_more_uavs_than_packages() -> None:
    t, depots, packages = euclid_instance(3, 2, seed=1)
    a = allocate(t, depots, packages, 6)
    check_allocation(t, depots, packages, 6, a)
    assert sum(1 for x in a.tours if x) == 3
    # every package alone: the makespan is the longest cheapest round trip = lower bound
    assert a.status is AllocationStatus.OPTIMAL
    assert a.gap == pytest.approx(0.0, abs=1e-9)


def test_single_depot_single_uav_is_sum_of_round_trips() -> None:
    t, depots, packages = euclid_instance(20, 1, seed=2, asym=0.4)
    a = allocate(t, depots, packages, 1)
    d = depots[0]
    assert a.makespan == pytest.approx(sum(t[d, g] + t[g, d] for g in packages))
    assert a.status is AllocationStatus.OPTIMAL


def test_unreachable_packages_are_reported() -> None:
    t, depots, packages = euclid_instance(12, 3, seed=4)
    lost_in, lost_out = packages[2], packages[5]
    t[np.ix_(depots, [lost_in])] = np.inf  # no depot can fly to it
    t[np.ix_([lost_out], depots)] = np.inf  # no way back from it
    t[depots[0], packages[7]] = np.inf  # one depot only: still reachable
    a = allocate(t, depots, packages, 2)
    assert a.unreachable == tuple(sorted((lost_in, lost_out)))
    check_allocation(t, depots, packages, 2, a, unreachable=a.unreachable)
    assert "unreachable: 2" in a.summary()


def test_no_closed_circulation_raises() -> None:
    # depots cannot reach each other and the package can only go d0 -> g -> d1
    t = np.array([[0, np.inf, 1], [np.inf, 0, np.inf], [np.inf, 1, 0]])
    with pytest.raises(InfeasibleError):
        allocate(t, [0, 1], [2], 1)


def test_empty_moves_in_tours_are_costed() -> None:
    # packages start only from depot 0 and return only to depot 1: one UAV must move
    # empty from depot 1 back to depot 0 between them
    inf = np.inf
    t = np.array(
        [
            [0, 5, 1, 1],
            [5, 0, inf, inf],
            [inf, 1, 0, 9],
            [inf, 1, 9, 0],
        ]
    )
    for method in ("mct", "mct_paper", "exact"):
        a = allocate(t, [0, 1], [2, 3], 1, method=method)
        check_allocation(t, [0, 1], [2, 3], 1, a)
        assert (1, None, 0) in a.tours[0]
        assert a.makespan == 9.0 == tour_cost(t, a.tours[0])


def test_mct_improves_on_paper_split() -> None:
    worse = 0
    for seed in range(5):
        t, depots, packages = euclid_instance(80, 4, seed=seed)
        p = allocate(t, depots, packages, 6, method="mct_paper")
        m = allocate(t, depots, packages, 6, method="mct")
        assert m.makespan <= p.makespan
        worse += m.makespan < p.makespan * 0.99
    assert worse >= 3  # a real improvement on most instances, not just ties


def test_large_instance_gap_is_small() -> None:
    t, depots, packages = euclid_instance(800, 10, seed=9)
    a = allocate(t, depots, packages, 8)
    check_allocation(t, depots, packages, 8, a)
    assert a.gap < 0.03


def test_custom_method_and_registry() -> None:
    assert set(METHODS) >= {"mct", "mct_paper", "routing", "exact"}
    t, depots, packages = euclid_instance(5, 2, seed=0)
    a = allocate(t, depots, packages, 2, method=METHODS["mct_paper"])
    check_allocation(t, depots, packages, 2, a)
    assert "allocation (" in a.summary()


def test_result_pickles_and_checks_itself() -> None:
    import dataclasses
    import pickle

    from uavhitch.errors import InvalidInputError

    t, depots, packages = euclid_instance(30, 3, seed=8)
    a = allocate(t, depots, packages, 3)
    b = pickle.loads(pickle.dumps(a))
    assert b == a
    assert str(a.status) in ("optimal", "feasible")
    with pytest.raises(InvalidInputError, match="max"):
        dataclasses.replace(a, makespan=a.makespan + 1)
    first = a.tours[0][0]
    broken = ((first, (first[2] + 1000, None, first[2])),)
    with pytest.raises(InvalidInputError, match="not continuous"):
        dataclasses.replace(a, tours=broken + a.tours[1:])
