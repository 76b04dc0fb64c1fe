"""Passage times in blocks: Layer 1's input without a packages × packages array.

A plain data type shared by the estimate that produces it
(:func:`uavhitch.planning.passage_times`) and the allocation that reads it
(:func:`uavhitch.allocation.allocate`); it depends on neither.

Layer 1 reads only depot-to-package, package-to-depot and depot-to-depot times
(Algorithm 2 never moves a UAV from a package straight to another package). A
:class:`PassageTimes` holds exactly these three blocks, ``(K, K)``, ``(K, M)`` and
``(M, K)``, and stands for the square matrix over the points ``0..K-1`` (depots) and
``K..K+M-1`` (packages) whose package-to-package entries are ``inf`` and whose
diagonal is 0. :func:`uavhitch.allocation.allocate` takes it wherever it takes that
matrix, so that 100,000 packages need megabytes, not the 80 GB of the dense matrix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, overload

import numpy as np

from uavhitch.errors import InvalidInputError

__all__ = ["PassageTimes"]


@dataclass(frozen=True, eq=False)
class PassageTimes:
    """Depot/package blocks of a passage-time matrix (module docstring).

    Parameters
    ----------
    dd
        ``(K, K)`` depot-to-depot times (the diagonal is read as 0).
    dg
        ``(K, M)`` depot-to-package times.
    gd
        ``(M, K)`` package-to-depot times.

    Examples
    --------
    >>> import numpy as np
    >>> t = PassageTimes(np.zeros((1, 1)), np.array([[3.0, 4.0]]), np.array([[5.0], [6.0]]))
    >>> t.shape, t[0, 2], t[1, 0], t[1, 2]
    ((3, 3), 4.0, 5.0, inf)
    """

    dd: np.ndarray
    dg: np.ndarray
    gd: np.ndarray

    def __post_init__(self) -> None:
        dd = np.array(self.dd, dtype=np.float64)
        dg = np.asarray(self.dg, dtype=np.float64)
        gd = np.asarray(self.gd, dtype=np.float64)
        if dd.ndim != 2 or dd.shape[0] != dd.shape[1]:
            raise InvalidInputError(f"PassageTimes.dd must be square (K, K), got {dd.shape}")
        k = dd.shape[0]
        if dg.ndim != 2 or dg.shape[0] != k:
            raise InvalidInputError(f"PassageTimes.dg must be (K={k}, M), got {dg.shape}")
        m = dg.shape[1]
        if gd.shape != (m, k):
            raise InvalidInputError(f"PassageTimes.gd must be (M={m}, K={k}), got {gd.shape}")
        np.fill_diagonal(dd, 0.0)
        for a in (dd, dg, gd):
            a.setflags(write=False)
        object.__setattr__(self, "dd", dd)
        object.__setattr__(self, "dg", dg)
        object.__setattr__(self, "gd", gd)

    @property
    def n_depots(self) -> int:
        """``K``."""
        return int(self.dd.shape[0])

    @property
    def n_packages(self) -> int:
        """``M``."""
        return int(self.dg.shape[1])

    @property
    def shape(self) -> tuple[int, int]:
        """``(K+M, K+M)``, the shape of the matrix these blocks stand for."""
        n = self.n_depots + self.n_packages
        return (n, n)

    @property
    def nbytes(self) -> int:
        """Bytes held by the three blocks."""
        return int(self.dd.nbytes + self.dg.nbytes + self.gd.nbytes)

    @overload
    def __getitem__(self, key: tuple[int, int]) -> float: ...

    @overload
    def __getitem__(self, key: tuple[Any, Any]) -> Any: ...

    def __getitem__(self, key: tuple[Any, Any]) -> Any:
        """``times[u, v]`` for point indices: two integers give a float; integer arrays
        broadcast as in numpy's fancy indexing (package-to-package ``inf``, ``u == v`` 0)."""
        u, v = key
        k, n = self.n_depots, self.shape[0]
        if np.ndim(u) == 0 and np.ndim(v) == 0:
            u, v = int(u), int(v)
            if not (0 <= u < n and 0 <= v < n):
                raise IndexError(f"point index out of range 0..{n - 1}: {key!r}")
            if u == v:
                return 0.0
            if u < k:
                return float(self.dd[u, v]) if v < k else float(self.dg[u, v - k])
            return float(self.gd[u - k, v]) if v < k else math.inf
        uu, vv = np.broadcast_arrays(np.asarray(u, dtype=np.int64), np.asarray(v, dtype=np.int64))
        if ((uu < 0) | (uu >= n) | (vv < 0) | (vv >= n)).any():
            raise IndexError(f"point index out of range 0..{n - 1}")
        out = np.full(uu.shape, math.inf)
        du, dv = uu < k, vv < k
        sel = du & dv
        out[sel] = self.dd[uu[sel], vv[sel]]
        sel = du & ~dv
        out[sel] = self.dg[uu[sel], vv[sel] - k]
        sel = ~du & dv
        out[sel] = self.gd[uu[sel] - k, vv[sel]]
        out[uu == vv] = 0.0
        return out

    def take(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """The sub-matrix ``times[np.ix_(rows, cols)]`` (point indices)."""
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        cols = np.asarray(cols, dtype=np.int64).reshape(-1)
        k = self.n_depots
        out = np.full((rows.size, cols.size), math.inf)
        rd, cd = rows < k, cols < k
        ri, ci = np.flatnonzero(rd), np.flatnonzero(cd)
        rp, cp = np.flatnonzero(~rd), np.flatnonzero(~cd)
        out[np.ix_(ri, ci)] = self.dd[np.ix_(rows[ri], cols[ci])]
        out[np.ix_(ri, cp)] = self.dg[np.ix_(rows[ri], cols[cp] - k)]
        out[np.ix_(rp, ci)] = self.gd[np.ix_(rows[rp] - k, cols[ci])]
        out[rows[:, None] == cols[None, :]] = 0.0
        return out

    def dense(self) -> np.ndarray:
        """The full ``(K+M, K+M)`` matrix (``8 (K+M)^2`` bytes: small instances only)."""
        k = self.n_depots
        out = np.full(self.shape, math.inf)
        out[:k, :k] = self.dd
        out[:k, k:] = self.dg
        out[k:, :k] = self.gd
        np.fill_diagonal(out, 0.0)
        return out

    def where_finite(self, fallback: PassageTimes) -> PassageTimes:
        """These times where finite, else ``fallback``'s (``numpy.where`` per block)."""
        if fallback.shape != self.shape:
            raise InvalidInputError("PassageTimes.where_finite needs blocks of the same shape")
        return PassageTimes(
            np.where(np.isfinite(self.dd), self.dd, fallback.dd),
            np.where(np.isfinite(self.dg), self.dg, fallback.dg),
            np.where(np.isfinite(self.gd), self.gd, fallback.gd),
        )
