"""``uavhitch.solve``: Stage I → Layer 1 → Layer 2 composed, and its ``Solution``."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

import uavhitch as uh
from uavhitch.allocation import allocate
from uavhitch.cli import main
from uavhitch.errors import InvalidInputError
from uavhitch.geometry import add_geometry, without_geometry
from uavhitch.plan import read_plan
from uavhitch.planning import (
    PLANNERS,
    PlannerSpec,
    SearchSpace,
    estimate_passage_times,
    plan_cabps,
    plan_tours,
)
from uavhitch.pricing import expected_payment_per_hitch
from uavhitch.solver import REASON_UNREACHABLE, DeliveryStatus, Solution, passage_times
from uavhitch.verify import verify_plan


@pytest.fixture(scope="module")
def network():
    return uh.build_network("coquimbo", n_interchanges=20, n_routes=10, seed=1)


@pytest.fixture(scope="module")
def scenario(network):
    return uh.make_scenario(
        network,
        n_depots=2,
        n_packages=12,
        n_uavs=3,
        uav=uh.UavParams(speed=15.0, flight_budget=600.0),
        seed=2,
    )


@pytest.fixture(scope="module")
def solution(scenario) -> Solution:
    return uh.solve(scenario)


def test_solve_is_the_three_layers_composed(scenario, solution: Solution) -> None:
    """The same plan, byte for byte, as the layers called one after the other by hand."""
    space = SearchSpace.from_scenario(scenario)
    times = estimate_passage_times(space)
    k, m = space.n_depots, space.n_packages
    reach = [
        k + g
        for g in range(m)
        if np.isfinite(times[:k, k + g]).any() and np.isfinite(times[k + g, :k]).any()
    ]
    alloc = allocate(times, list(range(k)), reach, space.n_uavs, method="mct", seed=scenario.seed)
    payment = expected_payment_per_hitch(scenario.network.alpha, scenario.pricing)
    unreachable = {g - k: REASON_UNREACHABLE for g in range(k, k + m) if g not in reach}
    by_hand = plan_tours(
        space, alloc.tours, planner="cabps", payment=payment, unallocated=unreachable
    )
    assert solution.plan.to_json() == add_geometry(by_hand.plan, scenario).to_json()
    assert np.array_equal(solution.times.dense(), times)
    assert solution.allocation is not None
    assert solution.allocation.tours == alloc.tours
    assert solution.allocation_makespan == alloc.makespan
    assert solution.allocation_lower_bound == alloc.lower_bound
    assert np.array_equal(solution.payment, payment)
    assert verify_plan(solution.plan) == []


def test_solution_reports_what_the_plan_holds(scenario, solution: Solution) -> None:
    plan = solution.plan
    d = solution.to_dict()
    json.dumps(d, allow_nan=False)  # JSON-ready
    assert d["planner"] == "cabps" == solution.planner.name
    assert d["delivered"] == plan.delivered and d["failed"] == len(plan.failed)
    assert d["delivered"] + d["failed"] == scenario.n_packages
    rides = sum(leg.kind == "ride" for _, s in plan.subtasks() for leg in s.legs)
    assert d["rides"] == rides
    assert d["makespan_s"] == plan.makespan
    assert sum(d["failure_reasons"].values()) == len(plan.failed)
    assert d["status"] == solution.status.value
    assert d["rounds"] == solution.rounds == max(len(u.subtasks) for u in plan.uavs)
    assert d["searches"] == solution.counters.searches > 0
    assert len(solution.subtask_timings) >= plan.delivered
    sec = d["compute_s"]
    assert sec["total"] == pytest.approx(
        sec["pricing"] + sec["estimate"] + sec["allocation"] + sec["planning"]
    )
    text = solution.summary()
    assert isinstance(text, str)
    lines = text.splitlines()
    assert lines[2] == "planner     cabps"
    assert lines[3] == f"delivered   {plan.delivered} of 12, failed {len(plan.failed)}"
    assert f"rides       {rides};" in text


def test_status_all_some_none(network) -> None:
    def run(budget: float, n_packages: int = 6) -> Solution:
        scen = uh.make_scenario(
            network,
            n_depots=2,
            n_packages=n_packages,
            n_uavs=2,
            uav=uh.UavParams(speed=15.0, flight_budget=budget),
            seed=5,
        )
        return uh.solve(scen)

    big = run(20_000.0)
    assert big.status is DeliveryStatus.ALL_DELIVERED and big.plan.failed == ()
    none = run(2.0)
    assert none.status is DeliveryStatus.NONE_DELIVERED and none.plan.delivered == 0
    assert none.allocation is None and none.allocation_makespan == 0.0
    assert str(none.status) == "none"
    some = run(300.0, 30)
    assert 0 < some.plan.delivered < 30
    assert some.status is DeliveryStatus.SOME_DELIVERED


def test_a_custom_planner_joins_with_its_ride_limit(scenario) -> None:
    """A spec's ``max_rides`` is what Layer 1 allocates for (``estimate="planner"``)."""
    flying = PlannerSpec("cabps_as_direct", plan_cabps, max_rides=0)
    sol = uh.solve(scenario, planner=flying, estimate="planner")
    direct = uh.solve(scenario, planner="direct", estimate="planner")
    assert np.array_equal(sol.times.dense(), direct.times.dense())  # flight-only passage times
    assert sol.plan.planner == "cabps_as_direct"
    assert verify_plan(sol.plan) == []
    space = SearchSpace.from_scenario(scenario)
    assert np.array_equal(sol.times.dense(), passage_times(space, max_rides=0).dense())
    # a bundled planner's bare function resolves to its registered spec
    by_function = uh.solve(scenario, planner=plan_cabps)
    assert by_function.plan.to_json() == uh.solve(scenario).plan.to_json()


def test_registry_holds_specs_with_the_ride_limits() -> None:
    assert {n: s.max_rides for n, s in PLANNERS.items()} == {
        "direct": 0,
        "single_hop": 1,
        "cabps": None,
        "cbs": None,
    }
    assert all(s.name == n for n, s in PLANNERS.items())


def test_bad_arguments_are_input_errors(scenario) -> None:
    with pytest.raises(InvalidInputError, match="unknown estimate 'exact'"):
        uh.solve(scenario, estimate="exact")  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="unknown planner 'astar'"):
        uh.solve(scenario, planner="astar")
    with pytest.raises(InvalidInputError, match="unknown allocation method 'nope'"):
        uh.solve(scenario, allocation="nope")
    with pytest.raises(InvalidInputError, match="max_rides"):
        PlannerSpec("bad", plan_cabps, max_rides=-1)
    with pytest.raises(InvalidInputError, match="non-empty"):
        PlannerSpec("", plan_cabps)


def test_top_level_api_names_resolve() -> None:
    for name in uh.__all__:
        assert getattr(uh, name) is not None
    assert "solve" in dir(uh)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = uh.nope  # type: ignore[attr-defined]
    import uavhitch.solver

    assert uh.solve is uavhitch.solver.solve  # the module name does not shadow the function


#: sha256 of ``uavhitch plan`` with no options (the default run of the README). It
#: changes only when the plan does: the restructuring of issue 11 kept it byte for byte;
#: issue 14 added each interchange's ``payment`` (without it the hash is the old
#: 44b194eb8c54c6ff969e4bb7b5e71505f63cdedd6ea2219059f3bb700c7d36ae); issue 10 the
#: optional geometry (crs, lon/lat, road, paths). Until session 5 (03faed56...,
#: 8d41a0c5... without geometry) it was the hash on AVX-512 machines only: numpy's SIMD
#: sin/cos/pow there differ in the last bit from the C library's, which other CPUs use;
#: projection and Stage I now call the C library on every CPU (uavhitch._libm).
DEFAULT_PLAN_SHA256 = "a9be991e922bd24e612cfa2f098dfe23f16be56ad52122a5eb4e12b10d72b45f"
#: ... and without that geometry (the plan file of before issue 10).
DEFAULT_PLAN_V1_SHA256 = "6fbe31a0f07780ad597a1ae5d25782c19e7f4d2a4d95181e963a6439b891687c"


def test_default_plan_bytes_are_unchanged(tmp_path: Path, capsys) -> None:
    out = tmp_path / "plan.json"
    assert main(["plan", "--out", str(out)]) == 0
    capsys.readouterr()
    assert hashlib.sha256(out.read_bytes()).hexdigest() == DEFAULT_PLAN_SHA256
    bare = without_geometry(read_plan(out)).to_json().encode()
    assert hashlib.sha256(bare).hexdigest() == DEFAULT_PLAN_V1_SHA256
