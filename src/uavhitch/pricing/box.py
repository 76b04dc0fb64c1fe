"""Exact optima of the Stage I problem under the price box ``p(t) in [0, b]`` (ERRATA 1).

:func:`constrained_optimum` solves a finite horizon ``Tw`` and
:func:`infinite_horizon_schedule` its long-horizon limit used by the planner; both run
the active-set solver of :mod:`uavhitch.pricing._lq`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from uavhitch.errors import InvalidInputError
from uavhitch.pricing._checks import _check_all, _check_horizon, _ro
from uavhitch.pricing._lq import (
    AT_UPPER,
    FREE,
    saturated_tail_value,
    saturation_threshold,
    solve_box,
    steady_qm,
)

#: Survival probability below which the rest of an infinite schedule is negligible.
_SURVIVAL_EPS = 1e-18
#: Largest truncation used for the infinite-horizon problem (slots).
_MAX_TRUNCATION = 1 << 20


@dataclass(frozen=True, eq=False)
class ConstrainedSchedule:
    """Exact optimum of (4)–(5) with the box ``p(t) in [0, b]`` (ERRATA 1).

    Attributes
    ----------
    alpha, b, rho, horizon
        The parameters.
    prices
        ``p*(0..Tw)``, ``p*(Tw) = 0``; ``p*(t) = clip(sum_{s>t} rho^(s-t) W̄*(s), 0, b)``.
    response_times
        ``W̄*(0..Tw)``.
    cost
        Optimal cost over ``t = 0..Tw`` (includes ``W̄(Tw)^2``).
    saturated
        Slots where the price sits at ``b`` (the active set).
    iterations
        Active-set iterations used.
    """

    alpha: float
    b: float
    rho: float
    horizon: int
    prices: np.ndarray
    response_times: np.ndarray
    cost: float
    saturated: tuple[int, ...]
    iterations: int

    def __post_init__(self) -> None:
        n = self.horizon + 1
        if self.prices.shape != (n,) or self.response_times.shape != (n,):
            raise InvalidInputError(f"prices and response_times must have length {n}")
        if np.any(self.prices < 0.0) or np.any(self.prices > self.b):
            raise InvalidInputError("constrained prices must lie in [0, b]")


@dataclass(frozen=True, eq=False)
class InfiniteSchedule:
    """Box-constrained optimum of the infinite-horizon problem (``Tw -> infinity``).

    For ``alpha < 1`` the price is ``b`` in every slot ``t >= saturation_slot`` (then
    ``W̄`` grows by ``1 - alpha`` per slot); the arrays hold the solved truncation (at
    least 32 slots, always past ``saturation_slot``) and then up to 64 more slots of
    price ``b`` (fewer once a UAV has been picked up with probability ``1 - 1e-18``);
    expectations add the rest of the saturated tail exactly. For ``alpha = 1`` the box
    never binds and the schedule is the paper's stationary feedback (eqs 21–22), whose
    price tends to ``b`` from below; the arrays stop where ``|p - b| <= 1e-12 b`` and
    the survival is negligible, and ``saturation_slot`` is ``None``.

    Attributes
    ----------
    prices
        ``p(0..L-1)``; ``p(t) = tail_price`` for ``t >= L``.
    response_times
        ``W̄(0..L)``.
    cost
        Optimal infinite-horizon discounted cost.
    """

    alpha: float
    b: float
    rho: float
    prices: np.ndarray
    response_times: np.ndarray
    cost: float
    saturation_slot: int | None
    tail_price: float

    def __post_init__(self) -> None:
        if self.response_times.shape != (self.prices.size + 1,):
            raise InvalidInputError("response_times must have one entry more than prices")

    def price(self, t: ArrayLike) -> np.ndarray:
        """Price at slots ``t`` (any non-negative integers)."""
        tt = np.asarray(t, dtype=np.int64)
        out = np.full(tt.shape, self.tail_price)
        inside = tt < self.prices.size
        out[inside] = self.prices[tt[inside]]
        return out


def constrained_optimum(alpha: float, *, b: float, rho: float, horizon: int) -> ConstrainedSchedule:
    """Exact optimum of (4)–(5) under the box ``p(t) in [0, b]`` (ERRATA 1).

    The problem is strictly convex in ``p(0..Tw-1)`` (``p(Tw) = 0`` has no effect on
    the horizon), so the optimum is unique and characterised by
    ``p*(t) = clip(sum_{s>t} rho^(s-t) W̄*(s), 0, b)``. It is found by a primal-dual
    active-set method, warm-started from the clipped closed form, whose every step is
    one backward Riccati sweep (eqs 6, 8, 9 on free slots) and one forward pass.
    Where the closed form is feasible (``alpha = 1``) the two coincide.

    Parameters
    ----------
    alpha, b, rho, horizon
        As in :func:`closed_form`.

    Returns
    -------
    ConstrainedSchedule
    """
    alpha, b, rho = _check_all(alpha, b, rho)
    tw = _check_horizon(horizon)
    k = alpha / b
    start = solve_box(k, b, rho, tw, box=False)
    warm = [AT_UPPER if p > b else FREE for p in start.prices]
    sol = solve_box(k, b, rho, tw, initial_status=warm)
    return ConstrainedSchedule(
        alpha=alpha,
        b=b,
        rho=rho,
        horizon=tw,
        # free prices may pass b by rounding (at most 1e-12 b): clip them onto the box
        prices=_ro(np.clip(np.append(sol.prices, 0.0), 0.0, b)),
        response_times=sol.response_times,
        cost=sol.cost,
        saturated=tuple(int(i) for i in np.flatnonzero(sol.status == AT_UPPER)),
        iterations=sol.iterations,
    )


def infinite_horizon_schedule(alpha: float, *, b: float, rho: float) -> InfiniteSchedule:
    """Box-constrained optimum of the infinite-horizon problem.

    * ``alpha = 1``: the unconstrained stationary feedback (eqs 21–22) keeps
      ``p < b`` and is optimal.
    * ``alpha < 1``: ``W̄`` is non-decreasing, hence so is ``G(t)`` and the price; once
      it reaches ``b`` it stays there, which happens from the state
      ``w* = b(1-rho)/rho - (1-alpha)/(1-rho)`` on. If ``w* <= 0`` (ERRATA 1's
      ``(1-alpha) rho/(1-rho)^2 >= b``) the box binds in every slot. Otherwise the
      problem is solved exactly on a truncation ``n`` with the value of holding
      ``p = b`` forever as terminal cost; ``n`` is doubled until the solution reaches
      ``w*`` by slot ``n``, which proves that the restriction is not binding.

    Parameters
    ----------
    alpha, b, rho
        As in :func:`closed_form`.

    Returns
    -------
    InfiniteSchedule
    """
    alpha, b, rho = _check_all(alpha, b, rho)
    return _infinite_schedule(alpha, b, rho)


@functools.lru_cache(maxsize=8192)
def _infinite_schedule(alpha: float, b: float, rho: float) -> InfiniteSchedule:
    k = alpha / b
    if alpha >= 1.0:
        return _stationary_unconstrained(alpha, b, rho)
    w_star = saturation_threshold(alpha, b, rho)
    tail = saturated_tail_value(alpha, b, rho)
    if w_star <= 0.0:
        n = _tail_length(np.empty(0), alpha, b)
        prices = np.full(n, b)
        w = (1.0 - alpha) * np.arange(n + 1, dtype=np.float64)
        return InfiniteSchedule(alpha, b, rho, _ro(prices), _ro(w), tail[2], 0, b)
    n = 32
    while True:
        sol = solve_box(k, b, rho, n, terminal=tail)
        if sol.response_times[-1] >= w_star - 1e-12 * max(1.0, w_star):
            break
        if n >= _MAX_TRUNCATION:  # pragma: no cover - needs alpha extremely close to 1
            raise InvalidInputError(
                f"alpha = {alpha!r} is too close to 1 for the infinite-horizon solver; "
                "round it to 1"
            )
        n *= 2
    sat = np.flatnonzero(sol.status == AT_UPPER)
    first = int(sat[0]) if sat.size else n
    prices = np.asarray(sol.prices)
    w = np.asarray(sol.response_times)
    extra = _tail_length(prices, alpha, b)
    prices = np.concatenate([prices, np.full(extra, b)])
    w = np.concatenate([w, w[-1] + (1.0 - alpha) * np.arange(1, extra + 1)])
    return InfiniteSchedule(alpha, b, rho, _ro(prices), _ro(w), sol.cost, first, b)


def _tail_length(prices: np.ndarray, alpha: float, b: float, cap: int = 64) -> int:
    """Slots of price ``b`` to append (at most ``cap``) to show the saturated tail.

    Only for display and sampling: every expectation adds the tail beyond the stored
    window exactly (``P(N >= L + j) = P(N >= L) (1 - alpha)^j``).
    """
    surv = float(np.prod(1.0 - alpha * np.clip(prices, 0.0, b) / b))
    if surv <= _SURVIVAL_EPS:
        return 0
    return min(cap, max(1, math.ceil(math.log(_SURVIVAL_EPS / surv) / math.log1p(-alpha))))


def _stationary_unconstrained(alpha: float, b: float, rho: float) -> InfiniteSchedule:
    """Eqs (21)–(22): stationary feedback with the steady ``Q``, ``M``."""
    k = alpha / b
    q, m = steady_qm(alpha, b, rho)
    d = 1.0 + rho * k * q
    s_inf = (rho * (q + m) / d - k * rho * rho * m * m / (4.0 * d)) / (1.0 - rho)
    prices: list[float] = []
    w = [0.0]
    surv = 1.0
    while True:
        p = (rho * m + 2.0 * rho * q * (w[-1] + 1.0)) / (2.0 * d)
        prices.append(p)
        w.append(w[-1] + 1.0 - k * p)
        surv *= 1.0 - alpha * min(p, b) / b
        if (surv <= _SURVIVAL_EPS and abs(p - b) <= 1e-12 * b) or len(prices) > 100_000:
            break
    return InfiniteSchedule(alpha, b, rho, _ro(prices), _ro(w), s_inf, None, b)
