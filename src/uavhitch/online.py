"""Packages released during the day, planned in a rolling horizon (issue 13).

Each package ``g`` has a release time ``r_g`` (when it is ready at the depots). Every
``step`` seconds (Δ, default 5 min) the planner takes the packages released since the
last step and plans them *around the current commitments*: the subtasks already
planned stay as they are (their occupancy stays in the reservation table), and each
new package, in order of release, goes to the UAV that delivers it earliest —
estimated with Layer 1's passage times from the depot where that UAV ends its
committed work, no earlier than now — and its subtask is planned there with the
planner's exact search (CABPS by default) against the reservations. Nothing is ever
served before its release, nor decided before it is known.

A package that no depot-package-depot way reaches fails with that reason; a package
released after the ``horizon`` is reported in ``failed`` ("released after the
horizon"), never silently dropped.

The reference that knows every release in advance (:func:`plan_offline`) plans every
package with the same allocator at t = 0, in order of release, each subtask starting
at ``max(UAV free, release)`` — it has no step delay and sees the whole day.
:attr:`OnlineResult.lower_bound_delivery` is a true lower bound on the mean release
to delivery: the fastest depot → package passage time of each package.
"""

from __future__ import annotations

import logging
import math
import re
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from uavhitch.errors import InvalidInputError, NoPathError
from uavhitch.passage import PassageTimes
from uavhitch.plan import Plan
from uavhitch.planning import SubtaskPath, SubtaskRequest, search_subtask
from uavhitch.planning.reservations import ReservationTable
from uavhitch.planning.search import SearchCounters
from uavhitch.planning.space import SearchSpace

__all__ = [
    "OnlineResult",
    "parse_arrivals",
    "parse_duration",
    "plan_offline",
    "plan_online",
    "poisson_releases",
]

logger = logging.getLogger(__name__)

_UNITS = {"s": 1.0, "min": 60.0, "m": 60.0, "h": 3600.0}


def parse_duration(text: str) -> float:
    """Seconds from ``"8h"``, ``"30min"``, ``"90s"`` or a plain number of seconds."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*(h|min|m|s)?\s*", str(text))
    if not m:
        raise InvalidInputError(f"duration {text!r}: use e.g. 8h, 30min, 90s or seconds")
    value = float(m.group(1)) * _UNITS[m.group(2) or "s"]
    if not (math.isfinite(value) and value > 0):
        raise InvalidInputError(f"duration {text!r} must be > 0")
    return value


def parse_arrivals(text: str) -> float:
    """The rate per hour of ``"poisson:RATE_PER_H"``."""
    m = re.fullmatch(r"poisson:([0-9]*\.?[0-9]+)", str(text).strip())
    if not m or float(m.group(1)) <= 0:
        raise InvalidInputError(
            f"--arrivals {text!r}: use poisson:RATE_PER_H with a rate > 0 packages per hour"
        )
    return float(m.group(1))


def poisson_releases(n: int, rate_per_h: float, *, seed: int) -> np.ndarray:
    """Release times (s) of ``n`` packages arriving as a Poisson process of ``rate_per_h``.

    The k-th package is released at the k-th arrival (exponential gaps of mean
    ``3600 / rate_per_h`` s, ``numpy.random.default_rng(seed)``).
    """
    if n < 0 or not (math.isfinite(rate_per_h) and rate_per_h > 0):
        raise InvalidInputError("poisson_releases needs n >= 0 and a rate > 0")
    rng = np.random.default_rng(np.random.SeedSequence([seed, 13]))
    return np.cumsum(rng.exponential(3600.0 / rate_per_h, size=n))


@dataclass(frozen=True)
class OnlineResult:
    """A rolling-horizon plan and what it took.

    ``step_seconds`` holds the wall-clock time of every re-planning step (never in
    the plan, which stays byte-identical per seed).
    """

    plan: Plan
    releases: np.ndarray
    horizon: float
    step: float
    step_seconds: np.ndarray
    mean_delivery: float
    """Mean release → delivery (s) over the delivered packages."""
    p95_delivery: float
    makespan: float
    utilisation: float
    """Busy time of the UAVs (their subtasks) over ``N × makespan``."""
    lower_bound_delivery: float
    """Mean over the same packages of the fastest depot → package passage time."""
    late: int
    """Packages released after the horizon (reported in ``plan.failed``)."""

    def to_dict(self) -> dict[str, Any]:
        sec = self.step_seconds
        return {
            "step_s": self.step if math.isfinite(self.step) else None,
            "horizon_s": self.horizon,
            "steps": int(sec.size),
            "delivered": self.plan.delivered,
            "failed": len(self.plan.failed),
            "released_after_horizon": self.late,
            "mean_release_to_delivery_s": self.mean_delivery,
            "p95_release_to_delivery_s": self.p95_delivery,
            "makespan_s": self.makespan,
            "utilisation": self.utilisation,
            "lower_bound_mean_release_to_delivery_s": self.lower_bound_delivery,
            "step_compute_s_max": float(sec.max()) if sec.size else 0.0,
            "step_compute_s_median": float(np.median(sec)) if sec.size else 0.0,
        }


def plan_online(
    scenario: Any,
    releases: Sequence[float] | np.ndarray | None = None,
    *,
    horizon: float,
    step: float = 300.0,
    planner: str = "cabps",
) -> OnlineResult:
    """Plan the scenario's packages as they are released, every ``step`` seconds.

    Parameters
    ----------
    scenario
        A :class:`uavhitch.scenario.Scenario`; package ``g`` is released at
        ``releases[g]``.
    releases
        ``(M,)`` release times (s, >= 0); ``None`` takes the scenario's own
        (``scenario.package_release``, from a CSV ``release`` column or
        ``[packages] release``).
    horizon
        Packages released after it are reported, not planned.
    step
        Δ between re-planning steps (s).
    planner
        ``"cabps"`` (multi-hop), ``"single_hop"`` or ``"direct"``: the ride limit of
        the exact search.
    """
    return _plan(
        scenario,
        _releases(scenario, releases),
        horizon=horizon,
        step=step,
        planner=planner,
        online=True,
    )


def plan_offline(
    scenario: Any,
    releases: Sequence[float] | np.ndarray | None = None,
    *,
    horizon: float,
    planner: str = "cabps",
) -> OnlineResult:
    """The reference that knows every release in advance (see module docstring).

    ``releases`` as for :func:`plan_online` (``None``: the scenario's own).
    """
    return _plan(
        scenario,
        _releases(scenario, releases),
        horizon=horizon,
        step=math.inf,
        planner=planner,
        online=False,
    )


def _releases(scenario: Any, releases: Sequence[float] | np.ndarray | None) -> Any:
    if releases is not None:
        return releases
    own = getattr(scenario, "package_release", None)
    if own is None:
        raise InvalidInputError(
            "online planning needs release times: pass releases=, or give the scenario"
            " a CSV 'release' column or [packages] release"
        )
    return own


_RIDES = {"direct": 0, "single_hop": 1, "cabps": None}


def _plan(
    scenario: Any,
    releases: Sequence[float] | np.ndarray,
    *,
    horizon: float,
    step: float,
    planner: str,
    online: bool,
) -> OnlineResult:
    from uavhitch.planning.pipeline import _build_plan
    from uavhitch.solver import _payment, passage_times

    if planner not in _RIDES:
        raise InvalidInputError(
            f"online planning supports planners {', '.join(_RIDES)}, got {planner!r}"
        )
    max_rides = _RIDES[planner]
    rel = np.asarray(releases, dtype=float).reshape(-1)
    space = SearchSpace.from_scenario(scenario)
    k, m = space.n_depots, space.n_packages
    if rel.size != m or not np.isfinite(rel).all() or (rel < 0).any():
        raise InvalidInputError(f"releases must hold {m} finite times >= 0 s, got {rel.size}")
    for name, v in (("horizon", horizon), ("step", step)):
        if not (isinstance(v, (int, float)) and v > 0 and not math.isnan(v)):
            raise InvalidInputError(f"{name} must be > 0 s, got {v!r}")
    if online and not math.isfinite(step):
        raise InvalidInputError("step must be finite")
    times = passage_times(space, max_rides=max_rides)
    table = ReservationTable(space.n_interchanges, space.capacity)
    counters = SearchCounters()
    n_uavs = scenario.n_uavs
    free = [0.0] * n_uavs
    depot = [u % k for u in range(n_uavs)]  # UAVs spread over the depots in turn
    done: list[list[SubtaskPath]] = [[] for _ in range(n_uavs)]
    failed: list[tuple[int, int, str]] = []
    order = sorted(range(m), key=lambda g: (rel[g], g))
    late = [g for g in order if rel[g] > horizon]
    for g in late:
        failed.append((g, -1, f"released after the horizon (t = {rel[g]:.0f} s > {horizon:.0f} s)"))
    todo = [g for g in order if rel[g] <= horizon]
    step_seconds: list[float] = []

    def place(g: int, now: float) -> None:
        p = k + g
        reach = times.dg[:, g]
        back = times.gd[g, :]
        if not (np.isfinite(reach).any() and np.isfinite(back).any()):
            failed.append(
                (g, -1, "unreachable: no depot-package-depot way within the flight budget")
            )
            return
        d_back = int(np.argmin(back))
        best: tuple[float, float, int] | None = None
        for n in range(n_uavs):
            start = max(free[n], now, rel[g])
            arrive = start + times[depot[n], p]
            if not math.isfinite(arrive):
                continue
            key = (arrive, arrive + back[d_back], n)
            if best is None or key < best:
                best = key
        if best is None:
            failed.append((g, -1, "no UAV's depot reaches it within the flight budget"))
            return
        n = best[2]
        req = SubtaskRequest(n, depot[n], g, d_back, max(free[n], now, rel[g]), 0)
        try:
            path = search_subtask(space, req, table, max_rides=max_rides, counters=counters)
        except NoPathError as exc:
            failed.append((g, n, str(exc)))
            return
        table.add_all(path.occupancy)
        done[n].append(path)
        free[n], depot[n] = path.end, path.depot_to

    if online:
        t_step = 0.0
        i = 0
        while i < len(todo):
            clock = time.perf_counter()
            batch = []
            while i < len(todo) and rel[todo[i]] <= t_step:
                batch.append(todo[i])
                i += 1
            for g in batch:
                place(g, t_step)
            if batch:
                step_seconds.append(time.perf_counter() - clock)
            t_step += step
    else:
        clock = time.perf_counter()
        for g in todo:
            place(g, 0.0)
        step_seconds.append(time.perf_counter() - clock)
    plan = _build_plan(space, planner, done, failed, _payment(scenario))
    nodes = {
        nid: replace(node, release=float(rel[int(nid[1:])])) if node.kind == "package" else node
        for nid, node in plan.nodes.items()
    }
    required = ("makespan", "delivered", "failed")
    plan = Plan.build(
        planner=f"{planner}-{'online' if online else 'offline'}",
        params=plan.params,
        nodes=nodes,
        routes=plan.routes,
        uavs=plan.uavs,
        failed=plan.failed,
        extra_metrics={k2: v for k2, v in plan.metrics.items() if k2 not in required},
    )
    return _result(plan, rel, times, k, horizon, step, step_seconds, len(late), n_uavs)


def _result(
    plan: Plan,
    rel: np.ndarray,
    times: PassageTimes,
    k: int,
    horizon: float,
    step: float,
    step_seconds: list[float],
    late: int,
    n_uavs: int,
) -> OnlineResult:
    delays, bounds = [], []
    busy = 0.0
    for _, s in plan.subtasks():
        busy += s.end - s.start
        if s.package is None:
            continue
        g = int(s.package[1:])
        reach = next(leg.finish for leg in s.legs if getattr(leg, "to", None) == s.package)
        delays.append(reach - rel[g])
        bounds.append(float(np.min(times.dg[:, g])))
    makespan = plan.makespan
    return OnlineResult(
        plan=plan,
        releases=rel,
        horizon=horizon,
        step=step,
        step_seconds=np.asarray(step_seconds, dtype=float),
        mean_delivery=statistics.fmean(delays) if delays else math.nan,
        p95_delivery=float(np.percentile(delays, 95)) if delays else math.nan,
        makespan=makespan,
        utilisation=float(busy / (n_uavs * makespan)) if makespan > 0 else 0.0,
        lower_bound_delivery=statistics.fmean(bounds) if bounds else math.nan,
        late=late,
    )
