"""The former construction of the search space's ride table and static bounds.

Kept only to check the vectorised construction of :mod:`uavhitch.planning.space`
against it (``tests/planning/test_planning_space.py``): a Python double loop over
every route's stop pairs into a dict, and the all-pairs Dijkstra over a COO matrix
whose duplicate entries keep their least value.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from uavhitch.planning.space import SearchSpace


def reference_rides(space: SearchSpace) -> dict[str, np.ndarray]:
    """The ride-edge arrays as the former ``SearchSpace._build`` made them."""
    best: dict[tuple[int, int], tuple[float, float, float, int, int, int]] = {}
    for ri, r in enumerate(space.routes):
        for a in range(len(r.stops) - 1):
            w = float(r.wait[a]) if r.wait is not None else float(space.wait[r.stops[a]])
            for b in range(a + 1, len(r.stops)):
                key = (r.stops[a], r.stops[b])
                dt = float(r.times[b] - r.times[a])
                if key not in best or w + dt < best[key][0]:
                    best[key] = (w + dt, dt, w, ri, a, b)
    keys = sorted(best)
    return {
        "ride_from": np.asarray([k[0] for k in keys], dtype=np.int64),
        "ride_to": np.asarray([k[1] for k in keys], dtype=np.int64),
        "ride_dt": np.asarray([best[k][1] for k in keys], dtype=float),
        "ride_wait": np.asarray([best[k][2] for k in keys], dtype=float),
        "ride_route": np.asarray([best[k][3] for k in keys], dtype=np.int64),
        "ride_pos": (
            np.asarray([[best[k][4], best[k][5]] for k in keys], dtype=np.int64)
            if keys
            else np.zeros((0, 2), np.int64)
        ),
    }


def _min_csr(coo: sp.coo_matrix, n: int) -> sp.csr_matrix:
    order = np.lexsort((coo.data, coo.col, coo.row))
    r, c, d = coo.row[order], coo.col[order], coo.data[order]
    first = np.ones(r.size, dtype=bool)
    first[1:] = (r[1:] != r[:-1]) | (c[1:] != c[:-1])
    return sp.csr_matrix((d[first], (r[first], c[first])), shape=(n, n))


def reference_bounds(space: SearchSpace) -> tuple[np.ndarray, np.ndarray]:
    """``(lb_time_ii, lb_flight_ii)`` as the former ``SearchSpace._build`` made them."""
    n_i = space.n_interchanges
    if not n_i:
        return np.zeros((0, 0)), np.zeros((0, 0))
    rides = reference_rides(space)
    e_from, e_to = rides["ride_from"], rides["ride_to"]
    rows = np.repeat(np.arange(n_i), n_i)
    cols = np.tile(np.arange(n_i), n_i)
    ride_time = rides["ride_dt"] + rides["ride_wait"]
    fly = space.fly_ii
    t_graph = sp.coo_matrix(
        (
            np.concatenate([fly.ravel(), ride_time]),
            (np.concatenate([rows, e_from]), np.concatenate([cols, e_to])),
        ),
        shape=(n_i, n_i),
    )
    f_graph = sp.coo_matrix(
        (
            np.concatenate([fly.ravel(), np.zeros(ride_time.size)]),
            (np.concatenate([rows, e_from]), np.concatenate([cols, e_to])),
        ),
        shape=(n_i, n_i),
    )
    return (
        dijkstra(_min_csr(t_graph, n_i), directed=True),
        dijkstra(_min_csr(f_graph, n_i), directed=True),
    )
