"""Layer 1's passage-time matrix against independent single-pair searches."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _planning_synth import random_space
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.errors import InvalidInputError
from uavhitch.planning import estimate_passage_times, multimodal_search


@settings(max_examples=25, deadline=None)
@given(
    st.integers(0, 10**6),
    st.sampled_from(["per_leg", "round_trip"]),
    st.floats(100.0, 600.0),
    st.sampled_from([None, 1]),
)
def test_matches_single_pair_searches(seed, mode, budget, max_rides) -> None:
    """Package-to-depot entries come from searches of the reversed graph; every entry
    is checked against a forward single-pair search."""
    space = random_space(
        seed,
        n_interchanges=8,
        n_routes=4,
        n_depots=3,
        n_packages=5,
        mode=mode,
        budget=budget,
        size=6000.0,
        vehicle=(1.0, 3.0),
    )
    times = estimate_passage_times(space, max_rides=max_rides)
    k, n = space.n_depots, space.n_points
    leg = budget / 2 if mode == "per_leg" else budget
    assert times.shape == (n, n)
    for u in range(n):
        for v in range(n):
            if u == v:
                assert times[u, v] == 0.0
                continue
            if u >= k and v >= k:
                assert math.isinf(times[u, v])
                continue
            b = budget if (u < k and v < k) else leg
            res = multimodal_search(space, u, [[v]], 0.0, b, max_rides=max_rides)
            want = math.inf if res is None else res.arrival
            assert times[u, v] == pytest.approx(want, rel=1e-12)


def test_direct_only_is_straight_line_within_budget() -> None:
    space = random_space(2, n_depots=2, n_packages=6, budget=400.0)
    times = estimate_passage_times(space, max_rides=0)
    fly = space.fly_pp
    for d in range(2):
        for p in range(2, space.n_points):
            want = fly[d, p] if fly[d, p] <= 200.0 else math.inf
            assert times[d, p] == pytest.approx(want)
            want = fly[p, d] if fly[p, d] <= 200.0 else math.inf
            assert times[p, d] == pytest.approx(want)
    # hitching never makes an estimate worse
    full = estimate_passage_times(space)
    assert (full <= times + 1e-9).all()
    assert np.isinf(times).sum() >= np.isinf(full).sum()


def test_bad_leg_budget() -> None:
    with pytest.raises(InvalidInputError, match="leg_budget"):
        estimate_passage_times(random_space(1), leg_budget=-1.0)
