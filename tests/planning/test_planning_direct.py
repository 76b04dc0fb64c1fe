"""The direct planner is the exact search with no rides, to the last bit of the budget."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _planning_synth import random_space
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.errors import NoPathError
from uavhitch.planning import ReservationTable
from uavhitch.planning._subtask import search_subtask
from uavhitch.planning.direct import direct_subtask
from uavhitch.planning.planner import SubtaskRequest
from uavhitch.planning.search import budget_limit


def test_budget_limit():
    assert budget_limit(600.0) == 600.0 + 600.0 * 1e-9
    assert budget_limit(0.5) == 0.5 + 1e-9  # absolute below one second
    assert budget_limit(0.0) == 1e-9


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    mode=st.sampled_from(["per_leg", "round_trip"]),
    # city-sized, and so small that every flight (and the budget) is below one second
    size=st.sampled_from([6000.0, 6.0]),
    package=st.integers(0, 5),
    reposition=st.booleans(),
    # the budget sits this far below the flight it must allow: inside the slack,
    # on its edge, or outside it
    shortfall=st.sampled_from([0.0, 1e-10, 5e-10, 9.9e-10, 2e-9, 1e-6]),
)
def test_direct_equals_search_without_rides(seed, mode, size, package, reposition, shortfall):
    probe = random_space(seed, size=size, mode=mode, n_packages=6)
    d, back_to = 0, 1
    g = probe.package_point(package)
    out = probe.fly_point(d, g)
    if reposition:
        budget = probe.fly_point(d, back_to) - shortfall
    elif mode == "per_leg":
        budget = 2.0 * (max(out, probe.fly_point(g, back_to)) - shortfall)
    else:
        budget = out + float(probe.fly_points(g, np.arange(probe.n_depots)).min()) - shortfall
    budget = max(budget, 1e-12)
    space = random_space(seed, size=size, mode=mode, n_packages=6, budget=budget)
    request = SubtaskRequest(0, d, None if reposition else package, back_to, 100.0)
    table = ReservationTable(space.n_interchanges, space.capacity)
    direct = direct_subtask(space, request)
    try:
        searched = search_subtask(space, request, table, max_rides=0)
    except NoPathError:
        searched = None
    assert (direct is None) == (searched is None), (budget, direct, searched)
    if direct is not None and searched is not None:
        assert direct.end == searched.end
        assert direct.flight == searched.flight
        assert direct.depot_to == searched.depot_to
        assert repr(direct.legs) == repr(searched.legs)
    if shortfall == 0.0:  # a flight exactly at the budget is always allowed
        assert direct is not None


@pytest.mark.parametrize("mode", ["per_leg", "round_trip"])
def test_direct_fails_just_outside_the_slack(mode):
    probe = random_space(3, mode=mode)
    g = probe.package_point(0)
    out, back = probe.fly_point(0, g), float(probe.fly_points(g, np.arange(probe.n_depots)).min())
    need = 2.0 * max(out, probe.fly_point(g, 1)) if mode == "per_leg" else out + back
    request = SubtaskRequest(0, 0, 0, 1, 0.0)
    for budget, ok in ((need, True), (need * (1 - 1e-6), False)):
        space = random_space(3, mode=mode, budget=budget)
        assert (direct_subtask(space, request) is not None) is ok
    assert math.isfinite(need)
