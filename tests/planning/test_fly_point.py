"""``SearchSpace.fly_point`` (scalar, Python floats) equals ``fly_points`` bit for bit."""

from __future__ import annotations

import numpy as np
from _planning_synth import random_space
from hypothesis import given, settings
from hypothesis import strategies as st


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10**6), st.floats(1.0, 60.0))
def test_scalar_flight_is_the_array_flight(seed: int, speed: float) -> None:
    base = random_space(seed % 1000, n_packages=40, n_depots=3)
    rng = np.random.default_rng(seed)
    xy = base.package_xy + rng.normal(0.0, 1e3, base.package_xy.shape) * rng.random()
    space = type(base)(
        depot_xy=base.depot_xy,
        package_xy=xy,
        interchange_xy=base.interchange_xy,
        wait=base.wait,
        routes=base.routes,
        uav_speed=speed,
        flight_budget=base.flight_budget,
    )
    for p in range(space.n_points):
        row = space.fly_points(p, np.arange(space.n_points))
        got = np.asarray([space.fly_point(p, q) for q in range(space.n_points)])
        assert np.array_equal(got, row)
        assert got[p] == 0.0


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10**6), st.integers(1, 300), st.integers(1, 40), st.floats(1e-3, 1e6))
def test_distances_are_the_numpy_formula_bit_for_bit(
    seed: int, n: int, m: int, size: float
) -> None:
    """``_dist`` (scipy's cdist) gives the bits of ``sqrt(((a - b) ** 2).sum())``, the
    formula the estimate's reference and the pinned plans were computed with."""
    from uavhitch.planning.space import _dist

    rng = np.random.default_rng(seed)
    a = rng.uniform(-size, size, (n, 2))
    b = np.vstack([rng.uniform(-size, size, (m, 2)), a[: min(3, n)]])
    d = a[:, None, :] - b[None, :, :]
    assert np.array_equal(_dist(a, b), np.sqrt((d * d).sum(axis=2)))
