"""``uavhitch.congestion``: the capacity lower bound on the makespan (time-window LP)."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import uavhitch as uh
from uavhitch.cli import main
from uavhitch.congestion import CongestionBound, congestion_bound
from uavhitch.errors import InvalidInputError
from uavhitch.feedback import improve_plan
from uavhitch.passage import PassageTimes
from uavhitch.planning import (
    PlannerOptions,
    SearchSpace,
    SpaceRoute,
    passage_times,
    plan_tours,
    resolve_planner,
)
from uavhitch.verify import verify_plan

sys.path.insert(0, str(Path(__file__).parent / "planning"))
from _planning_synth import random_tours

#: The queue of the hand-built case: depot d0 at the origin, interchange i0 100 m east
#: (10 s of flight), i1 800 m east, a vehicle each way between them in 70 s, W = 100 s
#: at both; every package 900 m east (90 s of flight > the 20 s a leg may fly), so each
#: leg flies 10 s to an interchange, boards (100 s), rides 70 s and flies 10 s: 190 s
#: per leg. With capacity C and k packages on k UAVs the out boardings at i0 queue:
#: the last departs i0 at 10 + ceil(k / C) * 100 and needs 70 + 10 + 190 s more, so the
#: optimum is 10 + ceil(k / C) * W + 270, and CABPS reaches it. The LP is preemptive
#: (it may split a boarding over time and interchanges): it proves 10 + k / C * W + 270,
#: the optimum when C divides k; the integral stage (at most C floor(L / W) boardings
#: inside a span L) proves the optimum.
W = 100.0
CABPS = resolve_planner("cabps")


def queue_space(k: int, capacity: int = 1) -> SearchSpace:
    return SearchSpace(
        depot_xy=np.array([[0.0, 0.0]]),
        package_xy=np.array([[900.0, 0.0]] * k),
        interchange_xy=np.array([[100.0, 0.0], [800.0, 0.0]]),
        wait=np.array([W, W]),
        routes=(
            SpaceRoute("out", (0, 1), np.array([0.0, 70.0])),
            SpaceRoute("back", (1, 0), np.array([0.0, 70.0])),
        ),
        uav_speed=10.0,
        flight_budget=40.0,
        capacity=capacity,
        n_uavs=k,
    )


@pytest.mark.parametrize(("k", "capacity"), [(1, 1), (4, 1), (5, 2), (6, 3)])
def test_tight_on_a_queue_with_a_known_optimum(k: int, capacity: int) -> None:
    space = queue_space(k, capacity)
    optimum = 10.0 + math.ceil(k / capacity) * W + 270.0
    result = plan_tours(space, [[(0, 1 + g, 0)] for g in range(k)], planner="cabps")
    assert verify_plan(result.plan) == []
    assert result.plan.delivered == k
    assert result.plan.metrics["makespan"] == pytest.approx(optimum)
    b = congestion_bound(space, tol=1e-3)
    assert b.forced_legs == 2 * k and b.forced_packages == k
    relaxed = 10.0 + k / capacity * W + 270.0
    assert relaxed - 1e-3 <= b.lp_bound_s <= relaxed <= optimum
    assert b.lp_feasible_s - b.lp_bound_s <= 1e-3
    assert optimum - 1e-3 <= b.integral_bound_s == b.bound_s <= optimum
    alone = congestion_bound(space, tol=1e-3, integral=False)
    assert alone.bound_s == alone.lp_bound_s == alone.integral_bound_s == b.lp_bound_s
    # the linked LP starts from those bounds and stays below the optimum on any grid
    for grid in (1.0, 7.0):
        lk = congestion_bound(space, tol=1e-3, linked=True, linked_grid=grid, upper=optimum)
        assert lk.integral_bound_s <= lk.linked_bound_s == lk.bound_s <= optimum
        assert lk.bound_s >= b.bound_s - 1e-3
        assert lk.pairs_bound_s == lk.linked_bound_s  # not run unless asked
        pr = congestion_bound(space, tol=1e-3, pairs=True, linked_grid=grid, upper=optimum)
        assert lk.linked_bound_s <= pr.pairs_bound_s == pr.bound_s <= optimum
    assert b.linked_bound_s == b.integral_bound_s  # not run unless asked
    assert b.layer1_bound_s == pytest.approx(380.0)  # one round trip: 190 s each way
    assert b.demand == {0: k, 1: k}
    if k > capacity:
        assert b.binding[0] in (0, 1)
    # the HiGHS LP is the same relaxation here (one wait per interchange)
    lp = congestion_bound(space, tol=1e-3, solver="lp")
    assert lp.bound_s == pytest.approx(b.bound_s, abs=2e-3)


def test_round_trip_mode_one_demand_per_package() -> None:
    """Round trip: one boarding on either leg (the union of both legs' options); here
    the out boardings queue at i0 and the back boardings at i1, so the optimum of the
    per-leg case is also feasible and the bound is below it, above Layer 1's."""
    space = SearchSpace(**{**_fields(queue_space(4)), "budget_mode": "round_trip"})
    result = plan_tours(space, [[(0, 1 + g, 0)] for g in range(4)], planner="cabps")
    assert verify_plan(result.plan) == []
    b = congestion_bound(space, tol=1e-3)
    assert b.forced_legs == 4 and b.forced_packages == 4
    assert b.layer1_bound_s <= b.bound_s <= result.plan.metrics["makespan"] + 1e-9
    assert b.bound_s > b.layer1_bound_s


def far_space(
    seed: int, *, n_packages: int, n_uavs: int, capacity: int = 1, mode: str = "per_leg"
) -> SearchSpace:
    """A random congested instance: depots in one corner, most packages 4-8 km away
    (a leg may fly 2,250 m), a few interchanges near each side joined by routes both
    ways, waits 40-150 s; some packages near the depots (flown without a ride)."""
    rng = np.random.default_rng(seed)
    near_d = rng.uniform(0, 2500, (3, 2))
    near_g = rng.uniform([4500, 0], [8000, 3000], (3, 2))
    inter = np.vstack([near_d, near_g, rng.uniform(0, 8000, (2, 2))])
    routes = []
    for r in range(4):
        a, b = int(rng.integers(0, 3)), int(rng.integers(3, 6))
        stops = [a, 6 + r % 2, b] if rng.random() < 0.4 else [a, b]
        if r % 2:
            stops = stops[::-1]
        legs = np.linalg.norm(np.diff(inter[stops], axis=0), axis=1)
        dt = legs / (15.0 * rng.uniform(0.8, 2.0, legs.size)) + 1.0
        routes.append(SpaceRoute(f"r{r}", tuple(stops), np.concatenate([[0.0], np.cumsum(dt)])))
    far = rng.random(n_packages) < 0.75
    pkg = np.where(
        far[:, None],
        rng.uniform([4500, 0], [8000, 3000], (n_packages, 2)),
        rng.uniform(0, 2500, (n_packages, 2)),
    )
    return SearchSpace(
        depot_xy=rng.uniform(0, 2000, (2, 2)),
        package_xy=pkg,
        interchange_xy=inter,
        wait=rng.uniform(40.0, 150.0, inter.shape[0]),
        routes=tuple(routes),
        uav_speed=15.0,
        flight_budget=300.0,
        budget_mode=mode,  # type: ignore[arg-type]
        capacity=capacity,
        n_uavs=n_uavs,
    )


def _fields(space: SearchSpace) -> dict:
    names = [
        "depot_xy",
        "package_xy",
        "interchange_xy",
        "wait",
        "routes",
        "uav_speed",
        "flight_budget",
        "budget_mode",
        "capacity",
        "n_uavs",
    ]
    return {n: getattr(space, n) for n in names}


def test_no_forced_leg_gives_layer1s_bound() -> None:
    space = SearchSpace(**{**_fields(queue_space(3)), "flight_budget": 400.0})
    b = congestion_bound(space)
    assert b.forced_legs == 0 and b.lp_bound_s == 0.0 and b.lp_solves == 0
    assert b.bound_s == b.layer1_bound_s == pytest.approx(180.0)  # 90 s each way
    assert "(from Layer 1;" in b.summary()


def test_scheduled_waits_the_flow_is_a_relaxation_of_the_lp() -> None:
    """A timetable wait (route ``fast``: 30 s at i0) below W_i: the LP gives each
    option its route's wait, the flow every option at an interchange its least wait.
    The optimum by hand: out boardings at i0 every 30 s, the UAVs reach i1 at 130, 160,
    190, 220 s and queue there for the back route (W = 100): the last boards at
    130 + 3 * 100 and ends 100 + 80 s later, at 610 s."""
    base = _fields(queue_space(4))
    fast = SpaceRoute("fast", (0, 1), np.array([0.0, 70.0]), wait=np.array([30.0, 30.0]))
    space = SearchSpace(**{**base, "routes": (*base["routes"], fast)})
    flow = congestion_bound(space, tol=1e-3)
    lp = congestion_bound(space, tol=1e-3, solver="lp")
    assert flow.bound_s <= lp.bound_s + 2e-3
    assert 610.0 - 1e-3 <= lp.bound_s <= 610.0
    assert lp.binding == (1,)


def test_packages_restrict_the_demand_and_the_result_is_deterministic() -> None:
    space = queue_space(4)
    two = congestion_bound(space, packages=[1, 3], tol=1e-3)
    assert two.forced_packages == 2
    assert two.bound_s == pytest.approx(10.0 + 2 * W + 270.0, abs=1e-3)
    assert congestion_bound(space, packages=[1, 3], tol=1e-3).bound_s == two.bound_s
    d = two.to_dict()
    assert d["forced_legs"] == 4 and d["demand"] == {"i0": 2, "i1": 2}
    assert set(d) >= {"bound_s", "layer1_bound_s", "lp_bound_s", "binding", "seconds"}


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10_000),
    n_packages=st.integers(2, 8),
    n_uavs=st.integers(1, 3),
    capacity=st.sampled_from([1, 1, 2]),
    mode=st.sampled_from(["per_leg", "round_trip"]),
    planner=st.sampled_from(["cabps", "single_hop", "cbs"]),
)
def test_never_above_a_verified_plan(
    seed: int, n_packages: int, n_uavs: int, capacity: int, mode: str, planner: str
) -> None:
    """Validity: on random congested instances (:func:`far_space`) the bound (with the
    linked LP) is never above the makespan of a verified plan that delivers the same
    packages, from any planner (CBS among them) and after the feedback; never below
    Layer 1's bound; the flow and the HiGHS LP agree."""
    space = far_space(seed, n_packages=n_packages, n_uavs=n_uavs, capacity=capacity, mode=mode)
    spec = resolve_planner(planner)
    options = PlannerOptions(cbs_max_nodes=200, cbs_time_limit=60.0)
    tours = random_tours(seed, space, n_uavs)
    times = passage_times(space)
    first = plan_tours(space, tours, planner=spec, options=options)
    best, _ = improve_plan(space, tours, first, times, planner=spec, options=options, rounds=3)
    for result in (first, best):
        plan = result.plan
        assert verify_plan(plan) == []
        delivered = sorted(
            int(s.package[1:]) for u in plan.uavs for s in u.subtasks if s.package is not None
        )
        b = congestion_bound(
            space, times, packages=delivered, upper=plan.metrics["makespan"], pairs=True
        )
        assert b.bound_s <= plan.metrics["makespan"] + 1e-6
        assert b.bound_s >= b.layer1_bound_s
        assert b.pairs_bound_s >= b.linked_bound_s >= max(b.lp_bound_s, b.integral_bound_s)
    lp = congestion_bound(space, times, packages=delivered, solver="lp")
    assert abs(lp.lp_bound_s - b.lp_bound_s) <= 2.0  # both within tol = 1 s of one threshold


def test_proves_more_than_layer1_on_random_congested_instances() -> None:
    """The property test above must not pass vacuously: on these seeds the capacity LP
    is above Layer 1's bound (and still below the feedback's verified plan)."""
    stronger = 0
    for seed in range(8):
        space = far_space(seed, n_packages=8, n_uavs=3)
        times = passage_times(space)
        tours = random_tours(seed, space, 3)
        first = plan_tours(space, tours, planner=CABPS)
        best, _ = improve_plan(space, tours, first, times, planner=CABPS, rounds=5)
        delivered = sorted(
            int(s.package[1:]) for u in best.plan.uavs for s in u.subtasks if s.package is not None
        )
        b = congestion_bound(space, times, packages=delivered)
        assert b.bound_s <= best.plan.metrics["makespan"] + 1e-6
        stronger += b.lp_bound_s > b.layer1_bound_s + 1.0
    assert stronger >= 2


@pytest.mark.parametrize("seed", [7, 10, 41])
def test_the_linked_lp_proves_more_where_out_legs_queue(seed: int) -> None:
    """Coupling each package's back boarding to its out leg's (and keeping boardings
    whole) proves more than the LP and the MILP on these seeds, and stays below the
    verified plan; on a finer grid no less (every grid point of 2 s is one of 1 s)."""
    space = far_space(seed, n_packages=6, n_uavs=6)
    times = passage_times(space)
    result = plan_tours(space, random_tours(seed, space, 6), planner=CABPS)
    assert verify_plan(result.plan) == []
    makespan = result.plan.metrics["makespan"]
    delivered = sorted(
        int(s.package[1:]) for u in result.plan.uavs for s in u.subtasks if s.package is not None
    )
    kw = {"packages": delivered, "upper": makespan, "linked": True}
    fine = congestion_bound(space, times, linked_grid=1.0, **kw)
    coarse = congestion_bound(space, times, linked_grid=2.0, **kw)
    assert fine.linked_bound_s > max(fine.lp_bound_s, fine.integral_bound_s) + 10.0
    assert fine.bound_s == fine.linked_bound_s <= makespan + 1e-6
    assert coarse.linked_bound_s <= fine.linked_bound_s + 1.0  # within tol = 1 s
    assert "linked" in fine.summary() and fine.to_dict()["linked_bound_s"] == fine.bound_s
    rt = far_space(seed, n_packages=6, n_uavs=6, mode="round_trip")
    skipped = congestion_bound(rt, linked=True)  # per_leg only: round_trip is left as is
    assert skipped.linked_bound_s == max(skipped.lp_bound_s, skipped.integral_bound_s)


def _congestion_windows(space: SearchSpace):
    from uavhitch import congestion as cb

    times = passage_times(space)
    arrive, back = times.dg.min(axis=0), times.gd.min(axis=1)
    must = np.flatnonzero(np.isfinite(arrive) & np.isfinite(back))
    return cb._windows(space, arrive, back, must, budget_aware=True)


@pytest.mark.parametrize("seed", [0, 4, 7, 10])
def test_the_pairs_model_agrees_with_every_pair_enumerated(seed: int) -> None:
    """Cross-check of the column generation (OR-Tools GLOP, priced by prefix minima)
    against the whole Dantzig–Wolfe LP with *every* compatible pair of first boardings
    as a column, solved by HiGHS: at makespans around the pairs bound both give the
    same verdict; and the pricing equals a brute-force minimum over all pairs."""
    from scipy.optimize import linprog

    from uavhitch import congestion as cb

    space = far_space(seed, n_packages=6, n_uavs=6)
    win = _congestion_windows(space)
    assert win is not None and win.pkgs.size >= 2
    grid = 20.0
    found = congestion_bound(space, tol=0.5, pairs=True, linked_grid=grid)
    rng = np.random.default_rng(seed)
    verdicts: list[bool] = []
    for t in (found.pairs_bound_s - 30.0, found.pairs_bound_s, found.pairs_bound_s + 30.0):
        built = cb._linked_model(win, 1, t, grid)
        if built is None:  # some leg has no window: infeasible at once
            assert cb._pairs_infeasible(win, 1, t, grid) is True
            continue
        a, b, c, _, legs = built
        pr = cb._Pairs(a, b, int(c.sum()), legs, t, grid)
        cols = [
            (p, o, k)
            for p in range(pr.n_p)
            for o in pr.outs[p].tolist()
            for k in pr.backs[p].tolist()
            if pr.when[o] <= pr.when[k]
        ]
        # pricing: the cheapest compatible pair under random costs, by brute force
        cost = rng.uniform(0.0, 1.0, pr.cap.shape[1])
        for p in range(pr.n_p):
            mine = [cost[o] + cost[k] for q, o, k in cols if q == p]
            got = pr.price(cost, p, 1)
            assert (got[0][0] if got else math.inf) == pytest.approx(min(mine, default=math.inf))
        n = len(cols)
        pk, jo, jb = (np.array([col[i] for col in cols], dtype=np.int64) for i in range(3))
        served = sp.csr_matrix((np.ones(n), (pk, np.arange(n))), shape=(pr.n_p, n))
        res = linprog(
            -np.ones(n),
            A_ub=sp.vstack([served, pr.cap[:, jo] + pr.cap[:, jb]]).tocsr(),
            b_ub=np.r_[np.ones(pr.n_p), pr.b],
            bounds=(0, None),
        )
        assert res.status == 0
        whole = -res.fun < pr.n_p - 1e-6
        assert cb._pairs_infeasible(win, 1, t, grid) is whole
        verdicts.append(whole)
    assert True in verdicts and False in verdicts  # both sides checked


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"linked_grid": 0.0}, "linked_grid must be a finite number > 0"),
        ({"tol": 0.0}, "tol must be a finite number > 0"),
        ({"tol": math.nan}, "tol must be a finite number > 0"),
        ({"upper": math.nan}, "upper must be a finite number"),
        ({"upper": -1.0}, "upper must be a finite number"),
        ({"layer1_bound": math.inf}, "layer1_bound must be a finite number"),
        ({"upper": 100.0, "layer1_bound": 200.0}, "upper = 100.0 s is below layer1_bound"),
        ({"packages": [0, 0]}, "distinct"),
        ({"packages": [7]}, r"lie in \[0, 3\)"),
        ({"packages": [0.5]}, "integers"),
        ({"solver": "simplex"}, "solver must be one of flow, lp"),
        ({"milp_seconds": 0}, "milp_seconds must be a finite number > 0"),
        ({"times": "fast"}, "times must be a PassageTimes"),
    ],
)
def test_broken_inputs(kwargs: dict, match: str) -> None:
    space = queue_space(3)
    times = kwargs.pop("times", None)
    with pytest.raises(InvalidInputError, match=match):
        congestion_bound(space, times, **kwargs)  # type: ignore[arg-type]


def test_times_must_match_and_be_finite_for_the_packages() -> None:
    space = queue_space(3)
    other = passage_times(queue_space(2))
    with pytest.raises(InvalidInputError, match="times are for 1 depots and 2 packages"):
        congestion_bound(space, other)
    t = passage_times(space)
    gd = np.array(t.gd)
    gd[1] = math.inf
    with pytest.raises(InvalidInputError, match="package 1 has no finite round trip"):
        congestion_bound(space, PassageTimes(t.dd, t.dg, gd), packages=[0, 1])
    # by default such a package is left out (it fails in every plan)
    b = congestion_bound(space, PassageTimes(t.dd, t.dg, gd), tol=1e-3)
    assert b.forced_packages == 2


def test_result_type() -> None:
    b = congestion_bound(queue_space(2), tol=0.5)
    assert isinstance(b, CongestionBound)
    with pytest.raises(AttributeError):
        b.bound_s = 0.0  # type: ignore[misc]
    assert b.lp_solves >= 2 and b.seconds >= 0.0
    assert "congestion lower bound" in b.summary()


def test_solution_method_and_round_trip_recomputes_valid_times() -> None:
    net = uh.build_network("coquimbo", n_interchanges=20, n_routes=12, seed=1)
    for mode in ("per_leg", "round_trip"):
        scenario = uh.make_scenario(
            net,
            n_depots=2,
            n_packages=16,
            n_uavs=3,
            uav=uh.UavParams(speed=15.0, flight_budget=500.0, budget_mode=mode),
            seed=3,
        )
        solution = uh.solve(scenario)
        assert verify_plan(solution.plan) == []
        b = solution.congestion_bound()
        assert b.bound_s <= solution.plan.metrics["makespan"] + 1e-6
        if mode == "per_leg":  # Layer 1's times and bound are lower bounds: reused
            assert b.layer1_bound_s == solution.allocation_lower_bound
        assert b.forced_packages > 0


def test_cli_reports_the_bound(tmp_path: Path, capsys) -> None:
    out = tmp_path / "plan.json"
    args = ["plan", "--packages", "30", "--uavs", "3", "--out", str(out)]
    assert main([*args, "--json", "--congestion-bound"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["violations"] == []
    bound = report["congestion_lower_bound_s"]
    assert report["allocation_lower_bound_s"] <= bound <= report["makespan_s"] + 1e-6
    assert report["makespan_over_congestion_bound"] == pytest.approx(report["makespan_s"] / bound)
    assert report["congestion_bound"]["bound_s"] == bound
    assert main([*args, "--congestion-bound"]) == 0
    assert "bound       congestion lower bound" in capsys.readouterr().out
    assert main([*args, "--json"]) == 0
    assert "congestion_lower_bound_s" not in json.loads(capsys.readouterr().out)
    assert main([*args, "--json", "--congestion-linked"]) == 0  # implies the bound
    linked = json.loads(capsys.readouterr().out)["congestion_bound"]
    assert bound <= linked["bound_s"] <= report["makespan_s"] + 1e-6
    assert linked["linked_bound_s"] >= linked["integral_bound_s"]
    assert main([*args, "--json", "--congestion-pairs"]) == 0  # implies the linked LP
    pairs = json.loads(capsys.readouterr().out)["congestion_bound"]
    assert linked["linked_bound_s"] <= pairs["pairs_bound_s"] <= pairs["bound_s"]
    assert linked["bound_s"] <= pairs["bound_s"] <= report["makespan_s"] + 1e-6


def test_cli_refuses_the_bound_with_online(capsys) -> None:
    code = main(["plan", "--online", "--arrivals", "poisson:60", "--congestion-bound"])
    assert code == 2
    assert "--congestion-bound cannot be combined with --online" in capsys.readouterr().err


def test_the_size_guards_keep_the_bound_valid(monkeypatch) -> None:
    """Large models are relaxed, never made invalid: windows widened to a grid (too many
    LP variables), the budget-aware times skipped (dense transit), the integral stage
    skipped (too many options). Each stays between Layer 1's bound and the optimum."""
    import uavhitch.congestion as cg

    space = far_space(3, n_packages=10, n_uavs=3)
    times = passage_times(space)
    tours = random_tours(3, space, 3)
    plan = plan_tours(space, tours, planner=CABPS).plan
    assert verify_plan(plan) == []
    delivered = sorted(
        int(s.package[1:]) for u in plan.uavs for s in u.subtasks if s.package is not None
    )
    full = congestion_bound(space, times, packages=delivered)
    monkeypatch.setattr(cg, "_MAX_VARIABLES", 5)
    monkeypatch.setattr(cg, "_MAX_AWARE_WORK", 0)
    monkeypatch.setattr(cg, "_MAX_MILP_OPTIONS", 0)
    small = congestion_bound(space, times, packages=delivered)
    # (each search stops within tol = 1 s of its own threshold)
    assert small.layer1_bound_s <= small.bound_s <= full.bound_s + 1.0
    assert full.bound_s <= plan.metrics["makespan"] + 1e-6
    assert small.integral_bound_s == small.lp_bound_s
    static = congestion_bound(space, times, packages=delivered, budget_aware=False)
    assert static.bound_s <= full.bound_s + 1.0
