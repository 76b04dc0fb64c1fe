"""The search space's ride table and static bounds against their former construction.

The ride table is built per route from its stop pairs (arrays of ``stops²`` per route)
and the static bounds from the complete flight graph without sorting its ``I²``
entries; both must give the same arrays, bit for bit, as the former double loop and
the COO matrix of least duplicates (``tests/planning/_space_reference.py``).
"""

from __future__ import annotations

import math

import numpy as np
from _space_reference import reference_bounds, reference_rides
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.planning import SearchSpace, SpaceRoute

RIDE_FIELDS = ("ride_from", "ride_to", "ride_dt", "ride_wait", "ride_route", "ride_pos")


def _space(seed: int, n_i: int, n_routes: int, *, timetable: bool, grid: bool) -> SearchSpace:
    """Random routes over ``n_i`` interchanges; ``grid``: integer coordinates and times,
    so that equal rides (ties between routes) and co-located interchanges occur."""
    rng = np.random.default_rng(seed)
    inter = (
        rng.integers(0, 4, (n_i, 2)).astype(float) * 500.0
        if grid
        else rng.uniform(0, 5000.0, (n_i, 2))
    )
    routes = []
    for r in range(n_routes):
        k = int(rng.integers(2, n_i + 1))
        stops = rng.choice(n_i, k, replace=False)
        hops = (
            rng.integers(1, 4, k - 1).astype(float) * 60.0 if grid else rng.uniform(5, 300, k - 1)
        )
        times = np.concatenate([[0.0], np.cumsum(hops)])
        wait = None
        if timetable and rng.random() < 0.5:
            wait = rng.integers(0, 3, k).astype(float) * 30.0 if grid else rng.uniform(0, 200, k)
        routes.append(SpaceRoute(f"r{r}", tuple(int(s) for s in stops), times, wait=wait))
    return SearchSpace(
        depot_xy=rng.uniform(0, 5000.0, (2, 2)),
        package_xy=rng.uniform(0, 5000.0, (3, 2)),
        interchange_xy=inter,
        wait=(rng.integers(0, 3, n_i) * 30.0 if grid else rng.uniform(0, 200, n_i)),
        routes=tuple(routes),
        uav_speed=15.0,
        flight_budget=400.0,
    )


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_i=st.integers(2, 14),
    n_routes=st.integers(0, 9),
    timetable=st.booleans(),
    grid=st.booleans(),
)
def test_ride_table_and_bounds_equal_the_former_construction(
    seed: int, n_i: int, n_routes: int, timetable: bool, grid: bool
) -> None:
    space = _space(seed, n_i, n_routes, timetable=timetable, grid=grid)
    ref = reference_rides(space)
    for name in RIDE_FIELDS:
        ours = getattr(space, name)
        assert ours.dtype == ref[name].dtype, name
        assert np.array_equal(ours, ref[name]), name
    lb_t, lb_f = reference_bounds(space)
    assert np.array_equal(space.lb_time_ii, lb_t)
    assert np.array_equal(space.lb_flight_ii, lb_f)


def test_ties_go_to_the_first_route() -> None:
    """Two routes with the same ride between two stops: the first route's edge is kept,
    and a strictly faster later route replaces it."""
    xy = np.array([[0.0, 0.0], [1000.0, 0.0], [2000.0, 0.0]])

    def space(second_times: list[float]) -> SearchSpace:
        return SearchSpace(
            depot_xy=np.zeros((1, 2)),
            package_xy=np.zeros((0, 2)),
            interchange_xy=xy,
            wait=np.array([10.0, 10.0, 10.0]),
            routes=(
                SpaceRoute("a", (0, 1, 2), np.array([0.0, 50.0, 100.0])),
                SpaceRoute("b", (0, 2), np.array(second_times)),
            ),
            uav_speed=10.0,
            flight_budget=100.0,
        )

    tie = space([0.0, 100.0])
    pair = np.flatnonzero((tie.ride_from == 0) & (tie.ride_to == 2))
    assert tie.ride_route[pair].tolist() == [0]
    assert tie.ride_pos[pair].tolist() == [[0, 2]]
    faster = space([0.0, 99.0])
    pair = np.flatnonzero((faster.ride_from == 0) & (faster.ride_to == 2))
    assert faster.ride_route[pair].tolist() == [1]
    assert faster.ride_dt[pair].tolist() == [99.0]
    # three pairs of route a, one of them replaced: still three edges
    assert faster.ride_from.size == 3


def _reference_to_point(lb: np.ndarray, col: np.ndarray, reverse: bool) -> np.ndarray:
    """The former per-target bound: ``min(col, min_j lb[i, j] + col[j])`` over the
    all-pairs matrix (reversed: ``min_j col[j] + lb[j, i]``)."""
    if reverse:
        return np.minimum(col, (col[:, None] + lb).min(axis=0))
    return np.minimum(col, (lb + col[None, :]).min(axis=1))


def _assert_close(ours: np.ndarray, ref: np.ndarray) -> None:
    assert ours.shape == ref.shape
    assert np.array_equal(np.isinf(ours), np.isinf(ref))
    fin = np.isfinite(ref)
    assert np.allclose(ours[fin], ref[fin], rtol=1e-9, atol=1e-9)


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_i=st.integers(2, 16),
    n_routes=st.integers(0, 9),
    timetable=st.booleans(),
    grid=st.booleans(),
    fast=st.booleans(),
)
def test_per_target_bounds_equal_the_all_pairs_ones(
    seed: int, n_i: int, n_routes: int, timetable: bool, grid: bool, fast: bool
) -> None:
    """The per-target bounds (a Dijkstra over the interchanges that rides faster than
    flight join; over the ride graph's components for the flight) equal the former
    ones from the two all-pairs Dijkstras, to rounding, for every point, both ways,
    and for a goal of several points (the estimate's nearest-target flight)."""
    space = _space(seed, n_i, n_routes, timetable=timetable, grid=grid)
    if fast:  # slow UAVs: many rides beat the straight flight
        space = SearchSpace(
            depot_xy=space.depot_xy,
            package_xy=space.package_xy,
            interchange_xy=space.interchange_xy,
            wait=space.wait,
            routes=space.routes,
            uav_speed=1.0,
            flight_budget=400.0,
        )
    lb_t, lb_f = reference_bounds(space)
    for p in range(space.n_points):
        col = space.fly_pi[p]
        for reverse in (False, True):
            ht, hf = space.lb_to_point(p, reverse=reverse)
            _assert_close(ht, _reference_to_point(lb_t, col, reverse))
            _assert_close(hf, _reference_to_point(lb_f, col, reverse))
            # consistent with every flight and ride (the A* heuristic), up to rounding
            assert (ht[:, None] <= space.fly_ii + ht[None, :] + 1e-9).all()
            a, b = space.ride_from, space.ride_to
            if reverse:
                a, b = b, a
            assert (ht[a] <= space.ride_wait + space.ride_dt + ht[b] + 1e-9).all()
    # every point at once (the estimate's pruning bounds): the same, to rounding
    for reverse in (False, True):
        many = space.time_bounds_to_points(np.arange(space.n_points), reverse=reverse)
        assert many is not None
        for p in range(space.n_points):
            _assert_close(many[:, p], space.lb_to_point(p, reverse=reverse)[0])
    assert space.time_bounds_to_points(np.arange(space.n_points), max_work=0.0) is None or (
        space._bounds().t_nodes.size == 0
    )
    assert space.time_bounds_to_points(np.arange(space.n_points), max_entries=0) is None
    nearest = space.fly_pi.min(axis=0)
    for reverse in (False, True):
        _assert_close(
            space.flight_bound(nearest, reverse=reverse),
            _reference_to_point(lb_f, nearest, reverse),
        )
        _assert_close(
            space.time_bound(nearest, reverse=reverse),
            _reference_to_point(lb_t, nearest, reverse),
        )


def test_per_target_bounds_on_a_known_line() -> None:
    """Three interchanges on a line, one fast ride 0 -> 2 (60 s for 2 km, the flight
    takes 200 s at 10 m/s): the time bound from 0 to a package beside 2 takes it,
    the flight bound counts only the last hop, and the reversed bounds (from the
    package back) cannot use it."""
    space = SearchSpace(
        depot_xy=np.array([[0.0, 100.0]]),
        package_xy=np.array([[2000.0, 100.0]]),
        interchange_xy=np.array([[0.0, 0.0], [1000.0, 0.0], [2000.0, 0.0]]),
        wait=np.array([10.0, 10.0, 10.0]),
        routes=(SpaceRoute("fast", (0, 2), np.array([0.0, 50.0])),),
        uav_speed=10.0,
        flight_budget=1000.0,
    )
    g = space.package_point(0)
    ht, hf = space.lb_to_point(g)
    from_1 = math.hypot(1000.0, 100.0) / 10.0  # straight: faster than 100 s + the ride
    assert ht.tolist() == [10.0 + 50.0 + 10.0, from_1, 10.0]
    assert hf.tolist() == [10.0, from_1, 10.0]
    rt, rf = space.lb_to_point(g, reverse=True)  # from g to each interchange
    flights = space.fly_pi[g].tolist()
    assert rt.tolist() == flights
    assert rf.tolist() == flights


def _weighted_reference(space: SearchSpace, col: np.ndarray, weight: float) -> np.ndarray:
    """Least ``time + weight * flight`` to a goal by brute force: Floyd–Warshall over
    every flight (weighing ``1 + weight``) and ride, then the flight to the goal."""
    d = space.fly_ii * (1.0 + weight)
    a, b = space.ride_from, space.ride_to
    d[a, b] = np.minimum(d[a, b], space.ride_wait + space.ride_dt)
    for k in range(space.n_interchanges):
        d = np.minimum(d, d[:, k, None] + d[None, k, :])
    return np.minimum(col * (1.0 + weight), (d + col[None, :] * (1.0 + weight)).min(axis=1))


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_i=st.integers(2, 16),
    n_routes=st.integers(0, 9),
    timetable=st.booleans(),
    grid=st.booleans(),
    weight=st.sampled_from([0.0, 0.25, 1.0, 3.0]),
)
def test_weighted_time_bound_equals_brute_force(
    seed: int, n_i: int, n_routes: int, timetable: bool, grid: bool, weight: float
) -> None:
    """The Lagrangian bound of far legs: least ``time + weight * flight`` to each point,
    equal to a brute-force all-pairs construction; at weight 0 the time bound."""
    space = _space(seed, n_i, n_routes, timetable=timetable, grid=grid)
    for p in range(space.n_points):
        col = space.fly_pi[p]
        ours = space.weighted_time_bound(col, flight_weight=weight)
        _assert_close(ours, _weighted_reference(space, col, weight))
        if weight == 0.0:
            _assert_close(ours, space.time_bound(col))
