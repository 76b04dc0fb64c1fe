"""Waiting for a scheduled vehicle, from its timetable.

A GTFS route runs trips at known times; each trip leaves the route's first stop at a
departure time ``d_j`` and reaches stop ``p`` at ``d_j + times[p]`` (the route's
time profile). Times count from the start of the service window (plan clock t = 0).

Two functions answer the two questions a planner and an executor ask:

* :func:`next_departure` — a UAV reaching stop ``p`` at time ``t`` boards the first
  vehicle leaving at or after ``t``: the wait is ``next_departure(...) - t``. This is
  the rule an executor that knows the clock applies (closed-loop execution).
* :func:`expected_wait` — the wait of a UAV reaching the stop at a moment drawn
  uniformly over the window: ``E[H^2] / (2 E[H])`` over the headways ``H`` between
  consecutive departures at the stop inside the window (half the headway for a
  regular service; more when the headways are irregular — the inspection paradox).
  A stop with fewer than two departures in the window gets half the window.

The planner uses :func:`expected_wait` as the ride's W for scheduled routes, as it
uses Stage I's expected wait E[N] for crowdsourced ones: a plan is computed before
it runs, and a UAV's arrival at a stop moves with every hold and queue (the
simulation shows realised makespans about 9 % above plan on the default city), so
the static expectation keeps the planners' search exact (static, FIFO edges) and
the plan checkable, while :func:`next_departure` gives the realised wait once the
clock is known.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from uavhitch.errors import InvalidInputError

__all__ = ["expected_wait", "next_departure", "stop_departures"]


def stop_departures(departures: ArrayLike, times: ArrayLike, position: int) -> np.ndarray:
    """Sorted departure times at stop ``position``: ``departures + times[position]``."""
    d = np.sort(np.asarray(departures, dtype=np.float64))
    return d + float(np.asarray(times, dtype=np.float64)[position])


def next_departure(departures_at_stop: Sequence[float] | np.ndarray, t: float) -> float:
    """The first departure at or after ``t`` (``inf`` when none is left).

    Parameters
    ----------
    departures_at_stop
        Sorted departure times at the stop (s, plan clock; see
        :func:`stop_departures`).
    t
        When the UAV is ready to board (s).

    Examples
    --------
    >>> next_departure([60.0, 660.0, 1260.0], 100.0)
    660.0
    >>> next_departure([60.0], 61.0)
    inf
    """
    values = list(departures_at_stop)
    k = bisect.bisect_left(values, float(t))
    return float(values[k]) if k < len(values) else math.inf


def expected_wait(departures_at_stop: ArrayLike, window_s: float) -> float:
    """Expected wait (s) of an arrival uniform over the window ``[0, window_s]``.

    ``sum(h^2) / (2 sum(h))`` over the gaps ``h`` between consecutive departures
    inside the window; ``window_s / 2`` with fewer than two departures there.

    Examples
    --------
    >>> expected_wait([0.0, 600.0, 1200.0, 1800.0], 1800.0)  # every 10 minutes
    300.0
    >>> round(expected_wait([0.0, 300.0, 1800.0], 1800.0), 1)  # irregular: more
    650.0
    """
    if not (math.isfinite(window_s) and window_s > 0):
        raise InvalidInputError(f"window_s must be a finite number > 0, got {window_s!r}")
    d = np.sort(np.asarray(departures_at_stop, dtype=np.float64))
    inside = d[(d >= 0.0) & (d <= window_s)]
    if inside.size < 2:
        return window_s / 2.0
    gaps = np.diff(inside)
    total = float(gaps.sum())
    if total <= 0:
        return 0.0
    return float((gaps**2).sum() / (2.0 * total))
