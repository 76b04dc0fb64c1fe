"""What a UAV waits for a vehicle when a plan is executed (the random side of execution).

A wait model answers one question: a UAV boards interchange ``node`` for ``route`` at
time ``t``; how long until a vehicle takes it, and what does it pay? Models:

* :class:`StageIWaits` — the Stage I model of the paper (Section III, eq 1): in every
  slot of ``slot_seconds`` a suitable vehicle passes with probability ``alpha_i``; its
  private cost is uniform on ``[0, b]``; it accepts when the cost is at most the posted
  price ``p(n)`` of the n-th slot of this wait (the box-constrained infinite-horizon
  schedule). The wait is ``N × slot_seconds`` with ``N`` failed slots, drawn exactly
  by :class:`WaitSampler`.
* :class:`TimetableWaits` — a ride on a scheduled route (GTFS timetable) waits for
  the next departure at its stop; other rides fall back to another model.
* :class:`FixedWaits` — every wait is the plan's expected wait (zero variance): the
  executor then reproduces the plan.

Random draws come from one stream per (seed, run, interchange), so that the k-th
boarding at an interchange gets the same draw under every policy: runs with the same
index are paired across policies (common random numbers).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from uavhitch.errors import InvalidInputError
from uavhitch.plan import Plan
from uavhitch.pricing import PricingParams, infinite_horizon_schedule

__all__ = [
    "FixedWaits",
    "StageIWaits",
    "TimetableWaits",
    "WaitDraw",
    "WaitSampler",
    "WaitSource",
    "alpha_from_wait",
]


@dataclass(frozen=True)
class WaitDraw:
    """One realised wait: seconds until a vehicle accepted, the price paid, the slots."""

    seconds: float
    price: float
    slots: int | None = None


class WaitSource(Protocol):
    """Draws realised waits (see module docstring)."""

    def draw(self, node: str, route: str, t: float, rng: np.random.Generator) -> WaitDraw:
        """The wait of a UAV that boards ``node`` for ``route`` at time ``t``."""
        ...

    def expected(self, node: str) -> float:
        """The expected wait at ``node`` (s), as the planner assumed it."""
        ...

    @property
    def slot_seconds(self) -> float | None:
        """Slot length when waits are whole slots, else ``None``."""
        ...


class WaitSampler:
    """Draws ``N`` (failed slots before acceptance) and the price paid, for one alpha.

    Uses the exact survival of the box-constrained infinite-horizon schedule: the
    acceptance probability in slot n is ``pi_n = alpha * min(p(n), b) / b``; past the
    schedule's stored prices the price is its constant tail, so the tail of ``N`` is
    geometric and is drawn exactly.
    """

    def __init__(self, alpha: float, pricing: PricingParams) -> None:
        schedule = infinite_horizon_schedule(alpha, b=pricing.b, rho=pricing.rho)
        self.prices = np.asarray(schedule.prices, dtype=np.float64)
        b = pricing.b
        self.accept = alpha * np.minimum(self.prices, b) / b
        self.tail_price = float(schedule.tail_price)
        self.tail_accept = alpha * min(self.tail_price, b) / b
        # survival[n] = P(N >= n) for n = 0..L
        self.survival = np.concatenate(([1.0], np.cumprod(1.0 - self.accept)))

    def expected_slots(self) -> float:
        """E[N] from the same survival function (cross-check of the sampler)."""
        head = float(self.survival[1:].sum())
        tail = self.survival[-1] * (1.0 - self.tail_accept) / self.tail_accept
        return head + float(tail)

    def expected_from(self, m: int) -> float:
        """``E[N | N >= m]``: the expected slot count of a wait that lasted ``m`` slots."""
        s = self.survival
        L = self.prices.size
        q = (1.0 - self.tail_accept) / self.tail_accept  # E[extra slots] in the tail
        if m > L:
            return m + q  # the tail is geometric: memoryless
        if s[m] <= 0.0:  # pragma: no cover - alpha = 1 accepts at once
            return float(m)
        rest = float(s[m + 1 :].sum()) + float(s[L]) * q
        return m + rest / float(s[m])

    def draw(self, rng: np.random.Generator) -> tuple[int, float]:
        """One wait: ``(N, price paid)``."""
        u = rng.random()
        # N = n exactly when survival[n + 1] < u <= survival[n]
        below = np.nonzero(self.survival[1:] < u)[0]
        if below.size:
            n = int(below[0])
            return n, float(self.prices[n])
        n_head = self.prices.size
        extra = int(rng.geometric(self.tail_accept)) - 1
        return n_head + extra, self.tail_price


class StageIWaits:
    """Stage I waits (eq 1) at every interchange, from its per-slot ``alpha``.

    Parameters
    ----------
    alpha
        Per-slot vehicle probability in (0, 1] of each interchange, by plan node id.
    pricing
        ``b``, ``rho`` (the price schedule) and ``slot_seconds``.
    """

    def __init__(self, alpha: Mapping[str, float], pricing: PricingParams) -> None:
        self.alpha = dict(alpha)
        self.pricing = pricing
        self._samplers: dict[str, WaitSampler] = {}

    @property
    def slot_seconds(self) -> float | None:
        return float(self.pricing.slot_seconds)

    def check(self, nodes: list[str]) -> None:
        """Raise :class:`InvalidInputError` unless every node has an alpha in (0, 1]."""
        for node in nodes:
            self.sampler(node)

    def sampler(self, node: str) -> WaitSampler:
        s = self._samplers.get(node)
        if s is None:
            a = self.alpha.get(node)
            if (
                a is None
                or isinstance(a, bool)
                or not (isinstance(a, (int, float)) and 0.0 < a <= 1.0)
            ):
                raise InvalidInputError(
                    f"alpha of interchange {node!r} must be in (0, 1], got {a!r}"
                )
            s = self._samplers[node] = WaitSampler(float(a), self.pricing)
        return s

    def expected(self, node: str) -> float:
        return self.sampler(node).expected_slots() * float(self.pricing.slot_seconds)

    def residual(self, node: str, waited: float) -> float:
        """Expected remaining wait (s) of a UAV still waiting after ``waited`` seconds.

        Exact for the Stage I wait: still waiting after ``waited`` s means ``N × slot >=
        waited`` (a vehicle due at this very instant may not have been handled yet), so
        ``N >= m`` with ``m = ceil(waited / slot)``, and the remaining wait is
        ``E[N | N >= m] × slot − waited``.
        """
        slot = float(self.pricing.slot_seconds)
        m = max(0, math.ceil(max(waited, 0.0) / slot - 1e-9))
        return max(self.sampler(node).expected_from(m) * slot - waited, 0.0)

    def draw(self, node: str, route: str, t: float, rng: np.random.Generator) -> WaitDraw:
        slots, price = self.sampler(node).draw(rng)
        return WaitDraw(slots * float(self.pricing.slot_seconds), price, slots)


class FixedWaits:
    """Every wait is the given expected wait (zero variance); price from ``payment``.

    Parameters
    ----------
    waits
        Wait (s) of each interchange by plan node id, e.g. the plan's own ``wait``.
    payment
        Price paid per ride at each interchange (default 0).
    """

    def __init__(
        self,
        waits: Mapping[str, float],
        *,
        payment: Mapping[str, float] | None = None,
        route_waits: Mapping[tuple[str, str], float] | None = None,
    ) -> None:
        self.waits = dict(waits)
        self.payment = dict(payment or {})
        self.route_waits = dict(route_waits or {})

    @classmethod
    def from_plan(cls, plan: Plan) -> FixedWaits:
        """The plan's own expected waits: W_i, or a scheduled route's wait at its stop."""
        nodes = plan.nodes
        route_waits = {
            (rid, stop): float(w)
            for rid, r in plan.routes.items()
            if r.wait is not None
            for stop, w in zip(r.stops, r.wait, strict=False)
        }
        return cls(
            {k: float(n.wait) for k, n in nodes.items() if n.wait is not None},
            route_waits=route_waits,
        )

    @property
    def slot_seconds(self) -> float | None:
        return None

    def expected(self, node: str) -> float:
        try:
            return self.waits[node]
        except KeyError:
            raise InvalidInputError(f"interchange {node!r} has no wait") from None

    def residual(self, node: str, waited: float) -> float:
        """Remaining wait (s) after ``waited`` seconds: the fixed wait's rest."""
        return max(self.expected(node) - waited, 0.0)

    def draw(self, node: str, route: str, t: float, rng: np.random.Generator) -> WaitDraw:
        wait = self.route_waits.get((route, node))
        if wait is None:
            wait = self.expected(node)
        return WaitDraw(wait, float(self.payment.get(node, 0.0)), None)


def alpha_from_wait(wait: float, pricing: PricingParams) -> float:
    """The per-slot ``alpha`` whose expected wait ``E[N] × slot_seconds`` is ``wait``.

    A plan stores each interchange's expected wait W_i, not its ``alpha``; with the
    Stage I parameters the plan was made under (``b``, ``rho``, ``slot_seconds``,
    ``wait_model="expected_wait"``), ``E[N]`` is strictly decreasing in ``alpha``, so
    the alpha is recovered by bisection (relative precision 1e-12).

    Raises
    ------
    InvalidInputError
        ``wait`` below the wait at ``alpha = 1`` (no traffic is that dense) or above
        the wait at ``alpha = 1e-9``.
    """
    slot = float(pricing.slot_seconds)

    def w(a: float) -> float:
        return WaitSampler(a, pricing).expected_slots() * slot

    lo, hi = 1e-9, 1.0
    if not (isinstance(wait, (int, float)) and wait >= 0.0):
        raise InvalidInputError(f"wait must be a number >= 0 s, got {wait!r}")
    w_hi = w(hi)
    if wait <= w_hi:
        if wait < w_hi - 1e-9 * max(1.0, w_hi):
            raise InvalidInputError(
                f"wait {wait:g} s is below the expected wait at alpha = 1 ({w_hi:g} s) "
                f"for b={pricing.b:g}, rho={pricing.rho:g}, slot {slot:g} s"
            )
        return 1.0
    if wait > w(lo):
        raise InvalidInputError(f"wait {wait:g} s is longer than any alpha >= 1e-9 gives")
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        if w(mid) > wait:
            lo = mid
        else:
            hi = mid
        if hi / lo < 1.0 + 1e-12:
            break
    return hi


class TimetableWaits:
    """Scheduled routes wait for their next departure; others use ``fallback``.

    A ride on a route with ``departures`` (a GTFS timetable, see
    :mod:`uavhitch.network.timetable`) boards the first vehicle that leaves the stop
    at or after the UAV is ready: the wait is known once the clock is (no random draw,
    no Stage I payment). Past the last departure the timetable is taken to repeat
    with the period of its service ``window``. Every other ride draws from
    ``fallback`` (e.g. :class:`StageIWaits`).
    """

    def __init__(self, plan: Plan, fallback: WaitSource) -> None:
        from uavhitch.network.timetable import stop_departures

        self.fallback = fallback
        self._at: dict[tuple[str, str], np.ndarray] = {}
        self._window: dict[str, float] = {}
        for rid, r in plan.routes.items():
            if r.departures is None or r.window is None:
                continue
            self._window[rid] = float(r.window)
            for pos, stop in enumerate(r.stops):
                self._at[(rid, stop)] = stop_departures(r.departures, r.times, pos)

    @property
    def slot_seconds(self) -> float | None:
        return self.fallback.slot_seconds

    def expected(self, node: str) -> float:
        return self.fallback.expected(node)

    def residual(self, node: str, waited: float) -> float:
        """The fallback's remaining wait (a scheduled ride's is not forecast here)."""
        residual = getattr(self.fallback, "residual", None)
        if residual is None:
            return max(self.fallback.expected(node) - waited, 0.0)
        return float(residual(node, waited))

    def scheduled(self, route: str) -> bool:
        return route in self._window

    def draw(self, node: str, route: str, t: float, rng: np.random.Generator) -> WaitDraw:
        at = self._at.get((route, node))
        if at is None:
            return self.fallback.draw(node, route, t, rng)
        window = self._window[route]
        k = 0.0 if t <= at[-1] else math.floor((t - at[0]) / window)
        while True:
            shifted = at + k * window
            j = int(np.searchsorted(shifted, t, side="left"))
            if j < shifted.size:
                return WaitDraw(float(shifted[j]) - t, 0.0, None)
            k += 1.0
