"""Random synthetic search spaces for the planning tests (no road network needed)."""

from __future__ import annotations

import numpy as np

from uavhitch.planning import SearchSpace, SpaceRoute


def random_space(
    seed: int,
    *,
    n_interchanges: int = 12,
    n_routes: int = 4,
    n_depots: int = 2,
    n_packages: int = 6,
    size: float = 6000.0,
    speed: float = 15.0,
    budget: float = 500.0,
    mode: str = "per_leg",
    capacity: int = 1,
    n_uavs: int = 3,
    wait: tuple[float, float] = (20.0, 120.0),
    max_stops: int = 6,
    vehicle: tuple[float, float] = (0.6, 2.0),
) -> SearchSpace:
    """A random space: routes through random interchanges, vehicles 1.2–2x the UAV speed
    over straight lines (so rides save flight, and sometimes time)."""
    rng = np.random.default_rng(seed)
    inter = rng.uniform(0, size, (n_interchanges, 2))
    routes = []
    for r in range(n_routes):
        k = int(rng.integers(2, min(max_stops, n_interchanges) + 1))
        stops = rng.choice(n_interchanges, k, replace=False)
        legs = np.linalg.norm(np.diff(inter[stops], axis=0), axis=1)
        dt = legs / (speed * rng.uniform(*vehicle, legs.size)) + 1.0
        routes.append(
            SpaceRoute(
                f"r{r}", tuple(int(s) for s in stops), np.concatenate([[0.0], np.cumsum(dt)])
            )
        )
    return SearchSpace(
        depot_xy=rng.uniform(0, size, (n_depots, 2)),
        package_xy=rng.uniform(0, size, (n_packages, 2)),
        interchange_xy=inter,
        wait=rng.uniform(*wait, n_interchanges),
        routes=tuple(routes),
        uav_speed=speed,
        flight_budget=budget,
        budget_mode=mode,  # type: ignore[arg-type]
        capacity=capacity,
        n_uavs=n_uavs,
    )


def random_tours(
    seed: int,
    space: SearchSpace,
    n_uavs: int,
    *,
    same_depot: bool = False,
    repositions: bool = True,
) -> list[list[tuple[int, int | None, int]]]:
    """Every package once, spread over ``n_uavs`` tours; optional empty moves."""
    rng = np.random.default_rng(seed)
    k, m = space.n_depots, space.n_packages
    tours: list[list[tuple[int, int | None, int]]] = [[] for _ in range(n_uavs)]
    for g in rng.permutation(m).tolist():
        n = int(rng.integers(n_uavs))
        d = int(rng.integers(k))
        d2 = d if same_depot else int(rng.integers(k))
        tours[n].append((d, k + g, d2))
        if repositions and not same_depot and rng.random() < 0.2:
            tours[n].append((d2, None, int(rng.integers(k))))
    return tours


def improved_twice(
    seed: int,
    *,
    n_packages: int,
    n_uavs: int,
    capacity: int,
    mode: str,
    planner: str,
    rounds: int,
    ride_cp: float = 0.0,
    ride_lns: float = 0.0,
):
    """A random congested instance planned, then improved twice with the same rounds
    (and ``ride_cp``, ``ride_lns``).

    Returns ``(space, first, best, report, again)``; used by the feedback's and the ride
    stage's property tests, with :func:`assert_never_worse`.
    """
    from uavhitch.feedback import improve_plan
    from uavhitch.planning import passage_times, plan_tours, resolve_planner

    spec = resolve_planner(planner)
    space = random_space(
        seed,
        n_packages=n_packages,
        n_uavs=n_uavs,
        capacity=capacity,
        mode=mode,
        budget=420.0,
        wait=(60.0, 200.0),
    )
    tours = random_tours(seed, space, n_uavs)
    times = passage_times(space)
    first = plan_tours(space, tours, planner=spec)
    kw = {"rounds": rounds, "ride_cp": ride_cp, "ride_lns": ride_lns}
    best, report = improve_plan(space, tours, first, times, planner=spec, **kw)
    again, _ = improve_plan(space, tours, first, times, planner=spec, **kw)
    return space, first, best, report, again


def assert_never_worse(space, first, best, again) -> None:
    """The improved plan verifies, ends no later, loses no package, is the same twice."""
    from uavhitch.verify import verify_plan

    def delivered(plan) -> set[str]:
        return {s.package for u in plan.uavs for s in u.subtasks if s.package is not None}

    assert verify_plan(best.plan) == []
    assert best.plan.metrics["makespan"] <= first.plan.metrics["makespan"] + 1e-9
    assert delivered(first.plan) <= delivered(best.plan)
    assert {f.package for f in best.plan.failed} <= {f.package for f in first.plan.failed}
    assert len(best.plan.failed) + best.plan.delivered == space.n_packages
    assert best.plan.to_json() == again.plan.to_json()


def with_packages(space: SearchSpace, package_xy: np.ndarray) -> SearchSpace:
    """``space`` with other package positions (the same depots, interchanges, routes,
    waits, speed, budget and budget mode; capacity and fleet at their defaults)."""
    return SearchSpace(
        depot_xy=space.depot_xy,
        package_xy=package_xy,
        interchange_xy=space.interchange_xy,
        wait=space.wait,
        routes=space.routes,
        uav_speed=space.uav_speed,
        flight_budget=space.flight_budget,
        budget_mode=space.budget_mode,
    )
