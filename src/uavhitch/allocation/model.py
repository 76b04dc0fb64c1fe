"""The free-depot UAV walk model shared by the Layer 1 algorithms.

A UAV's task list ``P_n = d_1 g_1 d_2 g_2 ... d_k g_k d_{k+1}`` (paper, Sec. IV) costs
``sum_i w[d_i, g_i] + w[g_i, d_{i+1}]`` plus the empty moves between depots it makes.
Each UAV may start at any depot and end at any depot. For a fixed *order* of packages
the best depots are independent choices, so the cost of an order is

``start[g_1] + sum_i link(g_i, g_{i+1}) + end[g_k]``

with ``start[g] = min_d w[d, g]``, ``end[g] = min_d w[g, d]`` and
``link(g, h) = min_{d, d'} w[g, d] + D[d, d'] + w[d', h]``, ``D`` being the shortest
empty-move times between depots (Floyd-Warshall closure of the depot block of ``w``).
:class:`WalkModel` evaluates these costs (vectorised over many candidate links) and
turns an order back into subtasks ``(d, g, d')`` and empty moves ``(d, None, d')``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uavhitch.allocation._validate import Instance

__all__ = ["Subtask", "WalkModel", "depot_closure"]

Subtask = tuple[int, int | None, int]

DENSE_LIMIT = 1500  # precompute all M^2 links (<= 18 MB) up to this many packages


def depot_closure(t_dd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shortest empty-move times between depots and the next hop on each path.

    Parameters
    ----------
    t_dd
        ``(K, K)`` direct depot-to-depot times (``inf`` where there is no move).

    Returns
    -------
    dist, nxt
        ``dist[a, b]`` the shortest chain of empty moves from ``a`` to ``b`` (0 on the
        diagonal) and ``nxt[a, b]`` the first depot after ``a`` on it (-1 if none).
    """
    k = t_dd.shape[0]
    dist = np.array(t_dd, dtype=np.float64, copy=True)
    np.fill_diagonal(dist, 0.0)
    nxt = np.where(np.isfinite(dist), np.arange(k)[None, :], -1).astype(np.int64)
    for via in range(k):
        cand = dist[:, via : via + 1] + dist[via : via + 1, :]
        better = cand < dist
        if better.any():
            dist = np.where(better, cand, dist)
            nxt = np.where(better, nxt[:, via : via + 1], nxt)
    return dist, nxt


@dataclass(frozen=True, eq=False)
class WalkModel:
    """Costs of package orders with free depot choice (see the module docstring).

    Local package ``M`` doubles as the START sentinel in ``a_ext`` rows and as the END
    sentinel in ``b_ext`` columns, so ``link(M, g) = start[g]``, ``link(g, M) = end[g]``
    and ``link(M, M) = 0``.
    """

    inst: Instance
    dist: np.ndarray  # (K, K) empty-move closure
    nxt: np.ndarray  # (K, K) next hop
    a_ext: np.ndarray  # (M+1, K): a[g, d] = min_d0 w[g, d0] + D[d0, d]; row M = 0
    a_arg: np.ndarray  # (M, K): the return depot d0 realising a[g, d]
    b_ext: np.ndarray  # (K, M+1): w[d, g]; column M = 0
    dense: np.ndarray | None = None  # (M+1, M+1) all links when M <= DENSE_LIMIT

    @classmethod
    def build(cls, inst: Instance) -> WalkModel:
        """Precompute the closure and the link tables of ``inst``."""
        dist, nxt = depot_closure(inst.t_dd)
        m, k = inst.t_gd.shape
        # a[g, d] = min_d0 t_gd[g, d0] + dist[d0, d]  -- (M, K, K) in chunks, once per
        # distinct row of t_gd (parcels at one address share it)
        from uavhitch.allocation.circulation import row_groups

        group, first = row_groups(inst.t_gd) if m else (np.zeros(0, np.int64),) * 2
        rows = inst.t_gd[first]
        u = rows.shape[0]
        a_u = np.empty((u, k))
        arg_u = np.empty((u, k), dtype=np.int64)
        chunk = max(1, 2_000_000 // max(1, k * k))
        for s in range(0, u, chunk):
            blk = rows[s : s + chunk, :, None] + dist[None, :, :]
            arg_u[s : s + chunk] = np.argmin(blk, axis=1)
            a_u[s : s + chunk] = np.take_along_axis(blk, arg_u[s : s + chunk, None, :], 1)[:, 0]
        a = a_u[group] if u < m else a_u
        a_arg = arg_u[group] if u < m else arg_u
        a_ext = np.vstack([a, np.zeros((1, k))])
        b_ext = np.hstack([inst.t_dg, np.zeros((k, 1))])
        for x in (dist, nxt, a_ext, a_arg, b_ext):
            x.setflags(write=False)
        return cls(inst=inst, dist=dist, nxt=nxt, a_ext=a_ext, a_arg=a_arg, b_ext=b_ext)

    def with_dense(self) -> WalkModel:
        """This model with the full link table precomputed, if ``M <= DENSE_LIMIT``."""
        m, k = self.inst.n_packages, self.inst.n_depots
        if self.dense is not None or m > DENSE_LIMIT:
            return self
        dense = self.a_ext[:, 0:1] + self.b_ext[0:1, :]
        tmp = np.empty_like(dense)
        for d in range(1, k):
            np.add(self.a_ext[:, d : d + 1], self.b_ext[d : d + 1, :], out=tmp)
            np.minimum(dense, tmp, out=dense)
        dense.setflags(write=False)
        return WalkModel(
            inst=self.inst,
            dist=self.dist,
            nxt=self.nxt,
            a_ext=self.a_ext,
            a_arg=self.a_arg,
            b_ext=self.b_ext,
            dense=dense,
        )

    @property
    def link_cost(self) -> int:
        """Elementary operations per link evaluation (1 dense, ``K`` otherwise)."""
        return 1 if self.dense is not None else int(self.a_ext.shape[1])

    @property
    def sentinel(self) -> int:
        """The START/END sentinel index (``M``)."""
        return self.inst.n_packages

    def links(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """``link(p[i], q[i])`` for paired arrays (sentinel ``M`` allowed)."""
        if self.dense is not None:
            return self.dense[p, q]
        return np.min(self.a_ext[p] + self.b_ext[:, q].T, axis=1)

    def link_matrix(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """``link(p[i], q[j])`` for all pairs, shape ``(len(p), len(q))``."""
        if self.dense is not None:
            return self.dense[np.ix_(p, q)]
        out = np.empty((len(p), len(q)))
        k = self.a_ext.shape[1]
        chunk = max(1, 1_000_000 // max(1, k * max(1, len(q))))
        bq = self.b_ext[:, q]
        for s in range(0, len(p), chunk):
            out[s : s + chunk] = np.min(self.a_ext[p[s : s + chunk], :, None] + bq[None], axis=1)
        return out

    def order_cost(self, order: Sequence[int]) -> float:
        """Cost of one UAV serving ``order`` with the best depots (0 if empty)."""
        if len(order) == 0:
            return 0.0
        s = self.sentinel
        seq = np.concatenate([[s], np.asarray(order, dtype=np.int64), [s]])
        return float(self.links(seq[:-1], seq[1:]).sum())

    def empty_chain(self, a: int, b: int) -> list[Subtask]:
        """Empty moves along the shortest chain of depots from ``a`` to ``b``."""
        moves: list[Subtask] = []
        while a != b:
            h = int(self.nxt[a, b])
            moves.append((a, None, h))
            a = h
        return moves

    def subtasks(self, order: Sequence[int]) -> list[Subtask]:
        """Subtasks (local depot and package indices) of ``order`` with the best depots."""
        if len(order) == 0:
            return []
        inst = self.inst
        g = np.asarray(order, dtype=np.int64)
        # depot between consecutive packages (vectorised argmins), and the return depot
        d_next = np.argmin(self.a_ext[g[:-1]] + inst.t_dg[:, g[1:]].T, axis=1)
        ret = self.a_arg[g[:-1], d_next]
        starts = [int(np.argmin(inst.t_dg[:, g[0]])), *d_next.tolist()]
        rets = [*ret.tolist(), int(np.argmin(inst.t_gd[g[-1]]))]
        out: list[Subtask] = []
        for i, gi in enumerate(g.tolist()):
            out.append((starts[i], gi, rets[i]))
            if i + 1 < len(starts) and rets[i] != starts[i + 1]:
                out.extend(self.empty_chain(rets[i], starts[i + 1]))
        return out
