"""The min-cost circulation (P1) and its hub relaxation against networkx."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from _alloc_helpers import euclid_instance

from uavhitch.allocation import validate_instance
from uavhitch.allocation.circulation import _same_times, cost_scale, min_cost_circulation
from uavhitch.allocation.model import WalkModel


def _nx_cost(t: np.ndarray, depots: list[int], packages: list[int], hub: int | None) -> int:
    """Optimal cost of P1 (or the hub relaxation) built directly with networkx."""
    g = nx.DiGraph()
    for d in depots:
        g.add_node(("d", d), demand=0)
    for p in packages:
        g.add_node(("in", p), demand=1)
        g.add_node(("out", p), demand=-1)
        for d in depots:
            g.add_edge(("d", d), ("in", p), capacity=1, weight=int(t[d, p]))
            g.add_edge(("out", p), ("d", d), capacity=1, weight=int(t[p, d]))
    for a in depots:
        for b in depots:
            if a != b:
                g.add_edge(("d", a), ("d", b), weight=int(t[a, b]))
    if hub is not None:
        g.add_node("S_in", demand=0)
        g.add_node("S_out", demand=0)
        g.add_edge("S_in", "S_out", capacity=hub, weight=0)
        for d in depots:
            g.add_edge("S_out", ("d", d), weight=0)
            g.add_edge(("d", d), "S_in", weight=0)
    return int(nx.min_cost_flow_cost(g))


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("hub", [None, 1, 3])
def test_matches_networkx(seed: int, hub: int | None) -> None:
    rng = np.random.default_rng(seed)
    m, k = int(rng.integers(3, 25)), int(rng.integers(1, 5))
    t, depots, packages = euclid_instance(m, k, seed=seed, asym=0.8)
    t = np.rint(t)  # integer times: the scaled problem is exact
    inst = validate_instance(t, depots, packages, hub or 1)
    model = WalkModel.build(inst)
    circ = min_cost_circulation(inst, model.dist, hub_capacity=hub)
    want = _nx_cost(t, depots, packages, hub)
    assert circ.scale == 1e6
    assert circ.integer_cost == 10**6 * want
    assert circ.cost == pytest.approx(want, abs=1e-6)
    # the solution satisfies P1: every package in/out once, depots balanced
    _assert_balanced(circ, k)
    assert circ.starts.sum() <= (hub or 0)


def _assert_balanced(circ, k: int) -> None:  # type: ignore[no-untyped-def]
    """Every package entered and left once; every depot's flow conserved."""
    assert (circ.source >= 0).all() and (circ.sink >= 0).all()
    bal = np.zeros(k, dtype=np.int64)
    np.add.at(bal, circ.source, -1)
    np.add.at(bal, circ.sink, 1)
    bal += circ.empty.sum(axis=0) - circ.empty.sum(axis=1)
    bal += circ.starts - circ.ends
    assert (bal == 0).all()


def test_hub_relaxation_is_cheaper_than_closed_circulation() -> None:
    # one package served d0 -> g -> d1 cheaply, but d1 -> d0 is long
    t = np.array([[0, 100, 1], [100, 0, 50], [50, 1, 0]], float)
    inst = validate_instance(t, [0, 1], [2], 1)
    model = WalkModel.build(inst)
    closed = min_cost_circulation(inst, model.dist)
    hub = min_cost_circulation(inst, model.dist, hub_capacity=1)
    assert closed.cost == 51.0  # 0 -> g -> 0 (1 + 50) beats 0 -> g -> 1 -> 0 (102)
    assert hub.cost == 2.0  # the open walk 0 -> g -> 1


def test_floor_rounding_never_exceeds_real_cost() -> None:
    t, depots, packages = euclid_instance(30, 3, seed=4, asym=0.5)
    t = t + 0.0004  # sub-millisecond parts that rounding would move
    inst = validate_instance(t, depots, packages, 2)
    model = WalkModel.build(inst)
    lo = min_cost_circulation(inst, model.dist, hub_capacity=2, rounding="floor")
    assert lo.integer_cost / lo.scale <= lo.cost


def test_scale_shrinks_against_overflow() -> None:
    assert cost_scale(10.0, 100, 100) == 1e6
    s = cost_scale(1e12, 10_000, 10_000)
    assert s < 1e6
    assert 1e12 * s * 10_001 * 10_001 <= 2**62 * 1.000001


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("hub", [None, 2])
def test_parcels_at_one_address_share_nodes_with_the_same_optimum(
    seed: int, hub: int | None
) -> None:
    """Packages with identical times (several parcels per address) are solved as one
    entry and one exit node carrying all their units: the optimum is networkx's on the
    graph with a node pair per package, and every package gets a depot each way."""
    rng = np.random.default_rng(100 + seed)
    m0, k = int(rng.integers(2, 8)), int(rng.integers(1, 4))
    t0, depots, packages = euclid_instance(m0, k, seed=seed, asym=0.6)
    # repeat some packages: copies of their rows and columns
    copies = (
        packages + rng.choice(packages, size=int(rng.integers(1, 3 * m0)), replace=True).tolist()
    )
    idx = np.asarray(depots + copies)
    t = np.rint(t0[np.ix_(idx, idx)])
    np.fill_diagonal(t, 0.0)
    dep = list(range(k))
    pkg = list(range(k, idx.size))
    inst = validate_instance(t, dep, pkg, hub or 1)
    group, first, count = _same_times(inst.t_dg, inst.t_gd)
    assert first.size == m0 and count.sum() == len(pkg)  # one group per address
    assert np.array_equal(group[first], np.arange(m0))
    model = WalkModel.build(inst)
    circ = min_cost_circulation(inst, model.dist, hub_capacity=hub)
    assert circ.integer_cost == 10**6 * _nx_cost(t, dep, pkg, hub)
    assert (circ.source >= 0).all() and (circ.sink >= 0).all()
    real = (
        t[circ.source, np.asarray(pkg)].sum()
        + t[np.asarray(pkg), circ.sink].sum()
        + (circ.empty * np.where(circ.empty > 0, model.dist, 0.0)).sum()
    )
    assert circ.cost == pytest.approx(real)
    assert circ.cost == pytest.approx(circ.integer_cost / 10**6)


def _priced_instance(seed: int) -> tuple[np.ndarray, list[int], list[int]]:
    """Asymmetric times with ride-like shortcuts, unreachable pairs and parcels at one
    address: the cheapest few arcs per package are often not the optimum's."""
    rng = np.random.default_rng(seed)
    m, k = int(rng.integers(20, 70)), int(rng.integers(3, 9))
    t, depots, packages = euclid_instance(m, k, seed=seed, asym=1.5)
    dg = np.ix_(depots, packages)
    gd = np.ix_(packages, depots)
    t[dg] *= np.where(rng.random((k, m)) < 0.15, 0.3, 1.0)  # a ride from some depots
    t[dg] = np.where(rng.random((k, m)) < 0.2, np.inf, t[dg])
    t[gd] = np.where(rng.random((m, k)) < 0.2, np.inf, t[gd])
    for p in range(0, m - 1, 7):  # a few parcels at the address of the one before
        a, b = packages[p], packages[p + 1]
        t[b, :], t[:, b] = t[a, :], t[:, a]
        t[b, b] = t[a, a] = 0.0
        t[a, b] = t[b, a] = 0.0
    # every package keeps one finite way in and out
    for j, p in enumerate(packages):
        t[depots[j % k], p] = min(t[depots[j % k], p], 9_000.0)
        t[p, depots[(j + 1) % k]] = min(t[p, depots[(j + 1) % k]], 9_000.0)
    return np.rint(t), depots, packages


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("hub", [None, 2])
def test_priced_solve_reaches_the_optimum_of_all_arcs(
    seed: int, hub: int | None, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Candidate arcs + pricing: the integer optimum of the whole problem, a valid flow."""
    import uavhitch.allocation.circulation as circulation

    t, depots, packages = _priced_instance(seed)
    inst = validate_instance(t, depots, packages, hub or 1)
    dist = WalkModel.build(inst).dist
    monkeypatch.setattr(circulation, "_PRICE_MIN_ARCS", 10**12)  # all arcs at once
    whole = min_cost_circulation(inst, dist, hub_capacity=hub)
    monkeypatch.setattr(circulation, "_PRICE_MIN_ARCS", 0)
    monkeypatch.setattr(circulation, "_CANDIDATES", 1)
    priced = min_cost_circulation(inst, dist, hub_capacity=hub)
    assert priced.integer_cost == whole.integer_cost
    assert priced.cost == pytest.approx(whole.cost, rel=1e-9)
    _assert_balanced(priced, len(depots))
    m = len(packages)
    assert np.isfinite(inst.t_dg[priced.source, np.arange(m)]).all()
    assert np.isfinite(inst.t_gd[np.arange(m), priced.sink]).all()


def test_pricing_rejects_restricted_optima_that_are_not_optimal(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The negative-cycle check fires (the restricted optimum is not always optimal),
    and never on the optimum of all the arcs."""
    import uavhitch.allocation.circulation as circulation

    verdicts: list[bool] = []
    real = circulation._has_negative_cycle

    def record(arcs, flows):  # type: ignore[no-untyped-def]
        verdicts.append(real(arcs, flows))
        return verdicts[-1]

    monkeypatch.setattr(circulation, "_has_negative_cycle", record)
    monkeypatch.setattr(circulation, "_PRICE_MIN_ARCS", 0)
    monkeypatch.setattr(circulation, "_CANDIDATES", 1)
    for seed in range(12):
        t, depots, packages = _priced_instance(seed)
        inst = validate_instance(t, depots, packages, 2)
        min_cost_circulation(inst, WalkModel.build(inst).dist, hub_capacity=2)
    assert True in verdicts and False in verdicts
    # the optimum over all arcs has no negative residual cycle
    t, depots, packages = _priced_instance(3)
    inst = validate_instance(t, depots, packages, 2)
    dist = WalkModel.build(inst).dist
    seen: list[tuple[object, np.ndarray]] = []
    solve = circulation._solve

    def keep(arcs, sel, supplies):  # type: ignore[no-untyped-def]
        out = solve(arcs, None, supplies)
        seen.append((arcs, out[0]))
        return out

    monkeypatch.setattr(circulation, "_solve", keep)
    min_cost_circulation(inst, dist, hub_capacity=2)
    assert seen and all(not real(a, f) for a, f in seen)  # type: ignore[arg-type]
