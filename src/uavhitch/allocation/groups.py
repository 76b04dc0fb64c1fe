"""Depot groups: Layer 1 when the depots cannot all reach each other by empty moves.

Algorithm 2 (paper, Sec. IV) needs every depot to reach every other one: the circulation
P1 must return each UAV to where a package started from, and the merge step joins
components by empty moves. With a short flight budget the passage-time matrix can split
the depots into parts that cannot reach each other; the whole allocation used to fail.

Here the depots are split into *groups*, the strongly connected components of the
graph of finite direct empty moves ``times[d, d']`` (inside a group the shortest chain of
empty moves between any two depots is finite and stays inside the group; it is emitted
as consecutive ``(d, None, d')`` subtasks, each a finite direct entry of ``times``).

The problem solved (it restricts the one of :mod:`uavhitch.allocation.bounds`): every
UAV works inside ONE depot group (all its depots in that group); a package ``g`` is
servable by group ``C`` when some ``d, d'`` in ``C`` have finite ``w[d, g] + w[g, d']``.

1. Packages no group serves are excluded with a reason: :data:`REASON_NO_ROUND_TRIP` when
   no finite way in or no finite way out exists at all, :func:`one_way_reason` when the
   ways in and out only connect depot groups that cannot reach each other again. (An
   open walk could still use such a package as a one-way transfer between groups; that
   is deliberately not done: the UAV would be stranded in another group.)
2. Groups served: if ``N`` is at least the number of groups with servable packages, all;
   otherwise greedy maximum coverage -- repeatedly the group serving the most packages
   not yet covered (ties: the group with the smallest depot index), so that as few
   packages as possible fail; the others fail with :func:`no_uav_reason`.
3. A package servable by several served groups goes to the group with its cheapest
   round trip (ties: smallest group); this choice is heuristic.
4. Fleet split: every group with packages gets one UAV, then each further UAV goes to the
   group whose makespan is currently the largest, which is re-solved with one more UAV
   (its makespan is made non-increasing in ``n`` by keeping the better of the ``n`` and
   ``n - 1`` solutions). For non-increasing per-group makespans ``h_C(n)`` this greedy
   rule is optimal for ``min max_C h_C(n_C)`` s.t. ``sum n_C <= N``. Proof: let ``n*`` be
   an optimal split of value ``L*``. Greedy gives a UAV to ``C`` only when
   ``h_C(n_C)`` is the current maximum; while that exceeds ``L*``,
   ``h_C(n_C) > L* >= h_C(n*_C)`` forces ``n_C < n*_C``, so ``n <= n*`` holds
   componentwise and the UAVs cannot run out before the maximum is ``<= L*``; and the
   maximum never increases. The loop stops early when the largest group cannot improve
   (its makespan equals its longest round trip, or it has as many UAVs as packages):
   then no split can lower the makespan, and the spare UAVs stay empty. With an exact
   per-group method (``"exact"``) the result is therefore optimal for the problem above
   whenever no package is servable by two groups (then the package-to-group choice is
   forced).

Lower bound (valid for the problem above, serving exactly the allocated set ``S``):
``max(trip, split, hub)``.

* ``trip = max_{g in S} min_{C serves g}`` (cheapest round trip of ``g`` inside ``C``).
* ``split = min over fleet splits of max_C a_C(n_C) / n_C``, computed by the same greedy
  rule (exact, since ``a_C(n) / n`` is non-increasing in ``n``). ``a_C(n)`` is the hub
  relaxation (:mod:`uavhitch.allocation.circulation`, hub capacity ``n``, costs rounded
  down) of the packages of ``S`` that only ``C`` can serve: the ``n_C`` walks of the
  UAVs of ``C`` closed through the hub are a feasible flow of it, so
  ``a_C(n_C) <= n_C * OPT``. If some package of ``S`` is servable by several groups,
  the UAVs of ``C`` may serve such packages between their own, so ``a_C`` is then
  computed with depot-to-depot costs that may also pass through any package point
  ``d -> g -> d'`` (dropping those packages from the walks keeps them feasible).
* ``hub``: only when packages are shared, the hub relaxation of all of ``S`` over all
  depots divided by ``N`` (the bound of :mod:`uavhitch.allocation.bounds`).
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from uavhitch.allocation._validate import REASON_NO_ROUND_TRIP, Instance
from uavhitch.allocation.circulation import min_cost_circulation
from uavhitch.allocation.model import Subtask, WalkModel, depot_closure
from uavhitch.passage import PassageTimes

__all__ = [
    "REASON_NO_ROUND_TRIP",
    "GroupedResult",
    "depot_groups",
    "no_uav_reason",
    "one_way_reason",
    "reasons_mapping",
    "solve_groups",
]

logger = logging.getLogger(__name__)

_SAFETY = 1e-12
_SHOW = 8  # depots listed per group in a reason


def _fmt_group(depots: Sequence[int]) -> str:
    ds = sorted(int(d) for d in depots)
    body = ", ".join(str(d) for d in ds[:_SHOW])
    return "{" + body + (", ..." if len(ds) > _SHOW else "") + "}"


def one_way_reason(from_groups: Sequence[Sequence[int]], to_groups: Sequence[Sequence[int]]) -> str:
    """Reason of a package reachable only one way between groups (caller's depot ids)."""
    fr = " ".join(_fmt_group(g) for g in from_groups)
    to = " ".join(_fmt_group(g) for g in to_groups)
    return (
        "unreachable: only one-way trips between depot groups that cannot reach each "
        f"other again (flown from depot group(s) {fr}, returns only to depot group(s) {to})"
    )


def no_uav_reason(groups: Sequence[Sequence[int]]) -> str:
    """Reason of a package whose depot group(s) got no UAV (caller's depot ids)."""
    return "no UAV available for the depot group " + " or ".join(_fmt_group(g) for g in groups)


def depot_groups(t_dd: np.ndarray) -> list[np.ndarray]:
    """Strongly connected components of the finite empty moves, by smallest depot.

    Parameters
    ----------
    t_dd
        ``(K, K)`` direct empty-move times (``inf`` where there is no move).

    Returns
    -------
    list of numpy.ndarray
        Sorted local depot indices of each group; groups ordered by their first depot.
    """
    k = t_dd.shape[0]
    adj = np.isfinite(t_dd) & ~np.eye(k, dtype=bool)
    n, labels = connected_components(csr_matrix(adj), directed=True, connection="strong")
    groups = [np.flatnonzero(labels == c) for c in range(n)]
    groups.sort(key=lambda g: int(g[0]))
    return groups


@dataclass(frozen=True)
class GroupedResult:
    """Outcome of :func:`solve_groups` (tours in the caller's indices)."""

    tours: list[tuple[Subtask, ...]]
    excluded: dict[int, str]  # caller's package index -> reason
    lower_bound: float
    flow_bound: float
    trip_bound: float
    proven_optimal: bool
    stats: dict[str, float]


def _sub_instance(inst: Instance, dep: np.ndarray, pkg: np.ndarray, n: int) -> Instance:
    t_dg = np.ascontiguousarray(inst.t_dg[np.ix_(dep, pkg)])
    t_gd = np.ascontiguousarray(inst.t_gd[np.ix_(pkg, dep)])
    t_dd = np.ascontiguousarray(inst.t_dd[np.ix_(dep, dep)])
    d, g = inst.depots[dep].copy(), inst.packages[pkg].copy()
    for a in (t_dg, t_gd, t_dd, d, g):
        a.setflags(write=False)
    return Instance(
        times=inst.times,
        depots=d,
        packages=g,
        unreachable=(),
        n_uavs=n,
        t_dg=t_dg,
        t_gd=t_gd,
        t_dd=t_dd,
    )


def _to_global(inst: Instance, tour: list[Subtask]) -> tuple[Subtask, ...]:
    dep, pkg = inst.depots, inst.packages
    return tuple((int(dep[a]), None if g is None else int(pkg[g]), int(dep[b])) for a, g, b in tour)


def _cost(times: np.ndarray | PassageTimes, tour: Sequence[Subtask]) -> float:
    total = 0.0
    for d, g, d2 in tour:
        total += float(times[d, d2]) if g is None else float(times[d, g] + times[g, d2])
    return total


def _greedy_split(values: Callable[[int, int], float], groups: list[int], n: int) -> dict[int, int]:
    """Min-max fleet split for non-increasing ``values(c, n_c)`` (module docstring)."""
    cnt = dict.fromkeys(groups, 1)
    cur = {c: values(c, 1) for c in groups}
    for _ in range(n - len(groups)):
        c = max(groups, key=lambda x: (cur[x], -x))
        cnt[c] += 1
        cur[c] = values(c, cnt[c])
    return cnt


def solve_groups(
    inst: Instance,
    groups: list[np.ndarray],
    solve: Callable[[WalkModel], tuple[list[list[Subtask]], bool, dict[str, float]]],
) -> GroupedResult:
    """Allocate an instance whose depots form several groups (module docstring).

    Parameters
    ----------
    inst
        The validated instance (packages with no finite way in or out already excluded).
    groups
        :func:`depot_groups` of ``inst.t_dd`` (at least two).
    solve
        Runs the allocation method on a group's model; returns the local tours, whether
        they are proven optimal for that group, and the method's counters.

    Returns
    -------
    GroupedResult
        ``tours`` has at most ``inst.n_uavs`` entries; every package of ``inst`` is in
        exactly one tour or in ``excluded`` (plus the packages of ``inst.unreachable``).
    """
    m, n_uav, times = inst.n_packages, inst.n_uavs, inst.times
    n_g = len(groups)
    caller_groups = [inst.depots[g].tolist() for g in groups]
    fin_in = np.isfinite(inst.t_dg)
    fin_out = np.isfinite(inst.t_gd)
    can = np.zeros((n_g, m), dtype=bool)
    rt = np.full((n_g, m), np.inf)
    reach_in = np.zeros((n_g, m), dtype=bool)
    reach_out = np.zeros((n_g, m), dtype=bool)
    for c, dep in enumerate(groups):
        reach_in[c] = fin_in[dep].any(axis=0)
        reach_out[c] = fin_out[:, dep].any(axis=1)
        can[c] = reach_in[c] & reach_out[c]
        rt[c] = inst.t_dg[dep].min(axis=0) + inst.t_gd[:, dep].min(axis=1)
    excluded: dict[int, str] = dict.fromkeys(inst.unreachable, REASON_NO_ROUND_TRIP)
    for g in np.flatnonzero(~can.any(axis=0)).tolist():
        fr = [caller_groups[c] for c in np.flatnonzero(reach_in[:, g]).tolist()]
        to = [caller_groups[c] for c in np.flatnonzero(reach_out[:, g]).tolist()]
        excluded[int(inst.packages[g])] = one_way_reason(fr, to)
    work = [c for c in range(n_g) if can[c].any()]
    if len(work) <= n_uav:
        served = work
    else:  # greedy maximum coverage of the packages
        covered = np.zeros(m, dtype=bool)
        served = []
        for _ in range(n_uav):
            gain = [int((can[c] & ~covered).sum()) if c not in served else -1 for c in work]
            c = work[int(np.argmax(gain))]  # argmax: first = smallest depot on ties
            served.append(c)
            covered |= can[c]
        served.sort()
    mask = np.zeros(n_g, dtype=bool)
    mask[served] = True
    rt_served = np.where(can & mask[:, None], rt, np.inf)
    owner = np.where(np.isfinite(rt_served).any(axis=0), np.argmin(rt_served, axis=0), -1)
    for g in np.flatnonzero((owner < 0) & can.any(axis=0)).tolist():
        excluded[int(inst.packages[g])] = no_uav_reason(
            [caller_groups[c] for c in np.flatnonzero(can[:, g]).tolist()]
        )
    active = [c for c in served if (owner == c).any()]
    if not active:
        return GroupedResult([], excluded, 0.0, 0.0, 0.0, False, {"depot_groups": float(n_g)})

    # per-group solves and the greedy fleet split (point 4 of the module docstring)
    models = {
        c: WalkModel.build(_sub_instance(inst, groups[c], np.flatnonzero(owner == c), 1))
        for c in active
    }
    best: dict[int, tuple[float, list[tuple[Subtask, ...]], bool, dict[str, float]]] = {}

    def run(c: int, n: int) -> float:
        model = models[c]
        model = dataclasses.replace(model, inst=dataclasses.replace(model.inst, n_uavs=n))
        local, proven, stats = solve(model)
        tours = [_to_global(model.inst, t) for t in local]
        ms = max((_cost(times, t) for t in tours), default=0.0)
        if c not in best or ms < best[c][0]:
            best[c] = (ms, tours, proven, stats)
        else:  # keep the better solution with fewer UAVs (non-increasing h_C)
            old = best[c]
            best[c] = (old[0], old[1], old[2] and proven, old[3])
        return best[c][0]

    trip_c = {c: float(rt[c, owner == c].max()) for c in active}
    n_c = dict.fromkeys(active, 1)
    for c in active:
        run(c, 1)
    spare = n_uav - len(active)
    while spare > 0:
        c = max(active, key=lambda x: (best[x][0], -x))
        if n_c[c] >= models[c].inst.n_packages or best[c][0] <= trip_c[c] * (1 + 1e-12):
            break  # the largest group cannot improve: neither can the makespan
        n_c[c] += 1
        spare -= 1
        run(c, n_c[c])
    tours: list[tuple[Subtask, ...]] = []
    stats: dict[str, float] = {}
    for c in active:
        _, tc, _, st = best[c]
        tours += list(tc) + [() for _ in range(n_c[c] - len(tc))]
        for key, v in st.items():
            stats[key] = (
                max(stats.get(key, v), v) if key.endswith("makespan") else (stats.get(key, 0.0) + v)
            )

    # lower bound (module docstring)
    served_pkg = owner >= 0
    shared = can.sum(axis=0) > 1
    any_shared = bool((shared & served_pkg).any())
    trips = np.where(can, rt, np.inf).min(axis=0)
    trip = float(trips[served_pkg].max())
    hub_in: dict[int, tuple[Instance, np.ndarray]] = {}
    for c, dep in enumerate(groups):
        excl = np.flatnonzero(served_pkg & can[c] & ~shared)
        if excl.size == 0:
            continue
        sub = _sub_instance(inst, dep, excl, n_uav)
        t_dd = sub.t_dd
        if any_shared:  # UAVs of C may pass through other package points in between
            via = np.min(inst.t_dg[dep][:, :, None] + inst.t_gd[:, dep][None, :, :], axis=1)
            t_dd = np.minimum(t_dd, via)
        hub_in[c] = (sub, depot_closure(t_dd)[0])
    hub_cache: dict[tuple[int, int], float] = {}

    def a_c(c: int, k: int) -> float:  # hub relaxation of C with k walks, / k
        sub, dist = hub_in[c]
        cap = min(k, sub.n_packages)  # more walks than packages cannot help
        if (c, cap) not in hub_cache:
            hub = min_cost_circulation(sub, dist, hub_capacity=cap, rounding="floor")
            hub_cache[c, cap] = max(hub.integer_cost / hub.scale * (1.0 - _SAFETY), 0.0)
        return hub_cache[c, cap] / k

    split = 0.0
    if hub_in:
        cnt = _greedy_split(a_c, sorted(hub_in), n_uav)
        split = max(a_c(c, cnt[c]) for c in hub_in)
    flow = split
    if any_shared:
        sub = _sub_instance(inst, np.arange(inst.n_depots), np.flatnonzero(served_pkg), n_uav)
        dist, _ = depot_closure(sub.t_dd)
        hub = min_cost_circulation(sub, dist, hub_capacity=n_uav, rounding="floor")
        flow = max(flow, hub.integer_cost / hub.scale / n_uav * (1.0 - _SAFETY))
    proven = not any_shared and all(best[c][2] for c in active)
    stats.update(
        {
            "depot_groups": float(n_g),
            "served_depot_groups": float(len(active)),
            "split_lower_bound": split,
        }
    )
    logger.info(
        "allocation over %d depot groups: %d served with UAVs %s, %d package(s) excluded",
        n_g,
        len(active),
        [n_c[c] for c in active],
        len(excluded),
    )
    return GroupedResult(
        tours=tours,
        excluded=excluded,
        lower_bound=max(trip, flow, 0.0),
        flow_bound=max(flow, 0.0),
        trip_bound=trip,
        proven_optimal=proven,
        stats=stats,
    )


def reasons_mapping(excluded: Mapping[int, str]) -> dict[int, str]:
    """``excluded`` as a plain dict sorted by package (picklable, deterministic)."""
    return {int(g): excluded[g] for g in sorted(excluded)}
