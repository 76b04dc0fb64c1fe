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
