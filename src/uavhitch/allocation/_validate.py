"""Input checks for Layer 1 and the validated, depot/package-indexed instance.

Every problem found in one call is reported at once in a single
:class:`~uavhitch.errors.InvalidInputError`, whose message names each problem.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from uavhitch.errors import InvalidInputError, UnservableError

if TYPE_CHECKING:
    from uavhitch.passage import PassageTimes

# ``UnservableError`` lives in :mod:`uavhitch.errors`; it is re-exported here and from
# :mod:`uavhitch.allocation`, where it has always been importable.
__all__ = ["REASON_NO_ROUND_TRIP", "Instance", "UnservableError", "validate_instance"]

logger = logging.getLogger(__name__)


REASON_NO_ROUND_TRIP = "unreachable: no finite round trip depot -> package -> depot from any depot"


@dataclass(frozen=True, eq=False)
class Instance:
    """A validated Layer 1 instance in local indices.

    Depots are ``0..K-1`` (``depots[k]`` is the index into the caller's ``times``),
    packages ``0..M-1`` are the *reachable* packages (``packages[m]``); packages that no
    finite round trip serves are kept apart in ``unreachable`` (caller's indices).

    Attributes
    ----------
    times
        The caller's matrix (float64 view, not copied: only read during the call) or
        its :class:`~uavhitch.passage.PassageTimes` blocks.
    depots, packages
        Caller's indices of the depots and of the reachable packages.
    unreachable
        Caller's indices of packages without any finite round trip ``d -> g -> d'``.
    n_uavs
        Number of UAVs ``N``.
    t_dg, t_gd
        ``(K, M)`` depot-to-package and ``(M, K)`` package-to-depot passage times.
    t_dd
        ``(K, K)`` direct empty-move times (diagonal 0).
    """

    times: np.ndarray | PassageTimes
    depots: np.ndarray
    packages: np.ndarray
    unreachable: tuple[int, ...]
    n_uavs: int
    t_dg: np.ndarray
    t_gd: np.ndarray
    t_dd: np.ndarray

    def __post_init__(self) -> None:
        k, m = self.t_dg.shape
        if self.t_gd.shape != (m, k) or self.t_dd.shape != (k, k):
            raise InvalidInputError("instance arrays have inconsistent shapes")
        if self.n_uavs < 1:
            raise InvalidInputError(f"n_uavs must be >= 1, got {self.n_uavs}")

    @property
    def n_depots(self) -> int:
        """Number of depots ``K``."""
        return int(self.t_dg.shape[0])

    @property
    def n_packages(self) -> int:
        """Number of reachable packages ``M``."""
        return int(self.t_dg.shape[1])


def _index_list(name: str, values: Sequence[int], n: int, problems: list[str]) -> list[int]:
    out: list[int] = []
    try:
        items = list(values)
    except TypeError:
        problems.append(f"{name} must be a sequence of integer indices")
        return out
    for v in items:
        if isinstance(v, bool) or not isinstance(v, int | np.integer):
            problems.append(f"{name} contains a non-integer index {v!r}")
            continue
        iv = int(v)
        if not 0 <= iv < n:
            problems.append(f"{name} index {iv} is out of range for a {n}x{n} times matrix")
            continue
        out.append(iv)
    seen: set[int] = set()
    dups = sorted({v for v in out if v in seen or seen.add(v)})  # type: ignore[func-returns-value]
    if dups:
        problems.append(f"{name} contains duplicate indices {dups}")
    return out


def validate_instance(
    times: np.ndarray | PassageTimes, depots: Sequence[int], packages: Sequence[int], n_uavs: int
) -> Instance:
    """Check a Layer 1 instance and build its :class:`Instance`.

    Parameters
    ----------
    times
        Square matrix of estimated passage times (``>= 0``, ``inf`` for "no way"), or
        its depot/package blocks (:class:`~uavhitch.passage.PassageTimes`).
    depots, packages
        Disjoint lists of distinct indices into ``times``.
    n_uavs
        Number of UAVs, ``>= 1``.

    Returns
    -------
    Instance
        The validated instance; packages with no finite round trip are moved to
        ``unreachable`` (and logged), never dropped silently.

    Raises
    ------
    InvalidInputError
        Listing every problem found (shape, NaN, negative times, empty or bad index
        lists, a point that is both depot and package, ``n_uavs < 1``).
    UnservableError
        (an :class:`~uavhitch.errors.InfeasibleError`) if every package is unreachable.
    """
    from uavhitch.passage import PassageTimes

    problems: list[str] = []
    blocks = times if isinstance(times, PassageTimes) else None
    arr = np.zeros((0, 0))
    parts: tuple[tuple[str, np.ndarray], ...]
    if blocks is not None:
        n = blocks.shape[0]
        parts = (("dd", blocks.dd), ("dg", blocks.dg), ("gd", blocks.gd))
    else:
        try:
            arr = np.asarray(times, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"times must be a numeric square matrix ({exc})") from None
        if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
            raise InvalidInputError(f"times must be a square 2-D matrix, got shape {arr.shape}")
        n = arr.shape[0]
        parts = (("", arr),)
    for name, part in parts:
        where = f"times.{name}" if name else "times"
        if np.isnan(part).any():
            i, j = np.argwhere(np.isnan(part))[0]
            problems.append(f"{where} contains NaN (first at [{i}, {j}])")
        with np.errstate(invalid="ignore"):
            has_neg = bool((part < 0).any())
        if has_neg:
            with np.errstate(invalid="ignore"):
                i, j = np.argwhere(part < 0)[0]
            problems.append(
                f"{where} contains negative values (first {where}[{i}, {j}] = {part[i, j]})"
            )
    if isinstance(n_uavs, bool) or not isinstance(n_uavs, int | np.integer):
        problems.append(f"n_uavs must be an integer, got {n_uavs!r}")
    elif n_uavs < 1:
        problems.append(f"n_uavs must be >= 1, got {n_uavs}")
    dep = _index_list("depots", depots, n, problems)
    pkg = _index_list("packages", packages, n, problems)
    if not dep and not any(p.startswith("depots") for p in problems):
        problems.append("depots is empty: at least one depot is needed")
    if not pkg and not any(p.startswith("packages") for p in problems):
        problems.append("packages is empty: at least one package is needed")
    both = sorted(set(dep) & set(pkg))
    if both:
        problems.append(f"points {both} are both depot and package")
    if problems:
        if len(problems) == 1:
            raise InvalidInputError(f"invalid allocation input: {problems[0]}")
        raise InvalidInputError(
            "invalid allocation input:\n" + "\n".join(f"  - {p}" for p in problems)
        )
    d = np.asarray(dep, dtype=np.int64)
    g = np.asarray(pkg, dtype=np.int64)
    if blocks is not None:
        t_dg, t_gd = blocks.take(d, g), blocks.take(g, d)
    else:
        t_dg, t_gd = arr[np.ix_(d, g)], arr[np.ix_(g, d)]
    ok = np.isfinite(t_dg).any(axis=0) & np.isfinite(t_gd).any(axis=1)
    unreachable = tuple(int(x) for x in g[~ok])
    if unreachable:
        logger.warning(
            "%d package(s) have no finite round trip from any depot and are excluded: %s",
            len(unreachable),
            list(unreachable)[:20],
        )
    if not ok.any():
        raise UnservableError(
            f"no package has a finite round trip from any depot (all {len(pkg)} unreachable)",
            dict.fromkeys(unreachable, REASON_NO_ROUND_TRIP),
        )
    t_dd = blocks.take(d, d) if blocks is not None else arr[np.ix_(d, d)].copy()
    np.fill_diagonal(t_dd, 0.0)
    g = g[ok]
    for a in (d, g, t_dd):
        a.setflags(write=False)
    t_dg = np.ascontiguousarray(t_dg[:, ok])
    t_gd = np.ascontiguousarray(t_gd[ok, :])
    t_dg.setflags(write=False)
    t_gd.setflags(write=False)
    return Instance(
        times=arr if blocks is None else blocks,
        depots=d,
        packages=g,
        unreachable=unreachable,
        n_uavs=int(n_uavs),
        t_dg=t_dg,
        t_gd=t_gd,
        t_dd=t_dd,
    )
