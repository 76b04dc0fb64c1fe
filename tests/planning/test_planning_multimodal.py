"""The multimodal time-dependent search against brute-force path enumeration.

The brute force enumerates every simple path of the multimodal graph with networkx
(every route's every ride edge, every flight edge, including flights that chain
through interchanges), replays it in time with its own earliest-slot rule over the
same occupied intervals (holds included), and keeps the earliest arrival within the
flight budget. Cycles never help (arriving later with more flight used is dominated,
and the earliest slot is monotone), so simple paths suffice.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from _planning_synth import random_space
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.planning import ReservationTable, SearchSpace, multimodal_search
from uavhitch.planning.search import _ride_lists
from uavhitch.planning.single_hop import single_hop_leg


def _bf_slot(ivs: list[tuple[float, float]], cap: int, t: float, w: float) -> float:
    if w <= 0:
        return t
    for c in sorted({t} | {e for _, e in ivs if e > t}):
        pts = [c] + [s for s, _ in ivs if c < s < c + w]
        if all(sum(1 for s, e in ivs if s <= x < e) < cap for x in pts):
            return c
    raise AssertionError("unreachable")


def _graph(space: SearchSpace, a: int, b: int) -> nx.MultiDiGraph:
    """Nodes: ('p', a) start point, ('p', b) end point, ('i', k) interchanges."""
    G = nx.MultiDiGraph()
    xy = {("p", a): space.points_xy[a], ("p", b): space.points_xy[b]}
    for k in range(space.n_interchanges):
        xy[("i", k)] = space.interchange_xy[k]
    for u in xy:
        for v in xy:
            if u != v and u != ("p", b) and v != ("p", a):
                G.add_edge(u, v, kind="fly", t=float(np.hypot(*(xy[u] - xy[v]))) / space.uav_speed)
    for r in space.routes:
        for x in range(len(r.stops)):
            for y in range(x + 1, len(r.stops)):
                G.add_edge(
                    ("i", r.stops[x]),
                    ("i", r.stops[y]),
                    kind="ride",
                    t=float(r.times[y] - r.times[x]),
                )
    return G


def _bf_leg(space, table, a, b, t0, budget, max_rides=None) -> list[tuple[float, float]]:
    """Every (arrival, flight) of a simple path a→b within the budget."""
    G = _graph(space, a, b)
    ivs = {k: table.intervals(k) for k in range(space.n_interchanges)}
    out = []
    for path in nx.all_simple_edge_paths(G, ("p", a), ("p", b)):
        t, f, rides = t0, 0.0, 0
        for u, _v, key in path:
            e = G.edges[u, _v, key]
            if e["kind"] == "fly":
                t += e["t"]
                f += e["t"]
            else:
                k = u[1]
                t = (
                    _bf_slot(ivs[k], space.capacity, t, float(space.wait[k]))
                    + space.wait[k]
                    + e["t"]
                )
                rides += 1
        if f <= budget + 1e-9 and (max_rides is None or rides <= max_rides):
            out.append((t, f))
    return out


def _fill(space: SearchSpace, seed: int, n: int) -> ReservationTable:
    rng = np.random.default_rng(seed)
    table = ReservationTable(space.n_interchanges, space.capacity)
    for _ in range(n):
        k = int(rng.integers(space.n_interchanges))
        s = float(rng.uniform(0, 600))
        e = s + float(space.wait[k])
        if table.count_max(k, s, e) < space.capacity:
            table.add(k, s, e)
    return table


_cases = st.tuples(
    st.integers(0, 10**6),  # seed
    st.integers(3, 5),  # interchanges
    st.integers(1, 3),  # routes
    st.sampled_from([1, 2]),  # capacity
    st.floats(60.0, 250.0),  # budget of the leg
    st.integers(0, 20),  # prefilled reservations
)


@settings(max_examples=200, deadline=None)
@given(_cases, st.sampled_from([None, 1, 0]))
def test_leg_matches_brute_force(case, max_rides) -> None:
    seed, n_i, n_r, cap, budget, n_res = case
    space = random_space(
        seed,
        n_interchanges=n_i,
        n_routes=n_r,
        n_depots=1,
        n_packages=1,
        size=5000.0,
        capacity=cap,
        budget=2 * budget,
        max_stops=4,
        vehicle=(1.0, 3.0),
    )
    table = _fill(space, seed + 1, n_res)
    t0 = float(np.random.default_rng(seed).uniform(0, 300))
    got = multimodal_search(space, 0, [[1]], t0, budget, table, max_rides=max_rides)
    arrivals = _bf_leg(space, table, 0, 1, t0, budget, max_rides)
    if not arrivals:
        assert got is None
        return
    assert got is not None
    assert got.arrival == pytest.approx(min(a for a, _ in arrivals), rel=1e-9, abs=1e-9)
    assert got.flight <= budget + 1e-9
    # the returned legs replay to the same arrival and use only free slots
    t = t0
    for leg in got.legs:
        assert leg.begin >= t - 1e-9
        if leg.kind == "ride":
            k = leg.a
            assert leg.board == pytest.approx(
                _bf_slot(table.intervals(k), cap, leg.board, float(space.wait[k]))
            )
        t = leg.end
    assert t == pytest.approx(got.arrival)
    if max_rides == 1:
        alg3 = single_hop_leg(space, 0, 1, t0, budget, table)
        assert alg3 is not None
        assert alg3[0] == pytest.approx(got.arrival, rel=1e-9, abs=1e-9)
    if max_rides == 0:
        assert got.arrival == pytest.approx(t0 + space.fly_point(0, 1))


@settings(max_examples=80, deadline=None)
@given(_cases)
def test_round_trip_two_stage_matches_brute_force(case) -> None:
    seed, n_i, n_r, cap, budget, n_res = case
    n_i = min(n_i, 4)
    space = random_space(
        seed,
        n_interchanges=n_i,
        n_routes=n_r,
        n_depots=2,
        n_packages=1,
        size=5000.0,
        capacity=cap,
        budget=2 * budget,
        mode="round_trip",
        max_stops=3,
        vehicle=(1.0, 3.0),
    )
    budget = 2 * budget
    table = _fill(space, seed + 1, n_res)
    g = 2
    got = multimodal_search(space, 0, [[g], [0, 1]], 0.0, budget, table)
    best = math.inf
    for t1, f1 in _bf_leg(space, table, 0, g, 0.0, budget):
        for d in (0, 1):
            for t2, _f2 in _bf_leg(space, table, g, d, t1, budget - f1):
                best = min(best, t2)
    if math.isinf(best):
        assert got is None
    else:
        assert got is not None
        assert got.arrival == pytest.approx(best, rel=1e-9, abs=1e-9)
        assert got.flight <= budget + 1e-9
        assert got.stage_ends[0][0] == g and got.stage_ends[-1][0] in (0, 1)


def test_hold_when_interchange_is_full() -> None:
    # one interchange on the way, one route to near the target; the slot is taken
    space = SearchSpace(
        depot_xy=[[0.0, 0.0]],
        package_xy=[[10000.0, 0.0]],
        interchange_xy=[[150.0, 0.0], [9850.0, 0.0]],
        wait=[60.0, 60.0],
        routes=[type("R", (), {"id": "r0", "stops": (0, 1), "times": np.array([0.0, 500.0])})()],
        uav_speed=15.0,
        flight_budget=100.0,
        capacity=1,
    )
    free = multimodal_search(space, 0, [[1]], 0.0, 50.0)
    assert free is not None and [leg.kind for leg in free.legs] == ["fly", "ride", "fly"]
    table = ReservationTable(2, 1)
    table.add(0, 5.0, 100.0)
    held = multimodal_search(space, 0, [[1]], 0.0, 50.0, table)
    assert held is not None
    kinds = [leg.kind for leg in held.legs]
    assert kinds == ["fly", "hold", "ride", "fly"]
    assert held.legs[1].begin == pytest.approx(10.0) and held.legs[1].end == 100.0
    assert held.arrival == pytest.approx(free.arrival + 90.0)
    assert held.occupancy == ((0, 100.0, 160.0),)
    # too little flight for anything
    assert multimodal_search(space, 0, [[1]], 0.0, 5.0, table) is None


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"start": 9}, "point indices"),
        ({"stages": [[7]]}, "point indices"),
        ({"stages": []}, "at least one stage"),
        ({"stages": [[]]}, "at least one target"),
        ({"budget": float("nan")}, "finite"),
        ({"t0": float("inf")}, "finite"),
        ({"max_rides": -1}, "max_rides"),
    ],
)
def test_search_bad_input(kwargs, match) -> None:
    from uavhitch.errors import InvalidInputError

    space = random_space(1, n_depots=1, n_packages=1)
    args = {"start": 0, "stages": [[1]], "t0": 0.0, "budget": 100.0} | kwargs
    mr = args.pop("max_rides", None)
    with pytest.raises(InvalidInputError, match=match):
        multimodal_search(
            space, args["start"], args["stages"], args["t0"], args["budget"], max_rides=mr
        )


def _former_flights_on(space: SearchSpace, u: int, reverse: bool) -> tuple[np.ndarray, np.ndarray]:
    """Every other interchange, in index order, as a flight of 0 s: no pre-cut, the
    candidates the search pushed before it cut them to the reachable boarders."""
    others = np.arange(space.n_interchanges)
    others = others[others != u] if u >= 0 else others
    return others, np.zeros(others.size)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(0, 10**6),
    st.integers(8, 40),
    st.integers(1, 12),
    st.sampled_from([1, 2]),
    st.floats(100.0, 400.0),
    st.integers(0, 40),
    st.sampled_from(["per_leg", "round_trip"]),
)
def test_fast_paths_give_the_former_paths(seed, n_i, n_r, cap, budget, n_res, mode) -> None:
    """The per-label ride loop and the flights cut to the reachable boarders give the
    paths of the generic vectorised pushes over every interchange, bit for bit."""
    from unittest import mock

    from uavhitch.planning import search

    space = random_space(
        seed,
        n_interchanges=n_i,
        n_routes=n_r,
        n_depots=2,
        n_packages=3,
        size=8000.0,
        capacity=cap,
        budget=2 * budget,
        mode=mode,
        max_stops=5,
    )
    table = _fill(space, seed + 1, n_res)
    stages = [[2], [0, 1]] if mode == "round_trip" else [[3]]
    args = (space, 0, stages, 10.0, 2 * budget if mode == "round_trip" else budget, table)
    got = multimodal_search(*args)
    with (
        mock.patch.object(search, "_flights_on", _former_flights_on),
        mock.patch.object(search, "_ride_lists", _generic_ride_lists),
    ):
        former = multimodal_search(*args)
    assert got == former


def _generic_ride_lists(space: SearchSpace):  # a search._RideLists
    """The ride lists with every interchange marked non-uniform: the generic ride pushes."""
    rl = _RIDE_LISTS(space)
    return rl._replace(uniform=[False] * len(rl.uniform))


_RIDE_LISTS = _ride_lists


@settings(max_examples=80, deadline=None)
@given(
    st.integers(0, 10**6),
    st.integers(6, 40),
    st.integers(1, 12),
    st.sampled_from([1, 2]),
    st.floats(60.0, 300.0),
    st.integers(0, 40),
)
def test_far_leg_heuristic_keeps_the_optimum(seed, n_i, n_r, cap, budget, n_res) -> None:
    """Legs longer than the straight flight allows: the search with the Lagrangian
    heuristic in (node, flight) ends at the same earliest arrival as with the static
    bound alone, within the budget."""
    from unittest import mock

    from uavhitch.planning import search

    space = random_space(
        seed,
        n_interchanges=n_i,
        n_routes=n_r,
        n_depots=1,
        n_packages=2,
        size=9000.0,
        capacity=cap,
        budget=2 * budget,
        max_stops=6,
    )
    table = _fill(space, seed + 1, n_res)
    for g in (1, 2):
        args = (space, 0, [[g]], 5.0, budget, table)
        got = multimodal_search(*args)
        with mock.patch.object(search, "_far_leg_terms", lambda *a: None):
            ref = multimodal_search(*args)
        assert (got is None) == (ref is None)
        if got is not None and ref is not None:
            assert got.arrival == pytest.approx(ref.arrival, rel=1e-12, abs=1e-9)
            assert got.flight <= search.budget_limit(budget)


def test_popped_staircase_is_pareto_dominance() -> None:
    """``_popped_at`` answers "does a label popped here before dominate (t, f)?" exactly,
    whatever the order of the pops (far legs pop in order of time + h(flight))."""
    from uavhitch.planning import search

    rng = np.random.default_rng(3)
    for _ in range(200):
        s = object.__new__(search._MultimodalSearch)
        s.stairs = {}
        kept: list[tuple[float, float]] = []
        for t, f in rng.integers(0, 6, (30, 2)).astype(float):
            want = any(kt <= t and kf <= f for kt, kf in kept)
            assert s._popped_at(0, float(t), float(f)) is want
            if not want:
                kept.append((float(t), float(f)))
        times, flights = s.stairs[0]
        assert times == sorted(times) and flights == sorted(flights, reverse=True)
