"""solve with depot groups that cannot reach each other (the old code raised)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from uavhitch.allocation import validate_instance
from uavhitch.allocation.groups import depot_groups
from uavhitch.allocation.mct import solve_mct
from uavhitch.allocation.model import WalkModel
from uavhitch.errors import DataUnavailableError, InfeasibleError
from uavhitch.solver import solve
from uavhitch.verify import verify_plan

BUDGET = 200.0  # s of flight per leg at 15 m/s: 3 km


@pytest.fixture(scope="module")
def setting():
    import uavhitch.scenario as scen

    try:
        net = scen.build_network("coquimbo", n_interchanges=20, n_routes=4, seed=1)
    except DataUnavailableError as exc:  # pragma: no cover
        pytest.skip(f"bundled city unavailable: {exc}")
    nodes = list(net.node_order)
    xy = np.array([[net.road.nodes[v]["x"], net.road.nodes[v]["y"]] for v in nodes])

    def at(q: float) -> int:  # the node nearest to the q-quantile of y on the median x
        p = np.array([np.median(xy[:, 0]), np.quantile(xy[:, 1], q)])
        return int(np.argmin(np.linalg.norm(xy - p, axis=1)))

    def near(i: int, n: int, exclude: set[int]) -> list[int]:
        d = np.linalg.norm(xy - xy[i], axis=1)
        cand = [int(j) for j in np.argsort(d) if 300 < d[j] < 2000 and j not in exclude]
        return cand[:: max(1, len(cand) // n)][:n]

    a0, b0 = at(0.1), at(0.9)  # about 10 km apart
    a1, b1 = near(a0, 1, {a0})[0], near(b0, 1, {b0})[0]
    pa, pb = near(a0, 3, {a0, a1}), near(b0, 4, {b0, b1})
    mid = int(np.argmin(np.linalg.norm(xy - xy.mean(0), axis=1)))
    depots = [nodes[i] for i in (a0, a1, b0, b1)]
    packages = [nodes[i] for i in [*pa, *pb, mid]]

    def make(n_uavs: int):
        return scen.make_scenario(
            net,
            n_depots=4,
            n_packages=len(packages),
            n_uavs=n_uavs,
            uav=scen.UavParams(speed=15.0, flight_budget=BUDGET),
            seed=0,
            depot_nodes=depots,
            package_nodes=packages,
        )

    return make


def _groups_and_servable(res) -> tuple[list[list[int]], dict[int, int]]:
    t = res.times.dense()
    groups = [g.tolist() for g in depot_groups(t[:4, :4])]
    owner = {}
    for g in range(t.shape[0] - 4):
        for c, dep in enumerate(groups):
            if np.isfinite(t[dep, 4 + g]).any() and np.isfinite(t[4 + g, dep]).any():
                owner[g] = c
    return groups, owner


@pytest.mark.parametrize("n_uavs", [1, 3])
def test_two_far_depot_groups_give_a_valid_plan(setting, n_uavs: int) -> None:
    res = solve(setting(n_uavs), planner="cabps")
    groups, owner = _groups_and_servable(res)
    assert groups == [[0, 1], [2, 3]]  # the depot groups cannot reach each other
    sizes = [sum(1 for c in owner.values() if c == i) for i in range(2)]
    assert min(sizes) >= 1  # both groups have packages: the old allocate raised here
    t = res.times.dense()
    reach = [4 + g for g in sorted(owner)]
    with pytest.raises(InfeasibleError, match="cannot reach each other"):
        solve_mct(WalkModel.build(validate_instance(t, range(4), reach, n_uavs)))
    plan = res.plan
    assert verify_plan(json.loads(plan.to_json())) == []
    assert plan.delivered + len(plan.failed) == 8
    reasons = {f.package: f.reason for f in plan.failed}
    served = {int(gid[1:]) for tour in plan.uavs for gid in _packages(tour)}
    for g in range(8):
        if g not in owner:
            assert reasons[f"g{g}"].startswith("unreachable: no depot-package-depot way")
        elif n_uavs == 1 and owner[g] != int(np.argmax(sizes)):  # the larger group wins
            names = ", ".join(map(str, groups[owner[g]]))
            assert reasons[f"g{g}"] == "no UAV available for the depot group {" + names + "}"
        else:
            assert g in served
    assert plan.delivered == (max(sizes) if n_uavs == 1 else sum(sizes))


def _packages(uav) -> list[str]:
    return [s.package for s in uav.subtasks if s.package is not None]


def test_nothing_allocatable_gives_an_all_failed_plan() -> None:
    # depot A at the first stop of road route r2 (16 -> 14), depot B at the last stop of
    # r5 (14 -> 12), the package near stop 14: A -> ride r2 -> package -> ride r5 -> B is
    # the only way, so the package can only be served one way between the two groups
    import uavhitch.scenario as scen

    try:
        net = scen.build_network("coquimbo", n_interchanges=20, n_routes=6, seed=2, bus=False)
    except DataUnavailableError as exc:  # pragma: no cover
        pytest.skip(f"bundled city unavailable: {exc}")
    routes = {r.id: r for r in net.routes}
    r2, r5 = routes["r2"], routes["r5"]
    assert r2.stops[-1] == r5.stops[0]
    nodes = list(net.node_order)
    xy = np.array([[net.road.nodes[v]["x"], net.road.nodes[v]["y"]] for v in nodes])
    g = int(np.argmin(np.linalg.norm(xy - net.interchange_xy[r2.stops[-1]], axis=1)))
    scenario = scen.make_scenario(
        net,
        n_depots=2,
        n_packages=1,
        n_uavs=2,
        uav=scen.UavParams(speed=15.0, flight_budget=60.0),
        seed=0,
        depot_nodes=[net.interchange_nodes[r2.stops[0]], net.interchange_nodes[r5.stops[-1]]],
        package_nodes=[nodes[g]],
    )
    res = solve(scenario, planner="cabps")
    t = res.times.dense()
    assert np.isfinite(t[0, 2]) and np.isfinite(t[2, 1])  # in from A, out to B only
    assert not np.isfinite(t[1, 0]) and not np.isfinite(t[2, 0]) and not np.isfinite(t[1, 2])
    plan = res.plan
    assert verify_plan(json.loads(plan.to_json())) == []
    assert plan.delivered == 0 and [f.package for f in plan.failed] == ["g0"]
    assert plan.failed[0].reason == (
        "unreachable: only one-way trips between depot groups that cannot reach each other "
        "again (flown from depot group(s) {0}, returns only to depot group(s) {1})"
    )
