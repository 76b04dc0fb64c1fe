"""allocate() with depots that cannot all reach each other (depot groups)."""

from __future__ import annotations

import hashlib
import itertools
import math

import networkx as nx
import numpy as np
import pytest
from _alloc_helpers import euclid_instance
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.allocation import Allocation, UnservableError, allocate
from uavhitch.errors import InfeasibleError

INF = np.inf


def clusters(
    sizes: list[tuple[int, int]], *, seed: int, spread: float = 2000.0
) -> tuple[np.ndarray, list[list[int]], list[list[int]]]:
    """Far-apart clusters of (depots, packages); inf between clusters, finite inside."""
    rng = np.random.default_rng(seed)
    pts, dep, pkg = [], [], []
    for c, (k, m) in enumerate(sizes):
        centre = np.array([100_000.0 * c, 0.0])
        xy = centre + rng.uniform(0, spread, (k + m, 2))
        base = len(pts)
        pts.extend(xy.tolist())
        dep.append(list(range(base, base + k)))
        pkg.append(list(range(base + k, base + k + m)))
    xy = np.asarray(pts)
    t = np.linalg.norm(xy[:, None] - xy[None], axis=2) / 15.0
    t *= rng.uniform(1.0, 1.3, t.shape)
    t[t > 50_000 / 15.0] = INF
    np.fill_diagonal(t, 0.0)
    return t, dep, pkg


def flat(lists: list[list[int]]) -> list[int]:
    return [x for xs in lists for x in xs]


def sccs(times: np.ndarray, depots: list[int]) -> list[frozenset[int]]:
    g = nx.DiGraph()
    g.add_nodes_from(depots)
    g.add_edges_from((a, b) for a in depots for b in depots if a != b and np.isfinite(times[a, b]))
    return [frozenset(c) for c in nx.strongly_connected_components(g)]


def servable_by(times: np.ndarray, comp: frozenset[int], g: int) -> bool:
    return any(np.isfinite(times[d, g]) for d in comp) and any(
        np.isfinite(times[g, d]) for d in comp
    )


def check(times: np.ndarray, depots: list[int], packages: list[int], n: int, a: Allocation) -> None:
    """Validity of an allocation with depot groups (raises AssertionError)."""
    comps = sccs(times, depots)
    assert len(a.tours) == n
    served: list[int] = []
    costs = []
    for tour in a.tours:
        c = 0.0
        seen = set()
        for i, (d, g, d2) in enumerate(tour):
            assert d in depots and d2 in depots
            if i:
                assert tour[i - 1][2] == d, "tour not continuous"
            step = times[d, d2] if g is None else times[d, g] + times[g, d2]
            assert math.isfinite(step), f"subtask {(d, g, d2)} is not finite"
            if g is None:
                assert d != d2
            else:
                served.append(g)
            seen |= {d, d2}
            c += step
        if seen:  # a UAV never leaves its depot group
            assert sum(1 for comp in comps if seen <= comp) == 1
        costs.append(c)
    assert len(served) == len(set(served)), "a package is served twice"
    assert set(served).isdisjoint(a.excluded_reasons)
    assert sorted([*served, *a.excluded_reasons]) == sorted(packages)
    assert a.unreachable == tuple(sorted(a.excluded_reasons))
    assert np.allclose(costs, a.costs, rtol=1e-12, atol=1e-9)
    assert math.isclose(a.makespan, max(costs), rel_tol=1e-12, abs_tol=1e-9)
    assert a.lower_bound <= a.makespan * (1 + 1e-9) + 1e-9


def floyd(w: np.ndarray) -> np.ndarray:
    d = np.array(w, dtype=float)
    np.fill_diagonal(d, 0.0)
    for v in range(d.shape[0]):
        d = np.minimum(d, d[:, v : v + 1] + d[v : v + 1, :])
    return d


def brute_optimum(times: np.ndarray, depots: list[int], served: list[int], n: int) -> float:
    """Optimal makespan serving ``served``, every UAV inside one depot group (enumeration)."""
    comps = [sorted(c) for c in sccs(times, depots)]
    m = len(served)
    subset_cost = np.full(1 << m, INF)
    subset_cost[0] = 0.0
    for comp in comps:
        dist = floyd(times[np.ix_(comp, comp)])
        t_in = times[np.ix_(comp, served)]  # (Kc, m)
        t_out = times[np.ix_(served, comp)]  # (m, Kc)
        for mask in range(1, 1 << m):
            items = [i for i in range(m) if mask >> i & 1]
            best = subset_cost[mask]
            for perm in itertools.permutations(items):
                cost = float(t_in[:, perm[0]].min())
                for p, q in itertools.pairwise(perm):
                    cost += float(np.min(t_out[p][:, None] + dist + t_in[:, q][None, :]))
                cost += float(t_out[perm[-1]].min())
                best = min(best, cost)
            subset_cost[mask] = best
    best_ms = INF
    for assign in itertools.product(range(n), repeat=m):
        masks = [0] * n
        for i, u in enumerate(assign):
            masks[u] |= 1 << i
        best_ms = min(best_ms, max(subset_cost[x] for x in masks))
    return float(best_ms)


# -- far-apart clusters ---------------------------------------------------------------


SIZES = [(2, 4), (2, 6), (3, 3)]


@pytest.mark.parametrize("n", [1, 2, 3, 5])
@pytest.mark.parametrize("method", ["mct", "mct_paper", "exact"])
def test_clusters(n: int, method: str) -> None:
    t, dep, pkg = clusters(SIZES, seed=n)
    depots, packages = flat(dep), flat(pkg)
    a = allocate(t, depots, packages, n, method=method)
    check(t, depots, packages, n, a)
    # groups by number of packages: 6, then 4, then 3
    served_groups = [1, 0, 2][:n]
    for c in range(3):
        for g in pkg[c]:
            if c in served_groups:
                assert g not in a.excluded_reasons
            else:
                assert a.excluded_reasons[g] == (
                    "no UAV available for the depot group {" + ", ".join(map(str, dep[c])) + "}"
                )
    assert a.stats["depot_groups"] == 3
    assert a.paper_bound is None


def test_routing_on_clusters() -> None:
    t, dep, pkg = clusters(SIZES, seed=7)
    depots, packages = flat(dep), flat(pkg)
    a = allocate(t, depots, packages, 4, method="routing", time_limit=0.1)
    check(t, depots, packages, 4, a)
    assert not a.excluded_reasons


@pytest.mark.parametrize(("n", "seed"), [(3, 0), (4, 1), (5, 2), (6, 3)])
def test_fleet_split_is_min_max(n: int, seed: int) -> None:
    sizes = [(2, 5), (1, 3), (2, 4)]
    t, dep, pkg = clusters(sizes, seed=seed)
    depots, packages = flat(dep), flat(pkg)
    a = allocate(t, depots, packages, n, method="exact")
    check(t, depots, packages, n, a)
    # brute force over splits, each group solved exactly on its own
    per = [
        {
            k: allocate(t, dep[c], pkg[c], k, method="exact").makespan
            for k in range(1, n - len(sizes) + 2)
        }
        for c in range(len(sizes))
    ]
    best = min(
        max(per[c][s[c]] for c in range(len(sizes)))
        for s in itertools.product(range(1, n - len(sizes) + 2), repeat=len(sizes))
        if sum(s) <= n
    )
    assert a.makespan == pytest.approx(best, rel=1e-12)
    assert str(a.status) == "optimal"
    assert a.lower_bound <= best * (1 + 1e-9)


def test_lower_bound_at_most_brute_force_on_clusters() -> None:
    t, dep, pkg = clusters([(1, 2), (2, 2), (1, 1)], seed=4)
    depots, packages = flat(dep), flat(pkg)
    for n in (3, 4):
        opt = brute_optimum(t, depots, packages, n)
        for method in ("mct", "exact"):
            a = allocate(t, depots, packages, n, method=method)
            check(t, depots, packages, n, a)
            assert a.lower_bound <= opt * (1 + 1e-9)
            assert a.makespan >= opt * (1 - 1e-9)
        assert a.makespan == pytest.approx(opt, rel=1e-12)  # exact, no shared packages


def test_one_way_and_no_round_trip_reasons() -> None:
    t, dep, pkg = clusters([(2, 3), (2, 3)], seed=5)
    one_way, no_in, no_out = pkg[0][0], pkg[0][1], pkg[1][0]
    t[one_way, dep[0]] = INF  # flown from group 0, returns only to group 1
    t[one_way, dep[1][1]] = 10.0
    t[dep[0] + dep[1], no_in] = INF
    t[no_out, dep[0] + dep[1]] = INF
    depots, packages = flat(dep), flat(pkg)
    a = allocate(t, depots, packages, 2)
    check(t, depots, packages, 2, a)
    assert set(a.excluded_reasons) == {one_way, no_in, no_out}
    r = a.excluded_reasons[one_way]
    assert r.startswith("unreachable: only one-way trips between depot groups")
    assert "flown from depot group(s) {0, 1}, returns only to depot group(s) {5, 6}" in r
    for g in (no_in, no_out):
        assert a.excluded_reasons[g].startswith("unreachable: no finite round trip")


def test_nothing_servable_raises_with_reasons() -> None:
    t = np.array([[0, INF, 1, 1], [INF, 0, INF, INF], [INF, 1, 0, INF], [INF, INF, INF, 0]])
    with pytest.raises(UnservableError) as exc:
        allocate(t, [0, 1], [2, 3], 2)
    assert isinstance(exc.value, InfeasibleError)
    assert set(exc.value.reasons) == {2, 3}
    assert "one-way" in exc.value.reasons[2]
    assert exc.value.reasons[3].startswith("unreachable: no finite round trip")


def test_shared_package_goes_to_one_group() -> None:
    t, dep, pkg = clusters([(2, 3), (2, 3)], seed=6)
    shared = pkg[0][0]
    t[dep[1], shared] = 500.0
    t[shared, dep[1]] = 500.0
    depots, packages = flat(dep), flat(pkg)
    for n in (1, 2, 3):
        a = allocate(t, depots, packages, n)
        check(t, depots, packages, n, a)
        if n == 1:  # the single UAV takes a group; the shared package counts for both
            assert len(a.excluded_reasons) == 2
            assert shared not in a.excluded_reasons


# -- connected instances: identical to the code before depot groups -------------------

RECORDED = [  # (M, K, N, seed, asym, method, makespan, lower bound, sha256(repr(tours))[:16])
    (40, 3, 4, 0, 0.0, "mct", 4795.741679314988, 4771.778128995228, "13acb635295364a6"),
    (40, 3, 4, 0, 0.0, "mct_paper", 5096.124519645787, 4771.778128995228, "752e37b0774f9869"),
    (120, 6, 9, 1, 0.5, "mct", 5621.715772474315, 5613.8757898832755, "b4f4b6f2a2c0669c"),
    (120, 6, 9, 1, 0.5, "mct_paper", 6384.399874843358, 5613.8757898832755, "c0341b223d604605"),
    (8, 3, 3, 2, 0.3, "exact", 1109.2716039672805, 1017.8453313323155, "23197903df589511"),
    (250, 5, 12, 3, 0.2, "mct", 8637.794679391358, 8635.127261574698, "9cd7b3ba32798509"),
]
RECORDED_INF = [  # 30 % of the entries inf except between depots (seed, method, ...)
    (5, "mct", 60, 8915.267293152183, 8913.258695657752, "bed8b93f3f596e9c", (63,)),
    (5, "mct_paper", 60, 9227.806818237557, 8913.258695657752, "f2f7c463474fe429", (63,)),
    (6, "exact", 7, 1183.2797556594169, 1007.2973059989927, "68ffb82ff5e1bc15", ()),
]


def _fingerprint(a: Allocation) -> str:
    return hashlib.sha256(repr(a.tours).encode()).hexdigest()[:16]


@pytest.mark.parametrize("case", RECORDED)
def test_connected_results_unchanged(case: tuple) -> None:
    m, k, n, seed, asym, method, ms, lb, fp = case
    t, d, p = euclid_instance(m, k, seed=seed, asym=asym)
    a = allocate(t, d, p, n, method=method, seed=seed)
    assert (a.makespan, a.lower_bound, _fingerprint(a)) == (ms, lb, fp)
    assert a.excluded_reasons == {}


@pytest.mark.parametrize("case", RECORDED_INF)
def test_connected_results_with_inf_unchanged(case: tuple) -> None:
    seed, method, m, ms, lb, fp, unreach = case
    t, d, p = euclid_instance(m, 4, seed=seed, asym=0.2)
    rng = np.random.default_rng(seed)
    mask = rng.random(t.shape) < 0.3
    mask[np.ix_(d, d)] = False
    t[mask] = INF
    a = allocate(t, d, p, 3, method=method, seed=seed)
    assert (a.makespan, a.lower_bound, _fingerprint(a), a.unreachable) == (ms, lb, fp, unreach)
    assert all(
        r.startswith("unreachable: no finite round trip") for r in a.excluded_reasons.values()
    )


# -- random instances with random inf entries -----------------------------------------


@st.composite
def random_instances(draw: st.DrawFn) -> tuple[np.ndarray, list[int], list[int], int, int]:
    k = draw(st.integers(1, 5))
    m = draw(st.integers(1, 7))
    n = draw(st.integers(1, 4))
    seed = draw(st.integers(0, 2**31 - 1))
    p_dd = draw(st.sampled_from([0.0, 0.4, 0.7, 1.0]))
    p_dg = draw(st.sampled_from([0.0, 0.3, 0.6]))
    rng = np.random.default_rng(seed)
    t = rng.uniform(1.0, 100.0, (k + m, k + m))
    dd = rng.random((k, k)) < p_dd
    t[:k, :k][dd] = INF
    pk = rng.random((k + m, k + m)) < p_dg
    pk[:k, :k] = False
    t[pk] = INF
    np.fill_diagonal(t, 0.0)
    return t, list(range(k)), list(range(k, k + m)), n, seed


@settings(max_examples=60, deadline=None)
@given(inst=random_instances(), method=st.sampled_from(["mct", "mct_paper", "exact"]))
def test_random_instances(inst: tuple, method: str) -> None:
    t, depots, packages, n, seed = inst
    comps = sccs(t, depots)
    servable = [g for g in packages if any(servable_by(t, c, g) for c in comps)]
    if not servable:
        with pytest.raises(UnservableError) as exc:
            allocate(t, depots, packages, n, method=method, seed=seed)
        assert sorted(exc.value.reasons) == packages
        return
    a = allocate(t, depots, packages, n, method=method, seed=seed)
    check(t, depots, packages, n, a)
    for g, r in a.excluded_reasons.items():
        if g in servable:
            assert r.startswith("no UAV available for the depot group")
        else:
            assert r.startswith("unreachable:")
    if len(packages) <= 5 and n <= 3:
        served = [s[1] for tour in a.tours for s in tour if s[1] is not None]
        opt = brute_optimum(t, depots, served, n)
        assert a.lower_bound <= opt * (1 + 1e-9) + 1e-9
        assert a.makespan >= opt * (1 - 1e-9) - 1e-9
        shared = any(sum(servable_by(t, c, g) for c in comps) > 1 for g in served)
        if method == "exact" and not shared:
            assert a.makespan == pytest.approx(opt, rel=1e-9)


def test_lower_bound_when_shared_packages_link_depots() -> None:
    # group {0, 1} (empty moves cost 1000) and group {2}; packages 3 and 4 go only
    # 0 -> g -> 1; the shared package 5 (1 -> 5 -> 0, or from depot 2 at 50) carries the
    # UAV of the first group back cheaply: 0 -> 3 -> 1 -> 5 -> 0 -> 4 -> 1 costs 6
    t = np.full((7, 7), INF)
    np.fill_diagonal(t, 0.0)
    t[0, 1] = t[1, 0] = 1000.0
    t[0, 3] = t[3, 1] = t[0, 4] = t[4, 1] = t[1, 5] = t[5, 0] = 1.0
    t[2, 5] = t[5, 2] = 50.0
    t[2, 6] = t[6, 2] = 1.0
    depots, packages = [0, 1, 2], [3, 4, 5, 6]
    opt = brute_optimum(t, depots, packages, 2)
    assert opt == 6.0
    for method in ("mct", "exact"):
        a = allocate(t, depots, packages, 2, method=method)
        check(t, depots, packages, 2, a)
        assert a.makespan == opt
        assert a.lower_bound <= opt
        assert a.lower_bound == pytest.approx(opt)  # the trip bound is only 2
