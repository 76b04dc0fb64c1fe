"""``uavhitch.rides`` and the ride stage of :func:`uavhitch.feedback.improve_plan`."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uavhitch.errors import InvalidInputError
from uavhitch.feedback import improve_plan
from uavhitch.planning import (
    PlannerOptions,
    SearchCounters,
    SearchSpace,
    SpaceRoute,
    SubtaskFailure,
    passage_times,
    plan_tours,
    resolve_planner,
)
from uavhitch.planning.reservations import ReservationTable
from uavhitch.rides import RideSchedule, schedule_rides
from uavhitch.rides_cp import optimise_rides
from uavhitch.verify import verify_plan

sys.path.insert(0, str(Path(__file__).parent / "planning"))
from _planning_synth import assert_never_worse, improved_twice

CABPS = resolve_planner("cabps")
V = 15.0
W = 60.0


def two_corridors() -> SearchSpace:
    """Depot d0 at the origin; two corridors east, W = 60 s everywhere, capacity 1.

    * i0 (100 m from d0) <-> i1 (10,000, -1,000), 200 s each way;
    * i2 (1,800 m from d0) <-> i3 (10,000, 1,500), 200 s each way.

    g0 = B at (10,000, 1,000): 2,000 m from i1, 500 m from i3 (either corridor; i0's is
    13.3 s faster each way). g1 = A at (10,000, -3,000): 2,000 m from i1, 4,500 m from
    i3 (only i0/i1: the other corridor needs 120 + 300 s of flight on a leg of at most
    300 s). g2, g3: 1,500 m from d0, flown. A leg flies at most 300 s (4,500 m).
    """
    return SearchSpace(
        depot_xy=np.array([[0.0, 0.0]]),
        package_xy=np.array(
            [[10_000.0, 1_000.0], [10_000.0, -3_000.0], [0.0, 1_500.0], [0.0, -1_500.0]]
        ),
        interchange_xy=np.array(
            [[100.0, 0.0], [10_000.0, -1_000.0], [0.0, 1_800.0], [10_000.0, 1_500.0]]
        ),
        wait=np.full(4, W),
        routes=(
            SpaceRoute("a", (0, 1), np.array([0.0, 200.0])),
            SpaceRoute("a-back", (1, 0), np.array([0.0, 200.0])),
            SpaceRoute("b", (2, 3), np.array([0.0, 200.0])),
            SpaceRoute("b-back", (3, 2), np.array([0.0, 200.0])),
        ),
        uav_speed=V,
        flight_budget=600.0,
        budget_mode="per_leg",
        capacity=1,
        n_uavs=3,
    )


#: B (u0) before A (u1) in round 0 (same start, lower UAV), the flown ones on u2.
TOURS = [[(0, 1, 0)], [(0, 2, 0)], [(0, 3, 0), (0, 4, 0)]]

#: The optimum: B flies the second corridor both ways, 120 + W + 200 + 33.3 s out and
#: as much back (see the proof in the test).
OPTIMUM = 2 * (1_800 / V + W + 200.0 + 500 / V)


def assert_replannable(space: SearchSpace, schedule: RideSchedule) -> None:
    """``schedule``'s paths are conflict-free on a strict reservation table, and the
    planner, given the others' paths, finds each again or one that ends no later (the
    ride stage re-plans every ride UAV against the others)."""
    table = ReservationTable(space.n_interchanges, space.capacity)
    for p in schedule.paths:  # strict: raises on any overlap at an interchange
        table.add_all(p.occupancy)
    for a, p in enumerate(schedule.paths):
        others = ReservationTable(space.n_interchanges, space.capacity)
        for q in schedule.paths[:a] + schedule.paths[a + 1 :]:
            others.add_all(q.occupancy)
        (again,) = CABPS(
            space, [p.request], others, options=PlannerOptions(), counters=SearchCounters()
        )
        assert not isinstance(again, SubtaskFailure)
        assert again.end <= p.end + 1e-9


def test_the_stage_reaches_the_proven_optimum_that_greedy_misses() -> None:
    """Algorithm 1 plans B first: B takes i0 (13.3 s faster), A holds W behind it and
    ends at 860 s. The optimum is 826.7 s, and no plan does better:

    * A must board at i0 going out and at i1 coming back (its only ways), 800 s alone.
    * B through i0 going out: both occupy i0 for W from 6.7 s at the earliest, so the
      second boards at 66.7 s or later and ends at 66.7 + 793.3 = 860 s or later.
    * B out through i2, back through i1: B reaches i1 at 546.7 s at the earliest, A at
      533.3 s; whoever boards second ends at 593.3 + 266.7 = 860 s or later.
    * B both ways through the second corridor: B alone takes 826.7 s (= OPTIMUM).
    """
    space = two_corridors()
    times = passage_times(space)
    first = plan_tours(space, TOURS, planner=CABPS)
    assert verify_plan(first.plan) == []
    assert first.plan.metrics["makespan"] == pytest.approx(860.0)

    best, report = improve_plan(space, TOURS, first, times, planner=CABPS, rounds=2)

    assert verify_plan(best.plan) == []
    assert best.plan.delivered == 4
    assert best.plan.metrics["makespan"] == pytest.approx(OPTIMUM)
    assert report.rides is not None and report.rides.status == "applied"
    assert report.rides.ride_packages == 2
    assert report.rides.ride_makespan_first == pytest.approx(860.0)
    assert report.rides.ride_makespan == pytest.approx(OPTIMUM)
    assert report.rides.stopped == "iterations"  # 2 rounds: 160, fewer than the stall limit
    d = report.to_dict()["rides"]
    assert isinstance(d, dict) and d["status"] == "applied"
    # B rides the second corridor both ways
    (b,) = [s for u in best.plan.uavs for s in u.subtasks if s.package == "g0"]
    assert [leg.route for leg in b.legs if leg.kind == "ride"] == ["b", "b-back"]


def test_schedule_rides_alone_is_conflict_free_deterministic_and_optimal() -> None:
    space = two_corridors()
    times = passage_times(space)
    one = schedule_rides(space, [0, 1], times, planner=CABPS, iterations=30)
    two = schedule_rides(space, [0, 1], times, planner=CABPS, iterations=30)
    assert one is not None and two is not None
    assert one.first_makespan == pytest.approx(860.0)
    assert one.makespan == pytest.approx(OPTIMUM)
    assert one.accepted >= 1 and one.iterations == 30
    assert [p.legs for p in one.paths] == [p.legs for p in two.paths]
    table = ReservationTable(space.n_interchanges, space.capacity)
    for p in one.paths:  # strict: raises on any overlap at an interchange
        table.add_all(p.occupancy)
    assert [p.request.package for p in one.paths] == [0, 1]
    assert all(p.request.start == 0.0 for p in one.paths)
    assert one.stopped == "iterations"
    # nothing beats the optimum: the search stalls and stops
    stalled = schedule_rides(space, [0, 1], times, planner=CABPS, iterations=1000, stall=20)
    assert stalled is not None and stalled.stopped == "stalled"
    assert stalled.makespan == pytest.approx(OPTIMUM)
    assert stalled.iterations < 1000


def test_the_exact_model_reaches_the_proven_optimum_from_the_construction() -> None:
    """No LNS iteration: the greedy construction ends at 860 s; CP-SAT over the
    candidate ways finds the optimum 826.7 s (B through the second corridor both ways)
    and proves it optimal over those ways; the paths are conflict-free, the same twice,
    and no more flight than their ways (each leg within T̄/2)."""
    space = two_corridors()
    times = passage_times(space)
    greedy = schedule_rides(space, [0, 1], times, planner=CABPS, iterations=0)
    assert greedy is not None and greedy.makespan == pytest.approx(860.0)
    one, report = optimise_rides(space, greedy, times, planner=CABPS, effort=1.0)
    two, _ = optimise_rides(space, greedy, times, planner=CABPS, effort=1.0)
    assert report.status == "improved" and report.solver_status == "OPTIMAL"
    assert one.makespan == pytest.approx(OPTIMUM)
    assert report.makespan_before == pytest.approx(860.0)
    assert report.makespan_after == pytest.approx(OPTIMUM)
    # the rounded-up model's optimum: at most a second per rounded number above it
    assert OPTIMUM <= report.model_bound <= OPTIMUM + 6
    assert [p.legs for p in one.paths] == [p.legs for p in two.paths]
    assert_replannable(space, one)
    b = one.paths[0]
    assert [leg.route for leg in b.legs if leg.kind == "ride"] == [2, 3]
    assert b.flight <= space.flight_budget + 1e-9
    # from the optimum, nothing strictly better: the schedule comes back as it was
    same, again = optimise_rides(space, one, times, planner=CABPS, effort=1.0)
    assert same is one and again.status == "no better"
    # in the ride stage: the plan verifies and ends at the optimum
    first = plan_tours(space, TOURS, planner=CABPS)
    best, rep = improve_plan(space, TOURS, first, times, planner=CABPS, rounds=1, ride_cp=1.0)
    assert verify_plan(best.plan) == []
    assert best.plan.metrics["makespan"] == pytest.approx(OPTIMUM)
    assert rep.rides is not None and rep.rides.cp is not None
    assert rep.to_dict()["rides"]["cp"]["ways"] == rep.rides.cp["ways"]  # type: ignore[index]
    with pytest.raises(InvalidInputError, match="ride_cp"):
        improve_plan(space, TOURS, first, times, planner=CABPS, rounds=1, ride_cp=-1.0)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10_000),
    n_packages=st.integers(3, 10),
    n_uavs=st.integers(3, 8),
    capacity=st.sampled_from([1, 1, 2]),
    mode=st.sampled_from(["per_leg", "round_trip"]),
    cp_lns=st.sampled_from([(0.5, 0.0), (0.5, 0.3), (0.0, 0.3)]),
)
def test_the_exact_model_never_worsens_and_is_deterministic(
    seed: int, n_packages: int, n_uavs: int, capacity: int, mode: str, cp_lns
) -> None:
    """With the exact-model search on (CP-SAT's, the LNS around it, or both): never
    later, verifies, the same bytes twice; its schedule never ends after the LNS's."""
    space, first, best, report, again = improved_twice(
        seed,
        n_packages=n_packages,
        n_uavs=n_uavs,
        capacity=capacity,
        mode=mode,
        planner="cabps",
        rounds=1,
        ride_cp=cp_lns[0],
        ride_lns=cp_lns[1],
    )
    assert_never_worse(space, first, best, again)
    assert report.rides is not None
    cp = report.rides.cp
    if cp is not None:
        assert cp["status"] in {"improved", "no better", "skipped"}
        after, before = cp["makespan_after_s"], cp["makespan_before_s"]
        assert isinstance(after, float) and isinstance(before, float)
        assert after <= before + 1e-9
        if cp["status"] == "improved":
            assert after < before


def test_the_stage_is_skipped_without_spare_uavs_or_rides() -> None:
    space = two_corridors()
    times = passage_times(space)
    # two UAVs, two ride packages: no UAV left for the flown ones
    tours = [[(0, 1, 0), (0, 3, 0)], [(0, 2, 0), (0, 4, 0)]]
    first = plan_tours(space, tours, planner=CABPS)
    _, report = improve_plan(space, tours, first, times, planner=CABPS, rounds=1)
    assert report.rides is not None and report.rides.status == "skipped"
    assert "2 ride packages for 2 UAVs" in report.rides.reason
    # direct flight: nothing rides
    direct = resolve_planner("direct")
    first = plan_tours(space, [[(0, 3, 0)], [(0, 4, 0)], []], planner=direct)
    _, report = improve_plan(space, [[(0, 3, 0)], [(0, 4, 0)], []], first, times, planner=direct)
    assert report.rides is not None and report.rides.status == "skipped"
    # no rounds: no stage
    first = plan_tours(space, TOURS, planner=CABPS)
    same, report = improve_plan(space, TOURS, first, times, planner=CABPS, rounds=0)
    assert same is first and report.rides is None


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10_000),
    n_packages=st.integers(3, 10),
    n_uavs=st.integers(3, 8),
    capacity=st.sampled_from([1, 1, 2]),
    mode=st.sampled_from(["per_leg", "round_trip"]),
    planner=st.sampled_from(["cabps", "cabps", "single_hop", "direct"]),
)
def test_the_stage_never_worsens_and_is_deterministic(
    seed: int, n_packages: int, n_uavs: int, capacity: int, mode: str, planner: str
) -> None:
    """With spare UAVs (the stage runs): never later, never fewer packages, verifies,
    the same bytes twice."""
    space, first, best, report, again = improved_twice(
        seed,
        n_packages=n_packages,
        n_uavs=n_uavs,
        capacity=capacity,
        mode=mode,
        planner=planner,
        rounds=2,
    )
    assert_never_worse(space, first, best, again)
    m0 = first.plan.metrics["makespan"]
    assert report.rides is not None
    assert report.rides.status in {"applied", "not better", "skipped"}
    if report.rides.status == "applied":
        assert report.rides.makespan_after <= m0 + 1e-9
    if planner == "direct":
        assert report.rides.status == "skipped"


def test_solve_and_the_cli_report_the_stage(tmp_path: Path, capsys) -> None:
    import json

    import uavhitch as uh
    from uavhitch.cli import main

    net = uh.build_network("coquimbo", n_interchanges=20, n_routes=10, seed=1)
    scenario = uh.make_scenario(net, n_depots=2, n_packages=14, n_uavs=6, seed=2)
    sol = uh.solve(scenario, improve_rounds=2)
    assert sol.feedback is not None and sol.feedback.rides is not None
    rides = sol.to_dict()["feedback"]["rides"]
    assert rides["status"] == "applied"  # 2 ride packages, 6 UAVs
    plain = uh.solve(scenario)
    assert rides["makespan_before_s"] == plain.plan.metrics["makespan"]
    assert sol.plan.metrics["makespan"] <= rides["makespan_after_s"] + 1e-9
    assert rides["makespan_after_s"] < rides["makespan_before_s"]
    assert rides["ride_packages"] == sol.feedback.rides.ride_packages
    assert "  rides     " in sol.summary()
    assert verify_plan(sol.plan) == []
    out = tmp_path / "plan.json"
    args = ["plan", "--packages", "20", "--uavs", "12", "--out", str(out), "--json"]
    assert main([*args, "--improve-rounds", "1"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["violations"] == []
    assert report["feedback"]["rides"]["status"] in {"applied", "not better", "skipped"}
    # the LNS around the exact model, through solve() and the command line
    lns = uh.solve(scenario, improve_rounds=2, improve_ride_lns=0.3)
    assert lns.feedback is not None and lns.feedback.rides is not None
    cp = lns.to_dict()["feedback"]["rides"]["cp"]
    assert cp is not None and cp["lns_steps"] >= 1
    assert lns.plan.metrics["makespan"] <= plain.plan.metrics["makespan"] + 1e-9
    assert verify_plan(lns.plan) == []
    assert main([*args, "--improve-rounds", "1", "--improve-ride-lns", "0.3"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["violations"] == []


def test_the_lns_reaches_the_proven_optimum_from_the_construction() -> None:
    """The large-neighbourhood search around the model alone (no whole-model solve):
    from the greedy construction (860 s) to the optimum (826.7 s), conflict-free, the
    same twice; in the ride stage the plan verifies at the optimum."""
    space = two_corridors()
    times = passage_times(space)
    greedy = schedule_rides(space, [0, 1], times, planner=CABPS, iterations=0)
    assert greedy is not None and greedy.makespan == pytest.approx(860.0)
    one, report = optimise_rides(space, greedy, times, planner=CABPS, effort=0.0, lns=0.5)
    two, _ = optimise_rides(space, greedy, times, planner=CABPS, effort=0.0, lns=0.5)
    assert report.status == "improved" and report.solver_status == ""
    assert one.makespan == pytest.approx(OPTIMUM)
    assert report.lns_steps >= 1 and report.lns_kept >= 1
    # the construction on the model's integer seconds (each number rounded up)
    assert 860.0 <= report.lns_before <= 860.0 + 6
    assert 0 < report.deterministic_time <= 0.5 + 1e-6
    assert report.lns_steps == 1  # two packages: the step frees both, solved optimally
    assert [p.legs for p in one.paths] == [p.legs for p in two.paths]
    d = report.to_dict()
    assert d["lns_steps"] == report.lns_steps and d["lns_before_s"] == report.lns_before
    table = ReservationTable(space.n_interchanges, space.capacity)
    for p in one.paths:  # strict: raises on any overlap at an interchange
        table.add_all(p.occupancy)
    # without it, the report has no LNS keys (the JSON of --improve-ride-cp unchanged)
    _, plain = optimise_rides(space, greedy, times, planner=CABPS, effort=1.0)
    assert "lns_steps" not in plain.to_dict()
    first = plan_tours(space, TOURS, planner=CABPS)
    best, rep = improve_plan(space, TOURS, first, times, planner=CABPS, rounds=1, ride_lns=0.5)
    assert verify_plan(best.plan) == []
    assert best.plan.metrics["makespan"] == pytest.approx(OPTIMUM)
    assert rep.rides is not None and rep.rides.cp is not None
    assert rep.rides.cp["lns_steps"] == report.lns_steps  # type: ignore[index]
    with pytest.raises(InvalidInputError, match="ride_lns"):
        improve_plan(space, TOURS, first, times, planner=CABPS, rounds=1, ride_lns=-1.0)


def _random_job_shop(seed: int, n: int, n_ways: int, n_inter: int, max_boards: int = 2):
    """Random integer ways: per package 1-2 stages, per stage 1-``n_ways`` ways of
    0-``max_boards`` boardings (occupancy 1-6 s, lags 0-5 s, tails 0-5 s) at
    ``n_inter`` interchanges."""
    rng = np.random.default_rng(seed)
    data = []
    for _ in range(n):
        pk = []
        for _ in range(int(rng.integers(1, 3))):
            ws = []
            for _ in range(int(rng.integers(1, n_ways + 1))):
                bs = tuple(
                    (int(rng.integers(n_inter)), int(rng.integers(1, 7)), int(rng.integers(6)))
                    for _ in range(int(rng.integers(0, max_boards + 1)))
                )
                ws.append((bs, int(rng.integers(6))))
            pk.append(ws)
        data.append(pk)
    return data


def _serial(data, sel, order):
    """The semi-active schedule of ways ``sel`` with the boardings ``(a, s, k)`` taken in
    ``order`` (each package's in its chain's order): each at the earliest time after its
    lag and after every earlier one at its interchange has ended; its boarding times."""
    boards = [[[0] * len(ws[sel[a][s]][0]) for s, ws in enumerate(pk)] for a, pk in enumerate(data)]
    last: dict[int, list[tuple[int, int]]] = {}
    for a, s, k in order:
        bs = data[a][s][sel[a][s]][0]
        i, occ, lag = bs[k]
        if k:
            prev = boards[a][s][k - 1]
        else:
            prev = 0
            for s0 in range(s):
                b0, t0 = data[a][s0][sel[a][s0]]
                prev = (boards[a][s0][-1] if b0 else prev) + t0
        t = prev + lag
        busy = last.setdefault(i, [])
        t = max([t, *(e for _, e in busy)])
        busy.append((t, t + occ))
        boards[a][s][k] = t
    return boards


def _in_order(data):
    """Every boarding of the ways 0, package after package."""
    return [
        (a, s, k)
        for a, pk in enumerate(data)
        for s, ws in enumerate(pk)
        for k in range(len(ws[0][0]))
    ]


def _check_int(data, sel, boards, capacity: int) -> None:
    """Independent checker of an integer schedule: lags, stage order, and at most
    ``capacity`` occupancies at once at each interchange."""
    events: dict[int, list[tuple[int, int]]] = {}
    for a, pk in enumerate(data):
        end = 0
        for s, ws in enumerate(pk):
            bs, tail = ws[sel[a][s]]
            assert len(boards[a][s]) == len(bs)
            prev = end
            for k, (i, occ, lag) in enumerate(bs):
                t = boards[a][s][k]
                assert t >= prev + lag
                events.setdefault(i, []).extend([(t, 1), (t + occ, -1)])
                prev = t
            end = prev + tail
    for ev in events.values():
        load = 0
        for _, d in sorted(ev, key=lambda e: (e[0], e[1])):
            load += d
            assert load <= capacity


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n=st.integers(1, 3))
def test_the_lns_finds_the_brute_force_optimum_on_tiny_job_shops(seed: int, n: int) -> None:
    """At most four packages: every step frees them all, so the search is exact; its
    latest end equals the best semi-active schedule over every choice of ways and every
    order of the boardings (capacity 1), found by enumeration."""
    import itertools

    from uavhitch.rides_cp import _int_ends, _lns

    data = _random_job_shop(seed, n, n_ways=2, n_inter=2, max_boards=1)

    def interleavings(chains):
        # every merge of the chains, each kept in its order
        if not any(chains):
            yield ()
            return
        for c, chain in enumerate(chains):
            if chain:
                rest = [*chains[:c], chain[1:], *chains[c + 1 :]]
                for tail in interleavings(rest):
                    yield (chain[0], *tail)

    choices = [list(itertools.product(*[range(len(ws)) for ws in pk])) for pk in data]
    best = None
    for combo in itertools.product(*choices):
        sel = [list(c) for c in combo]
        chains = [
            [(a, s, k) for s, ws in enumerate(pk) for k in range(len(ws[sel[a][s]][0]))]
            for a, pk in enumerate(data)
        ]
        for order in interleavings(chains):
            ends = _int_ends(data, sel, _serial(data, sel, order))
            if best is None or max(ends) < best:
                best = max(ends)
    start = [[0] * len(pk) for pk in data]
    boards = _serial(data, start, _in_order(data))
    _check_int(data, start, boards, 1)
    sel, got, steps, kept, spent = _lns(data, 1, start, boards, effort=0.5, seed=0)
    _check_int(data, sel, got, 1)
    assert max(_int_ends(data, sel, got)) == best
    assert steps >= 1 and 0 <= kept <= steps and spent <= 0.5 + 1e-6


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n=st.integers(5, 12), capacity=st.sampled_from([1, 2]))
def test_the_lns_is_valid_never_worse_and_deterministic(seed: int, n: int, capacity: int) -> None:
    """More packages than a step frees: the schedule stays valid (independent checker),
    never ends later in (latest end, sum of ends), and is the same twice."""
    from uavhitch.rides_cp import _int_ends, _lns

    data = _random_job_shop(seed, n, n_ways=3, n_inter=3)
    start = [[0] * len(pk) for pk in data]
    boards = _serial(data, start, _in_order(data))  # capacity 1's: valid for 2 as well
    ends = _int_ends(data, start, boards)
    one = _lns(data, capacity, start, boards, effort=0.6, seed=seed, stall_limit=10)
    two = _lns(data, capacity, start, boards, effort=0.6, seed=seed, stall_limit=10)
    assert one == two
    sel, got = one[0], one[1]
    _check_int(data, sel, got, capacity)
    new = _int_ends(data, sel, got)
    assert (max(new), sum(new)) <= (max(ends), sum(ends))
    assert one[2] >= 1 and one[3] <= one[2]


def three_corridors() -> SearchSpace:
    """Depot d0 at the origin; three corridors east (entry e_j near d0, exit x_j near
    x = 10,000), 200 s each way, W = 60 s everywhere, capacity 1, legs of 300 s.

    * g0 = A at (10,000, 4,500): only corridor 0 (e0, x0) fits its legs;
    * g1 = C at (10,000, -4,700): only corridor 1 (e1, x1);
    * g2 = B at (14,000, 0): any corridor; per leg 275.4 s of flight through 0, 290.7 s
      through 1, 295 s through 2.
    """
    entries = [[100.0, 0.0], [0.0, 300.0], [0.0, -150.0]]
    exits = [[10_000.0, 500.0], [10_000.0, -700.0], [9_725.0, 0.0]]
    routes = []
    for j in range(3):
        e, x = 2 * j, 2 * j + 1
        routes.append(SpaceRoute(f"c{j}", (e, x), np.array([0.0, 200.0])))
        routes.append(SpaceRoute(f"c{j}-back", (x, e), np.array([0.0, 200.0])))
    xy = [p for j in range(3) for p in (entries[j], exits[j])]
    return SearchSpace(
        depot_xy=np.array([[0.0, 0.0]]),
        package_xy=np.array([[10_000.0, 4_500.0], [10_000.0, -4_700.0], [14_000.0, 0.0]]),
        interchange_xy=np.array(xy),
        wait=np.full(6, W),
        routes=tuple(routes),
        uav_speed=V,
        flight_budget=600.0,
        budget_mode="per_leg",
        capacity=1,
        n_uavs=4,
    )


def test_every_interchange_finds_the_corridor_no_planner_way_uses() -> None:
    """B's fastest way rides corridor 0 (A's only one), and with its interchanges barred
    in turn corridor 1 (C's only one); corridor 2, 9.6 s slower per leg than corridor 0,
    is no candidate of the planner's ways. Every schedule over those candidates ends at
    1,126.7 s or later (B shares an entry with A or C, both there at once from d0: one
    of them boards 60 s later; A alone takes 1,066.7 s, C 1,093.3 s, B through corridor
    0 1,070.8 s), and the construction (B first) ends at 1,130.8 s: CP-SAT proves
    nothing better over them. With ``every_interchange`` B rides corridor 2 both ways
    and the schedule ends when B does, at 2 (295 + 260) = 1,110 s.
    """
    space = three_corridors()
    times = passage_times(space)
    greedy = schedule_rides(space, [2, 0, 1], times, planner=CABPS, iterations=0)
    assert greedy is not None and greedy.makespan >= 1_126.6
    old, old_report = optimise_rides(
        space, greedy, times, planner=CABPS, effort=2.0, every_interchange=False
    )
    assert old_report.solver_status == "OPTIMAL" and old_report.status == "no better"
    assert old.makespan >= 1_126.6
    new, report = optimise_rides(
        space, greedy, times, planner=CABPS, effort=2.0, every_interchange=True
    )
    assert report.status == "improved" and report.solver_status == "OPTIMAL"
    assert report.ways > old_report.ways
    assert new.makespan == pytest.approx(1_110.0)
    b = new.paths[0]
    assert [leg.a for leg in b.legs if leg.kind == "ride"] == [4, 5]
    assert b.flight <= space.flight_budget + 1e-9
    assert_replannable(space, new)
    same, _ = optimise_rides(
        space, greedy, times, planner=CABPS, effort=2.0, every_interchange=True
    )
    assert [p.legs for p in same.paths] == [p.legs for p in new.paths]
