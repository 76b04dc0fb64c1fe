"""Straight subtasks in O(1): the shortcuts give the exact search's own answers.

Two shortcuts skip the search (issue 12, item 3): :func:`_straight_leg` answers one leg
whose straight flight fits the budget and beats every way with a ride, and
:func:`straight_subtasks` answers, for a whole round on arrays, the per-leg deliveries
both of whose legs are such flights. Here both are checked against the search that
they replace, on random spaces with reservations in the table, and the ``cabps``
planner (which uses the round-wide shortcut) against the general prioritized loop.
"""

from __future__ import annotations

import gc

import numpy as np
from _planning_synth import random_space, random_tours
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.planning import ReservationTable, plan_tours
from uavhitch.planning._subtask import (
    _straight_leg,
    plan_each,
    search_subtask,
    straight_subtasks,
)
from uavhitch.planning.cabps import plan_cabps
from uavhitch.planning.planner import PlannerOptions, SubtaskPath, SubtaskRequest
from uavhitch.planning.search import SearchCounters, multimodal_search

_spaces = st.fixed_dictionaries(
    {
        "seed": st.integers(0, 10**6),
        "n_interchanges": st.integers(2, 12),
        "n_routes": st.integers(1, 5),
        "n_depots": st.integers(1, 3),
        "n_packages": st.integers(1, 12),
        # from budgets that no straight leg fits to ones that every straight leg fits
        "budget": st.sampled_from([150.0, 300.0, 600.0, 1200.0]),
        "size": st.sampled_from([1500.0, 4000.0, 8000.0]),
        "capacity": st.sampled_from([1, 2]),
    }
)


def _busy_table(space, rng: np.random.Generator) -> ReservationTable:
    """A table with random reservations (the shortcuts must not depend on it)."""
    table = ReservationTable(space.n_interchanges, space.capacity)
    for _ in range(int(rng.integers(0, 4 * space.n_interchanges + 1))):
        i = int(rng.integers(space.n_interchanges))
        s = float(rng.uniform(0.0, 3000.0))
        e = s + float(rng.uniform(1.0, 400.0))
        if table.count_max(i, s, e) < table.capacity:
            table.add(i, s, e)
    return table


def _requests(space, rng: np.random.Generator, n: int) -> list[SubtaskRequest]:
    k = space.n_depots
    reqs = []
    for u in range(n):
        pkg = None if rng.random() < 0.15 else int(rng.integers(space.n_packages))
        d, d2 = int(rng.integers(k)), int(rng.integers(k))
        reqs.append(SubtaskRequest(u, d, pkg, d2, float(rng.uniform(0.0, 2000.0)), 0))
    reqs.sort(key=lambda r: (r.start, r.uav))
    return reqs


def _same(a: SubtaskPath, b: SubtaskPath) -> None:
    assert a.request == b.request
    assert (a.depot_to, a.end, a.flight, a.occupancy) == (b.depot_to, b.end, b.flight, b.occupancy)
    assert repr(a.arrive_package) == repr(b.arrive_package)
    assert a.legs == b.legs


@settings(max_examples=120, deadline=None)
@given(_spaces, st.integers(0, 10**6))
def test_straight_leg_is_the_search_answer(params, seed) -> None:
    """Wherever :func:`_straight_leg` answers, the full search (with reservations in the
    table) ends with the same single flight, bit for bit."""
    space = random_space(vehicle=(1.0, 3.0), wait=(5.0, 60.0), **params)
    rng = np.random.default_rng(seed)
    table = _busy_table(space, rng)
    answered = 0
    for _ in range(6):
        p, q = (int(x) for x in rng.integers(space.n_points, size=2))
        t0 = float(rng.uniform(0.0, 2000.0))
        budget = float(rng.choice([space.flight_budget / 2.0, space.flight_budget]))
        fast = _straight_leg(space, p, q, t0, budget)
        if fast is None:
            continue
        answered += 1
        found = multimodal_search(space, p, [[q]], t0, budget, table)
        assert found is not None
        assert found.legs == fast.legs
        assert (found.arrival, found.flight, found.occupancy) == (
            fast.arrival,
            fast.flight,
            fast.occupancy,
        )
        assert found.stage_ends == fast.stage_ends


@settings(max_examples=80, deadline=None)
@given(_spaces, st.integers(0, 10**6))
def test_ride_way_bound_is_below_every_way_with_a_ride(params, seed) -> None:
    """:meth:`SearchSpace.ride_way_bound` never exceeds the time of a way that rides:
    the search's fastest way when it takes a ride (no budget limit, busy table), and
    the weak O(1) bound never exceeds it."""
    space = random_space(vehicle=(1.5, 4.0), wait=(1.0, 30.0), **params)
    rng = np.random.default_rng(seed)
    table = _busy_table(space, rng)
    for _ in range(6):
        p, q = (int(x) for x in rng.integers(space.n_points, size=2))
        if p == q:
            continue
        bound = space.ride_way_bound(p, q)
        assert space.ride_lower_bound(p, q) <= bound
        t0 = float(rng.uniform(0.0, 2000.0))
        found = multimodal_search(space, p, [[q]], t0, 1e9, table)
        assert found is not None
        if any(leg.kind == "ride" for leg in found.legs):
            assert found.arrival - t0 >= bound * (1 - 1e-12)


@settings(max_examples=120, deadline=None)
@given(_spaces, st.integers(0, 10**6))
def test_straight_subtasks_equal_search_subtask(params, seed) -> None:
    """Every path :func:`straight_subtasks` returns is :func:`search_subtask`'s, with any
    reservations in the table, and occupies no interchange."""
    space = random_space(vehicle=(1.0, 3.0), wait=(5.0, 60.0), **params)
    rng = np.random.default_rng(seed)
    table = _busy_table(space, rng)
    reqs = _requests(space, rng, 10)
    fast = straight_subtasks(space, reqs)
    assert len(fast) == len(reqs)
    for req, path in zip(reqs, fast, strict=True):
        if path is None:
            continue
        assert req.package is not None and path.occupancy == ()
        _same(path, search_subtask(space, req, table, max_rides=None))


def test_straight_subtasks_cover_the_easy_cases() -> None:
    """Not vacuous: with a generous budget on a small map most deliveries are straight,
    with a tiny one none is (and round-trip mode is left to the search)."""
    space = random_space(5, size=1500.0, budget=1200.0, n_packages=12, wait=(60.0, 120.0))
    reqs = _requests(space, np.random.default_rng(5), 40)
    fast = straight_subtasks(space, reqs)
    deliveries = sum(r.package is not None for r in reqs)
    assert sum(p is not None for p in fast) > deliveries // 2
    assert all(p is None for p, r in zip(fast, reqs, strict=True) if r.package is None)
    tiny = random_space(5, size=1500.0, budget=1.0, n_packages=12)
    assert all(p is None for p in straight_subtasks(tiny, reqs))
    trip = random_space(5, size=1500.0, budget=1200.0, n_packages=12, mode="round_trip")
    assert all(p is None for p in straight_subtasks(trip, reqs))


@settings(max_examples=60, deadline=None)
@given(_spaces, st.integers(1, 6), st.sampled_from(["per_leg", "round_trip"]))
def test_cabps_equals_the_general_prioritized_loop(params, n_uavs, mode) -> None:
    """``plan_cabps`` (straight subtasks of a round answered at once) gives round by
    round the outcomes of the prioritized loop that searches every request."""
    space = random_space(vehicle=(1.0, 3.0), wait=(5.0, 60.0), mode=mode, **params)
    tours = random_tours(params["seed"], space, n_uavs)
    fast_table = ReservationTable(space.n_interchanges, space.capacity)
    slow_table = ReservationTable(space.n_interchanges, space.capacity)
    fast_c, slow_c = SearchCounters(), SearchCounters()
    at = {n: (rows[0][0], 0.0) for n, rows in enumerate(tours) if rows}
    for rnd in range(max((len(t) for t in tours), default=0)):
        reqs = sorted(
            (
                SubtaskRequest(n, at[n][0], None if g is None else g - space.n_depots, d2, at[n][1])
                for n, rows in enumerate(tours)
                if rnd < len(rows)
                for _, g, d2 in [rows[rnd]]
                if not (g is None and d2 == at[n][0])
            ),
            key=lambda r: (r.start, r.uav),
        )
        fast = plan_cabps(space, reqs, fast_table, options=PlannerOptions(), counters=fast_c)
        slow = plan_each(
            space,
            reqs,
            slow_table,
            lambda r: search_subtask(space, r, slow_table, max_rides=None, counters=slow_c),
        )
        for a, b in zip(fast, slow, strict=True):
            assert type(a) is type(b)
            if isinstance(a, SubtaskPath):
                _same(a, b)
                at[a.request.uav] = (a.depot_to, a.end)
            else:
                assert a.reason == b.reason  # type: ignore[union-attr]
    assert (fast_c.searches, fast_c.direct) == (slow_c.searches, slow_c.direct)


def test_planning_restores_the_garbage_collector() -> None:
    """``plan_tours`` collects garbage less often while it builds (``collect_less``)
    and leaves the collector as it found it; with the collector off, the same plan."""
    space = random_space(2, n_packages=4)
    tours = random_tours(2, space, 2)
    before = gc.get_threshold()
    first = plan_tours(space, tours).plan.to_json()
    assert gc.get_threshold() == before and gc.isenabled()
    gc.disable()
    try:
        assert plan_tours(space, tours).plan.to_json() == first
        assert not gc.isenabled()
    finally:
        gc.enable()
