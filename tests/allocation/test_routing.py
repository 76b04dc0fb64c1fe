"""The OR-Tools routing baseline gives valid tours, never better than the optimum."""

from __future__ import annotations

import pytest
from _alloc_helpers import check_allocation, euclid_instance

from uavhitch.allocation import allocate


@pytest.mark.parametrize("seed", range(2))
def test_routing_valid_and_not_below_optimum(seed: int) -> None:
    t, depots, packages = euclid_instance(6, 2, seed=seed, asym=0.5)
    a = allocate(t, depots, packages, 2, method="routing", time_limit=0.2)
    check_allocation(t, depots, packages, 2, a)
    opt = allocate(t, depots, packages, 2, method="exact").makespan
    assert a.makespan >= opt - 1e-9
    assert a.paper_bound is None


def test_routing_is_deterministic_whatever_the_time_cap() -> None:
    """A fixed solution budget, not wall time, ends the search (issue 14)."""
    t, depots, packages = euclid_instance(15, 3, seed=4)
    runs = [
        allocate(t, depots, packages, 4, method="routing", time_limit=limit)
        for limit in (60.0, 120.0, 60.0)
    ]
    assert len({tuple(map(tuple, a.tours)) for a in runs}) == 1
    assert all(a.stats["reproducible"] for a in runs)
    assert runs[0].stats["solution_limit"] > 0


@pytest.mark.parametrize("limit", [-1.0, 0.0, float("nan"), float("inf")])
def test_routing_time_limit_must_be_positive(limit: float) -> None:
    from uavhitch.errors import InvalidInputError

    t, depots, packages = euclid_instance(4, 2, seed=0)
    with pytest.raises(InvalidInputError, match="time_limit"):
        allocate(t, depots, packages, 2, method="routing", time_limit=limit)
