"""Layer 1's passage times: against independent single-pair searches, and equal to the
former implementation (per-depot searches over the whole point set, kept in
``_estimate_reference.py``) on random instances and on the bundled city."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _estimate_reference import reference_passage_times
from _planning_synth import random_space, with_packages
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.errors import DataUnavailableError, InvalidInputError
from uavhitch.passage import PassageTimes
from uavhitch.planning import (
    SearchSpace,
    estimate_passage_times,
    multimodal_search,
    passage_times,
)
from uavhitch.planning.estimate import passage_times_for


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
    for d in range(2):
        for p in range(2, space.n_points):
            fly = space.fly_point(d, p)
            assert fly == space.fly_point(p, d)  # symmetric, bit for bit
            want = fly if fly <= 200.0 else math.inf
            assert times[d, p] == pytest.approx(want)
            assert times[p, d] == pytest.approx(want)
    # hitching never makes an estimate worse
    full = estimate_passage_times(space)
    assert (full <= times + 1e-9).all()
    assert np.isinf(times).sum() >= np.isinf(full).sum()


def test_bad_leg_budget() -> None:
    with pytest.raises(InvalidInputError, match="leg_budget"):
        estimate_passage_times(random_space(1), leg_budget=-1.0)


def _same(new: np.ndarray, old: np.ndarray) -> None:
    """Equal to 1e-9 (relative), with the same unreachable entries."""
    assert new.shape == old.shape
    fin = np.isfinite(old)
    assert np.array_equal(np.isfinite(new), fin)
    np.testing.assert_allclose(new[fin], old[fin], rtol=1e-9, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(0, 10**6),
    st.sampled_from(["per_leg", "round_trip"]),
    st.floats(60.0, 900.0),
    st.sampled_from([None, 0, 1, 2]),
    st.integers(1, 4),
    st.integers(0, 30),
    st.integers(0, 14),
    st.integers(0, 8),
)
def test_vectorised_equals_former_implementation(
    seed, mode, budget, max_rides, n_depots, n_packages, n_inter, n_routes
) -> None:
    """The label search over interchanges with the last hop as one array operation gives
    the numbers of the former per-depot searches over every point (to 1e-9)."""
    space = random_space(
        seed,
        n_interchanges=n_inter,
        n_routes=n_routes if n_inter >= 2 else 0,
        n_depots=n_depots,
        n_packages=n_packages,
        mode=mode,
        budget=budget,
        size=8000.0,
        vehicle=(0.5, 3.0),
        max_stops=8,
    )
    _same(
        estimate_passage_times(space, max_rides=max_rides),
        reference_passage_times(space, max_rides=max_rides),
    )
    leg = budget * 0.3
    _same(
        estimate_passage_times(space, leg_budget=leg, max_rides=max_rides),
        reference_passage_times(space, leg_budget=leg, max_rides=max_rides),
    )


def test_many_parcels_at_one_address_and_at_interchanges() -> None:
    """Packages sharing a position (one address, many parcels) or sitting on an
    interchange get the numbers of the former implementation and equal rows."""
    base = random_space(5, n_interchanges=10, n_routes=6, n_depots=2, n_packages=4)
    pkg = np.vstack([base.package_xy[[0, 0, 0, 1, 1]], base.interchange_xy[[2, 2, 3]]])
    space = with_packages(base, pkg)
    new = estimate_passage_times(space)
    _same(new, reference_passage_times(space))
    k = space.n_depots
    assert np.array_equal(new[:k, k], new[:k, k + 2])
    assert np.array_equal(new[k + 5, :k], new[k + 6, :k])


def test_bundled_city_equals_former_implementation() -> None:
    """On the bundled city (default network) the numbers are the former ones, bit for bit."""
    import uavhitch.scenario as scen

    try:
        net = scen.build_network("coquimbo", n_interchanges=60, n_routes=60, seed=0)
    except DataUnavailableError as exc:  # pragma: no cover
        pytest.skip(f"bundled city unavailable: {exc}")
    for mode in ("per_leg", "round_trip"):
        scenario = scen.make_scenario(
            net, n_depots=3, n_packages=60, n_uavs=5, uav=scen.UavParams(budget_mode=mode), seed=1
        )
        space = SearchSpace.from_scenario(scenario)
        assert np.array_equal(estimate_passage_times(space), reference_passage_times(space))


def test_dense_transit_on_the_bundled_city_equals_former_implementation() -> None:
    """Dense transit (400 of the 1,226 road nodes interchanges, 300 routes): the bucketed
    searches give the former per-point searches' numbers bit for bit."""
    import uavhitch.scenario as scen

    try:
        net = scen.build_network("coquimbo", n_interchanges=400, n_routes=300, seed=0)
    except DataUnavailableError as exc:  # pragma: no cover
        pytest.skip(f"bundled city unavailable: {exc}")
    scenario = scen.make_scenario(net, n_depots=2, n_packages=30, n_uavs=5, seed=2)
    space = SearchSpace.from_scenario(scenario)
    times = estimate_passage_times(space)
    assert np.array_equal(times, reference_passage_times(space))
    # rides matter here: some package is reached faster than by flying alone
    direct = estimate_passage_times(space, max_rides=0)
    assert (times < direct).any() and (times <= direct).all()


def test_blocks_and_several_budgets() -> None:
    space = random_space(11, n_interchanges=12, n_routes=6, n_depots=3, n_packages=20)
    blocks = passage_times(space)
    assert isinstance(blocks, PassageTimes)
    assert blocks.shape == (23, 23)
    assert blocks.nbytes == 8 * (9 + 2 * 60)  # no packages x packages array
    dense = estimate_passage_times(space)
    assert np.array_equal(blocks.dense(), dense)
    assert blocks[0, 5] == dense[0, 5] and blocks[5, 0] == dense[5, 0]
    assert math.isinf(blocks[4, 5]) and blocks[4, 4] == 0.0
    rows, cols = np.array([0, 4, 2]), np.array([5, 1, 4, 0])
    assert np.array_equal(blocks.take(rows, cols), dense[np.ix_(rows, cols)])
    a, b = passage_times_for(space, [250.0, 100.0])
    assert np.array_equal(a.dense(), estimate_passage_times(space, leg_budget=250.0))
    assert np.array_equal(b.dense(), estimate_passage_times(space, leg_budget=100.0))
    with pytest.raises(IndexError):
        blocks[23, 0]


def test_bad_max_rides_and_budgets() -> None:
    space = random_space(1)
    with pytest.raises(InvalidInputError, match="max_rides"):
        passage_times(space, max_rides=-1)
    with pytest.raises(InvalidInputError, match="leg budget"):
        passage_times_for(space, [])
    with pytest.raises(InvalidInputError, match="leg_budget"):
        passage_times_for(space, [math.inf])


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    n_i=st.integers(2, 30),
    n_routes=st.integers(1, 14),
    budget=st.floats(150.0, 900.0),
    co_located=st.booleans(),
    short_waits=st.booleans(),
    fast=st.booleans(),
    bounds=st.booleans(),
    defer=st.booleans(),
)
def test_bucket_search_equals_the_rounds_of_rides(
    seed, n_i, n_routes, budget, co_located, short_waits, fast, bounds, defer
) -> None:
    """The bucketed search (unlimited rides, a whole time bucket at a time, stopping at
    the last arrival) gives the arrivals of the rounds of rides bit for bit, forward and
    reversed, for two flight limits at once, to packages and to depots; with co-located
    packages, with waits short against the flights (many buckets), with vehicles faster
    than the UAV (rides shorten the static time bounds that prune labels no target can
    use) and without those bounds (``bounds=False``: the horizon alone); one start at a
    time and every start together, with the last hop in each bucket or deferred to the
    end (``defer``: every start together, no horizon, one array per interchange)."""
    from uavhitch.planning import estimate as est

    space = random_space(
        seed,
        n_interchanges=n_i,
        n_routes=n_routes,
        n_depots=3,
        n_packages=12,
        budget=budget,
        size=8000.0,
        vehicle=(3.0, 8.0) if fast else (1.0, 3.0),
        wait=(1.0, 10.0) if short_waits else (20.0, 200.0),
        max_stops=8,
    )
    if co_located:
        xy = space.package_xy.copy()
        xy[6:] = xy[:6]
        space = SearchSpace(
            depot_xy=space.depot_xy,
            package_xy=xy,
            interchange_xy=space.interchange_xy,
            wait=space.wait,
            routes=space.routes,
            uav_speed=space.uav_speed,
            flight_budget=space.flight_budget,
        )
    assert space.min_ride > 0
    limits = [est._limit(budget), est._limit(budget / 2.0)]
    starts = np.arange(space.n_depots)
    k = space.n_depots
    for points, lims in (
        (np.arange(k, space.n_points), limits),
        (np.arange(k), [est._limit(budget)]),
    ):
        tg = est._Targets(space, points, max(lims))
        for reverse in (False, True):
            if not bounds:  # as when the bounds would cost too much
                tg._cache[("lbt", reverse)] = None
            ours = est._bucket_search(space, starts, lims, None, reverse, tg, None, defer)
            theirs = est._label_search(space, starts, lims, None, reverse, tg, None)
            together = est._bucket_many(space, starts, lims, reverse, tg, None, defer)
            for a, b, c in zip(ours, theirs, together, strict=True):
                assert np.array_equal(a, b)
                assert np.array_equal(c, b)


def test_bucket_search_refuses_limited_or_instant_rides() -> None:
    from uavhitch.planning import estimate as est

    space = random_space(3)
    tg = est._Targets(space, np.arange(space.n_depots, space.n_points), 300.0)
    with pytest.raises(InvalidInputError, match="unlimited rides"):
        est._bucket_search(space, np.arange(1), [300.0], 1, False, tg, None)


def _bucket_labels(rng, n_i, n, *, ties):
    """Random labels of one time bucket (node, time, flight); ``ties``: many repeated
    times and flights, and some labels repeated exactly."""
    nodes = rng.integers(0, n_i, n)
    times = rng.uniform(500.0, 560.0, n)
    flights = rng.uniform(0.0, 250.0, n)
    if ties:
        times = np.round(times / 7.0) * 7.0
        flights = np.round(flights / 25.0) * 25.0
        j = rng.integers(0, n, max(2, n // 4))
        nodes[j[1:]], times[j[1:]], flights[j[1:]] = nodes[j[0]], times[j[0]], flights[j[0]]
    return nodes, times, flights


def _pareto(labels):
    """The labels (place, time, flight) that no other dominates (no later time, no more
    flight, less of one), each once."""
    keep = set()
    for w, t, f in labels:
        if not any(w2 == w and t2 <= t and f2 <= f and (t2, f2) != (t, f) for w2, t2, f2 in labels):
            keep.add((w, t, f))
    return keep


def _check_moves(got, passing):
    """``got`` (arrays place, time, flight) holds only moves that pass, every undominated
    one of them, and for each that passes one no worse at the same place."""
    got = list(zip(*(a.tolist() for a in got), strict=True))
    assert set(got) <= set(passing)
    assert _pareto(passing) <= set(got)
    for w, t, f in passing:
        assert any(w2 == w and t2 <= t and f2 <= f for w2, t2, f2 in got)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    n_i=st.integers(2, 40),
    reverse=st.booleans(),
    ties=st.booleans(),
    radix=st.booleans(),
)
def test_staircases_flights_on_and_rides_keep_every_move_that_can_matter(
    seed, n_i, reverse, ties, radix
) -> None:
    """The bucket's staircases (``_Stairs``: per node the labels no other of the node
    dominates, time rising and flight falling), their flights on to the boarders
    (``_Boarders.fly_on``) and their rides (``_ride_on``) against brute force over every
    label, boarder and ride: every move they return passes the search's tests with the
    same sums bit for bit, and of the moves that pass, every undominated one is
    returned and every other has one no worse at the same interchange; with caps at
    the edge of a move, ties and repeated labels; the staircases built both ways (one
    lexsort for few labels, a radix sort and the doubling scan for many)."""
    from uavhitch.planning import estimate as est

    space = random_space(seed, n_interchanges=n_i, n_routes=max(1, n_i // 2), n_depots=2)
    rng = np.random.default_rng(seed)
    limit = est._limit(space.flight_budget)
    nodes, times, flights = _bucket_labels(rng, n_i, int(rng.integers(1, 120)), ties=ties)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(est, "_FEW", 0 if radix else 10**9)
        stairs = est._Stairs(nodes, times, flights)
    kept = list(
        zip(stairs.nodes.tolist(), stairs.times.tolist(), stairs.flights.tolist(), strict=True)
    )
    labels = list(zip(nodes.tolist(), times.tolist(), flights.tolist(), strict=True))
    assert set(kept) <= set(labels) and _pareto(labels) <= set(kept)
    for u, t, f in labels:
        assert any(u2 == u and t2 <= t and f2 <= f for u2, t2, f2 in kept)
    for g in range(stairs.first.size):
        a, z = int(stairs.first[g]), int(stairs.end[g])
        assert (stairs.nodes[a:z] == stairs.node[g]).all()
        assert (np.diff(stairs.times[a:z]) >= 0).all() and (np.diff(stairs.flights[a:z]) < 0).all()
    assert np.unique(stairs.node).size == stairs.node.size
    minf = rng.uniform(50.0, limit, n_i)
    minf[rng.random(n_i) < 0.3] = math.inf
    hfl = rng.uniform(0.0, 300.0, n_i)
    hfl[rng.random(n_i) < 0.1] = math.inf
    need = rng.uniform(500.0, 2500.0, n_i)
    need[rng.random(n_i) < 0.2] = -math.inf
    e_start = space.rev_start if reverse else space.ride_start
    board = est._Boarders(space, np.flatnonzero(e_start[1:] > e_start[:-1]))
    if kept and board.nodes.size:  # a flight that lands exactly on a cap
        u, t, f = kept[0]
        w = int(board.nodes[int(rng.integers(0, board.nodes.size))])
        if w != u:
            minf[w] = f + space.fly_ii[u, w]
    passing = []
    for u, t, f in kept:
        for w in board.nodes.tolist():
            if w == u:
                continue
            x = space.fly_ii[u, w]
            ff, ft = f + x, t + x
            if ff < minf[w] and ff + hfl[w] <= limit and ft < need[w]:
                passing.append((w, ft, ff))
    _check_moves(board.fly_on(stairs, limit, minf, hfl, need), passing)
    if reverse:
        edges = (space.rev_start, space.rev_to, space.rev_cost, None)
    else:
        edges = (space.ride_start, space.ride_to, space.ride_wait, space.ride_dt)
    for g in range(stairs.first.size):  # rides whose leanest label passes just so
        u, f = int(stairs.node[g]), float(stairs.flights[stairs.end[g] - 1])
        if edges[0][u + 1] > edges[0][u]:
            v = int(edges[1][edges[0][u]])
            if rng.random() < 0.5:
                minf[v], hfl[v] = np.nextafter(f, math.inf), 0.0
            else:
                minf[v], hfl[v] = math.inf, limit - f
    passing = []
    for u, t, f in kept:
        for e in range(int(edges[0][u]), int(edges[0][u + 1])):
            v = int(edges[1][e])
            ts = t + edges[2][e] if reverse else (t + edges[2][e]) + edges[3][e]
            if f + hfl[v] <= limit and ts < need[v] and f < minf[v]:
                passing.append((v, ts, f))
    _check_moves(est._ride_on(stairs, edges, limit, minf, hfl, need), passing)


def test_least_before_each_in_its_run() -> None:
    from uavhitch.planning import estimate as est

    rng = np.random.default_rng(3)
    for n in (0, 1, 2, 7, 300):
        nodes = np.sort(rng.integers(0, max(1, n // 40), n))
        values = rng.uniform(0, 10, n)
        values[rng.random(n) < 0.2] = math.inf
        want = np.full(n, math.inf)
        for i in range(n):
            prior = [values[j] for j in range(i) if nodes[j] == nodes[i]]
            if prior:
                want[i] = min(prior)
        assert np.array_equal(est._least_before(nodes, values), want)


def _edge_space(seed: int, n_inter: int, n_routes: int, n_depots: int, n_packages: int):
    """A random space whose packages include the edge cases of the last hop: parcels on
    a depot, many on one address, on an interchange, and beyond any flight."""
    base = random_space(
        seed,
        n_interchanges=n_inter,
        n_routes=n_routes if n_inter >= 2 else 0,
        n_depots=n_depots,
        n_packages=n_packages,
        size=8000.0,
        vehicle=(0.5, 3.0),
        wait=(5.0, 120.0),
        max_stops=8,
    )
    rng = np.random.default_rng(seed)
    pkg = base.package_xy.copy()
    m = pkg.shape[0]
    if m:
        pkg[rng.random(m) < 0.15] = base.depot_xy[0]  # on a depot node
        many = rng.random(m) < 0.3
        pkg[many] = pkg[int(np.flatnonzero(many)[0])] if many.any() else pkg[many]
        far = rng.random(m) < 0.1
        pkg[far] = 10.0 * 8000.0 + rng.uniform(0, 100.0, (int(far.sum()), 2))  # unreachable
        if n_inter:
            on = rng.random(m) < 0.15
            pkg[on] = base.interchange_xy[rng.integers(0, n_inter, int(on.sum()))]
    return with_packages(base, pkg)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    n_inter=st.integers(0, 24),
    n_routes=st.integers(0, 10),
    n_depots=st.integers(1, 6),
    n_packages=st.integers(0, 40),
    leg=st.sampled_from([None, 0.3]),
)
def test_small_transit_fast_path_equals_the_general_search_and_the_former(
    seed, n_inter, n_routes, n_depots, n_packages, leg
) -> None:
    """Small transit networks take the fast path (every depot searched together, the
    last hop deferred to one array per interchange): its numbers equal those of the
    general bucketed search (a depot at a time, the last hop in each bucket, the
    horizon) bit for bit and the former per-depot searches over every point to 1e-9;
    with no interchanges or no routes, parcels on depot nodes, many on one address, on
    interchanges and unreachable ones."""
    from uavhitch.planning import estimate as est

    space = _edge_space(seed, n_inter, n_routes, n_depots, n_packages)
    assert est._defers(space)
    budget = None if leg is None else leg * space.flight_budget
    fast = estimate_passage_times(space, leg_budget=budget)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(est, "_DEFER_INTERCHANGES", -1)
        assert not est._defers(space)
        general = estimate_passage_times(space, leg_budget=budget)
    assert np.array_equal(fast, general)
    _same(fast, reference_passage_times(space, leg_budget=budget))


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    n_i=st.integers(2, 12),
    n_starts=st.integers(1, 4),
    n_arrivals=st.integers(0, 60),
    ties=st.booleans(),
)
def test_deferred_last_hop_against_brute_force(seed, n_i, n_starts, n_arrivals, ties) -> None:
    """``_hop_all`` (every ride arrival of a search to every target in range, one array per
    interchange) against brute force over every (arrival, target) pair with the same sums:
    ``min(best, time + x)`` where ``flight + x <= lim``; staircases per node as the
    search keeps them (time rising, flight falling), flights at the edge of the limit,
    co-located targets; the same as ``_hop_beyond`` (the hop within the buckets)."""
    from uavhitch.planning import estimate as est

    space = random_space(seed, n_interchanges=n_i, n_routes=1, n_depots=1, n_packages=25)
    rng = np.random.default_rng(seed)
    lim = est._limit(space.flight_budget / 2.0)
    points = np.arange(space.n_depots, space.n_points)
    tg = est._Targets(space, points, lim)
    nodes = rng.integers(0, n_starts * n_i, n_arrivals)
    times = rng.uniform(0.0, 900.0, n_arrivals)
    flights = rng.uniform(0.0, lim * 1.1, n_arrivals)
    if ties:
        times = np.round(times / 50.0) * 50.0
        flights = np.round(flights / 40.0) * 40.0
    # some flights that reach a target exactly at the limit
    for a in range(0, n_arrivals, 2):
        u = int(nodes[a] % n_i)
        lo, hi = int(tg.start[u]), int(tg.start[u + 1])
        if hi > lo:  # and a few ulps either side (where the sorted keys round coarser)
            x = tg.fly[int(rng.integers(lo, hi))]
            flights[a] = max(0.0, (lim - x) + int(rng.integers(-20, 21)) * np.spacing(lim))
    stairs = est._Stairs(nodes, times, flights)
    n_t = points.size
    best = np.where(
        rng.random((n_starts, n_t)) < 0.5, rng.uniform(0, 1500.0, (n_starts, n_t)), math.inf
    )
    want = best.copy()
    fly = space.fly_pi[points]  # (targets, interchanges)
    for c, t, f in zip(
        stairs.nodes.tolist(), stairs.times.tolist(), stairs.flights.tolist(), strict=True
    ):
        j, u = divmod(c, n_i)
        for q in range(n_t):
            x = fly[q, u]
            if x <= lim and f + x <= lim:
                want[j, q] = min(want[j, q], t + x)
    got = best.copy()
    est._hop_all(tg, stairs.nodes, stairs.times, stairs.flights, lim, got, n_i)
    assert np.array_equal(got, want)
    prev = np.full(stairs.nodes.size, math.inf)
    same = stairs.nodes[1:] == stairs.nodes[:-1]
    prev[1:][same] = stairs.flights[:-1][same]
    beyond = best.copy()
    est._hop_beyond(
        tg, stairs.nodes, stairs.times, stairs.flights, prev, lim, beyond.reshape(-1), n_i
    )
    assert np.array_equal(beyond, want)
