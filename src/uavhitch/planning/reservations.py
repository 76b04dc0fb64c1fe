"""The occupancy table of the interchanges (the paper's I_c in Algorithms 1 and 4).

A UAV waiting at interchange i for its vehicle occupies i during the half-open
interval ``[board, board + W_i)``. At most ``capacity`` UAVs occupy one interchange at
once. A UAV that arrives while i is full holds (occupying nothing) until the earliest
time ``t >= arrival`` at which ``[t, t + W_i)`` has a free slot throughout.

:meth:`ReservationTable.earliest_start` is non-decreasing in the arrival time (a later
arrival can only face a superset of the candidate start times' constraints), which is
the FIFO property that keeps the time-dependent label search exact.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterable, Sequence

from uavhitch.errors import InvalidInputError

__all__ = ["ReservationTable", "max_overlap"]


def max_overlap(intervals: Sequence[tuple[float, float]], lo: float, hi: float) -> int:
    """The largest number of ``intervals`` (half-open) covering one instant of ``[lo, hi)``."""
    events: list[tuple[float, int]] = []
    for s, e in intervals:
        a, b = max(s, lo), min(e, hi)
        if a < b:
            events.append((a, 1))
            events.append((b, -1))
    events.sort()  # at equal times the end (-1) sorts first: half-open intervals
    best = cur = 0
    for _, d in events:
        cur += d
        best = max(best, cur)
    return best


class ReservationTable:
    """Occupancy intervals per interchange, with capacity ``capacity`` each.

    Parameters
    ----------
    n_interchanges
        Number of interchanges.
    capacity
        C̄ >= 1: how many UAVs may occupy one interchange at once.
    """

    def __init__(self, n_interchanges: int, capacity: int) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, int) or capacity < 1:
            raise InvalidInputError(f"capacity must be an integer >= 1, got {capacity!r}")
        if n_interchanges < 0:
            raise InvalidInputError("n_interchanges must be >= 0")
        self.capacity = capacity
        self._starts: list[list[float]] = [[] for _ in range(n_interchanges)]
        self._ends: list[list[float]] = [[] for _ in range(n_interchanges)]
        self._by_start: list[list[tuple[float, float]]] = [[] for _ in range(n_interchanges)]

    @property
    def n_interchanges(self) -> int:
        return len(self._by_start)

    def copy(self) -> ReservationTable:
        """An independent copy (the planners' what-if searches use one)."""
        new = ReservationTable(self.n_interchanges, self.capacity)
        new._starts = [list(x) for x in self._starts]
        new._ends = [list(x) for x in self._ends]
        new._by_start = [list(x) for x in self._by_start]
        return new

    def intervals(self, i: int) -> list[tuple[float, float]]:
        """The occupancy intervals at interchange ``i``, sorted by start."""
        return list(self._by_start[i])

    def add(self, i: int, start: float, end: float, *, strict: bool = True) -> None:
        """Reserve interchange ``i`` during ``[start, end)``; raise if it would overflow.

        ``strict=False`` records the interval even when the interchange is full then:
        an executor's *forecast* of others' occupancy (realised delays shift planned
        intervals) may overlap, and a search must still see all of it.
        """
        if not (math.isfinite(start) and math.isfinite(end)) or end < start:
            raise InvalidInputError(f"bad occupancy interval [{start}, {end}) at interchange {i}")
        if end == start:
            return
        if strict and self.count_max(i, start, end) >= self.capacity:
            raise InvalidInputError(
                f"interchange {i} is full during [{start}, {end}) (capacity {self.capacity})"
            )
        k = bisect.bisect_right(self._starts[i], start)
        self._starts[i].insert(k, start)
        self._by_start[i].insert(k, (start, end))
        bisect.insort(self._ends[i], end)

    def add_all(self, occupancy: Iterable[tuple[int, float, float]]) -> None:
        """Reserve every ``(interchange, start, end)``."""
        for i, s, e in occupancy:
            self.add(i, s, e)

    def count_max(self, i: int, lo: float, hi: float) -> int:
        """Largest number of reservations at ``i`` covering one instant of ``[lo, hi)``."""
        by_start = self._by_start[i]
        k = bisect.bisect_left(self._starts[i], hi)
        return max_overlap([iv for iv in by_start[:k] if iv[1] > lo], lo, hi)

    def earliest_start(
        self,
        i: int,
        t: float,
        duration: float,
        *,
        forbidden: Sequence[tuple[float, float]] = (),
    ) -> float:
        """Earliest ``s >= t`` such that ``[s, s + duration)`` fits at interchange ``i``.

        ``forbidden`` are half-open intervals of start times that this UAV may not use
        (the constraints of a CBS node). The answer is ``t`` or the end of a
        reservation or of a forbidden interval: if a feasible start is neither, moving
        it earlier adds no covering reservation, so it was not the earliest.
        """
        if duration <= 0:
            s = t
            for lo, hi in sorted(forbidden):
                if lo <= s < hi:
                    s = hi
            return s
        ends = self._ends[i]
        if not forbidden and (not ends or ends[-1] <= t):
            return t  # every reservation here has ended by t
        cands = [t, *ends[bisect.bisect_right(ends, t) :]]
        cands += sorted(hi for lo, hi in forbidden if hi > t)
        cands.sort()
        for s in cands:
            if any(lo <= s < hi for lo, hi in forbidden):
                continue
            if self.count_max(i, s, s + duration) < self.capacity:
                return s
        # unreachable: the last candidate is after every reservation and constraint
        return cands[-1]  # pragma: no cover
