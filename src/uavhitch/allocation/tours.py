"""Algorithm 2, lines 3–11: components of the circulation, merging, Euler tour.

The support of an integral circulation is a directed multigraph on the depots in which
every package is one edge ``d -> d'`` (its subtask ``(d, g, d')``) and every empty move
is an edge labelled ``None``. Every depot has in-degree = out-degree, so each weakly
connected component is Eulerian. Components are merged by adding the two empty moves
``d -> d'`` and ``d' -> d`` of the cheapest ``w[d, d'] + w[d', d]`` between depots of
different components (repeatedly, i.e. Kruskal on the component graph), which keeps
the graph balanced; Hierholzer's algorithm then gives the closed tour ``T``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavhitch.allocation.circulation import Circulation
from uavhitch.errors import InfeasibleError

__all__ = ["GiantTour", "giant_tour"]


@dataclass(frozen=True, eq=False)
class GiantTour:
    """The closed tour ``T`` of Algorithm 2, as parallel arrays in tour order.

    Attributes
    ----------
    tail, head
        Local depots where each item starts / ends (``tail[i+1] == head[i]``, cyclic).
    package
        Local package of each item, -1 for an empty move (along the closure ``D``).
    cost
        Item costs ``w[d, g] + w[g, d']`` or ``D[d, d']``.
    n_merges
        ``alpha``: the number of component merges.
    merge_cost
        The total cost added by the merges.
    """

    tail: np.ndarray
    head: np.ndarray
    package: np.ndarray
    cost: np.ndarray
    n_merges: int
    merge_cost: float

    @property
    def total(self) -> float:
        """``|T|``: the total cost of the tour."""
        return float(self.cost.sum())


def _find(parent: list[int], x: int) -> int:
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


def giant_tour(
    circ: Circulation, t_dg: np.ndarray, t_gd: np.ndarray, dist: np.ndarray
) -> GiantTour:
    """Merge the components of ``circ`` and return an Euler tour through all of them.

    Parameters
    ----------
    circ
        A closed circulation (no hub flow).
    t_dg, t_gd
        Depot-package and package-depot times.
    dist
        Empty-move closure ``D``.

    Returns
    -------
    GiantTour

    Raises
    ------
    InfeasibleError
        If two components cannot be joined by finite empty moves.
    """
    k = dist.shape[0]
    m = circ.source.size
    pk = np.arange(m)
    e_t, e_h = np.nonzero(circ.empty)
    reps = circ.empty[e_t, e_h]
    tail = np.concatenate([circ.source, np.repeat(e_t, reps)]).astype(np.int64)
    head = np.concatenate([circ.sink, np.repeat(e_h, reps)]).astype(np.int64)
    package = np.concatenate([pk, np.full(int(reps.sum()), -1)]).astype(np.int64)
    cost = np.concatenate(
        [t_dg[circ.source, pk] + t_gd[pk, circ.sink], np.repeat(dist[e_t, e_h], reps)]
    )

    # components of the used depots (Alg. 2, line 3)
    parent = list(range(k))
    used = np.zeros(k, dtype=bool)
    used[tail] = True
    used[head] = True
    for a, b in zip(tail.tolist(), head.tolist(), strict=True):
        ra, rb = _find(parent, a), _find(parent, b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    # merge through the cheapest depot pairs (Alg. 2, lines 4–10): Kruskal on pair costs
    used_idx = np.flatnonzero(used)
    n_comp = len({_find(parent, int(d)) for d in used_idx})
    extra_t: list[int] = []
    extra_h: list[int] = []
    merge_cost = 0.0
    if n_comp > 1:
        pair = dist + dist.T
        ii, jj = np.triu_indices(k, 1)
        keep = used[ii] & used[jj]
        ii, jj = ii[keep], jj[keep]
        pc = pair[ii, jj]
        order = np.lexsort((jj, ii, pc))
        for o in order.tolist():
            a, b = int(ii[o]), int(jj[o])
            ra, rb = _find(parent, a), _find(parent, b)
            if ra == rb:
                continue
            if not np.isfinite(pc[o]):
                break
            parent[max(ra, rb)] = min(ra, rb)
            extra_t += [a, b]
            extra_h += [b, a]
            merge_cost += float(pc[o])
            n_comp -= 1
            if n_comp == 1:
                break
        if n_comp > 1:
            raise InfeasibleError(
                "the circulation's components cannot be joined: some depots cannot reach "
                "each other by empty moves"
            )
    n_merges = len(extra_t) // 2
    if extra_t:
        et = np.asarray(extra_t, dtype=np.int64)
        eh = np.asarray(extra_h, dtype=np.int64)
        tail = np.concatenate([tail, et])
        head = np.concatenate([head, eh])
        package = np.concatenate([package, np.full(et.size, -1, dtype=np.int64)])
        cost = np.concatenate([cost, dist[et, eh]])

    # Euler tour (Alg. 2, line 11), Hierholzer, deterministic: edges leave in index order
    n_e = tail.size
    order_e = np.lexsort((np.arange(n_e), tail))
    adj: list[list[int]] = [[] for _ in range(k)]
    for e in order_e[::-1].tolist():
        adj[int(tail[e])].append(e)
    start = int(tail[order_e[0]])
    stack: list[tuple[int, int]] = [(start, -1)]
    circuit: list[int] = []
    while stack:
        v, e = stack[-1]
        if adj[v]:
            e2 = adj[v].pop()
            stack.append((int(head[e2]), e2))
        else:
            stack.pop()
            if e >= 0:
                circuit.append(e)
    circuit.reverse()
    if len(circuit) != n_e:
        raise InfeasibleError("internal error: the merged circulation is not connected")
    idx = np.asarray(circuit, dtype=np.int64)
    return GiantTour(
        tail=tail[idx],
        head=head[idx],
        package=package[idx],
        cost=cost[idx],
        n_merges=n_merges,
        merge_cost=merge_cost,
    )
