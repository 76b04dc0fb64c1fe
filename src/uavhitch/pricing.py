"""Stage I: dynamic pricing of rides at one interchange (paper Section III).

At an interchange a suitable ground vehicle passes in a slot with probability
``alpha``; its private cost of carrying a UAV is uniform on ``[0, b]`` and it accepts
the offered price ``p(t)`` when its cost is at most the price (eq 1). The platform
chooses ``p(0..Tw)`` to minimise ``sum_t rho^t (W̄(t)^2 + alpha p(t)^2 / b)`` subject to
``W̄(t+1) = W̄(t) + 1 - alpha p(t) / b`` and ``p(t) in [0, b]`` (eqs 4–5).

This module gives

* :func:`closed_form` — the paper's schedule: ``Q_t``, ``M_t`` (eqs 8, 9), the constant
  ``S_t`` the paper omits (ERRATA), prices (eq 6), response times (eqs 5/7) and the
  optimal cost ``J = S_0``. It ignores the box; ``feasible`` says whether it keeps
  ``p <= b`` (it does exactly when ``alpha = 1``, ERRATA 1) and a warning is logged
  when it does not;
* :func:`steady_state` — ``Q``, ``M``, ``W̄``, ``p`` of eqs (16), (17), (23), (24);
* :func:`constrained_optimum` — the exact optimum under the box for any
  ``alpha in (0, 1]`` (strictly convex; active-set method, see
  :mod:`uavhitch._pricing_lq`), and :func:`infinite_horizon_schedule`, its long-horizon
  limit used by the planner;
* :func:`expected_wait_slots` and :func:`expected_payment` — one UAV's waiting time
  ``E[N]`` (failed slots before the accepting one, ERRATA 3) and the expected price
  paid per hitch, under the box-constrained schedule;
* :func:`monte_carlo` — a seeded, vectorised simulation of the real process (eq 1);
* :class:`PricingParams`, :func:`waiting_time_seconds`,
  :func:`expected_payment_per_hitch`, :func:`alpha_from_flow` — vectorised helpers for
  the multimodal network (one value per interchange).

Slots are numbered ``0..Tw``. ``N`` counts the slots *without* acceptance before the
accepting slot; the accepting slot itself is not counted (use ``+1`` — the argument
``count_accepting_slot=True`` — for "slots until the ride starts, inclusive").

Examples
--------
>>> cf = closed_form(1.0, b=2.0, rho=0.9, horizon=100)
>>> cf.feasible, round(cf.cost, 6) == round(float(cf.S[0]), 6)
(True, True)
>>> round(steady_state(1.0, b=2.0, rho=0.9).price, 12)
2.0
>>> round(expected_wait_slots(0.5, b=2.0, rho=0.9), 12)  # box binds everywhere
1.0
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from uavhitch._pricing_lq import (
    AT_UPPER,
    FREE,
    saturated_tail_value,
    saturation_threshold,
    solve_box,
    steady_qm,
)
from uavhitch.errors import InvalidInputError

__all__ = [
    "ClosedFormSchedule",
    "ConstrainedSchedule",
    "InfiniteSchedule",
    "MonteCarloResult",
    "PricingParams",
    "PricingReport",
    "SteadyState",
    "WaitModel",
    "alpha_from_flow",
    "analyse",
    "closed_form",
    "constrained_optimum",
    "expected_payment",
    "expected_payment_per_hitch",
    "expected_wait_slots",
    "infinite_horizon_schedule",
    "monte_carlo",
    "response_times_eq7",
    "steady_state",
    "waiting_time_seconds",
]

_log = logging.getLogger(__name__)

WaitModel = Literal["expected_wait", "paper_steady"]
_WAIT_MODELS = ("expected_wait", "paper_steady")

#: Survival probability below which the rest of an infinite schedule is negligible.
_SURVIVAL_EPS = 1e-18
#: Largest truncation used for the infinite-horizon problem (slots).
_MAX_TRUNCATION = 1 << 20


# --------------------------------------------------------------------------- checks


def _check_float(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InvalidInputError(f"{name} must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise InvalidInputError(f"{name} must be finite, got {x!r}")
    return x


def _check_alpha(alpha: object) -> float:
    a = _check_float("alpha", alpha)
    if not 0.0 < a <= 1.0:
        raise InvalidInputError(f"alpha must be in (0, 1], got {a!r}")
    return a


#: Largest accepted cost bound: far above any price, well inside the float range of
#: the squared terms of the recursions.
_MAX_B = 1e9
#: Largest accepted horizon: the schedules hold a few arrays of this length.
_MAX_HORIZON = 1_000_000


def _check_b(b: object) -> float:
    x = _check_float("b", b)
    if x <= 0.0:
        raise InvalidInputError(f"b must be > 0, got {x!r}")
    if x > _MAX_B:
        raise InvalidInputError(f"b must be <= {_MAX_B:g} (floating-point range), got {x!r}")
    return x


def _check_rho(rho: object) -> float:
    x = _check_float("rho", rho)
    if not 0.0 < x < 1.0:
        raise InvalidInputError(f"rho must be in (0, 1), got {x!r}")
    return x


def _check_horizon(horizon: object) -> int:
    if isinstance(horizon, bool) or not isinstance(horizon, int | np.integer):
        raise InvalidInputError(f"horizon must be an integer, got {horizon!r}")
    h = int(horizon)
    if h < 0:
        raise InvalidInputError(f"horizon must be >= 0, got {h}")
    if h > _MAX_HORIZON:
        raise InvalidInputError(
            f"horizon must be <= {_MAX_HORIZON:,} slots (memory grows with it), got {h:,}"
        )
    return h


def _check_all(alpha: object, b: object, rho: object) -> tuple[float, float, float]:
    return _check_alpha(alpha), _check_b(b), _check_rho(rho)


def _ro(values: ArrayLike) -> np.ndarray:
    arr = np.array(values, dtype=np.float64)
    arr.setflags(write=False)
    return arr


# --------------------------------------------------------------------- result types


@dataclass(frozen=True, eq=False)
class ClosedFormSchedule:
    """The paper's closed-form schedule (Proposition 1, eqs 6–9, plus ``S_t``).

    Attributes
    ----------
    alpha, b, rho, horizon
        The parameters (``horizon`` is ``Tw``).
    prices
        ``p(0..Tw)`` from eq (6); ``p(Tw) = 0``.
    response_times
        ``W̄(0..Tw)`` from eq (5) under (6) (equal to eq 7, see
        :func:`response_times_eq7`).
    Q, M, S
        Value-function coefficients ``Q_0..Q_Tw`` (eq 8), ``M_0..M_Tw`` (eq 9) and the
        constant ``S_0..S_Tw`` (ERRATA), with ``Q_Tw = 1``, ``M_Tw = S_Tw = 0``.
    cost
        Optimal cost ``J = S_0`` of the problem *without* the box.
    feasible
        ``0 <= p(t) <= b`` for every ``t`` (then this is also the box-constrained
        optimum); false whenever ``alpha < 1`` and the horizon is long enough.
    """

    alpha: float
    b: float
    rho: float
    horizon: int
    prices: np.ndarray
    response_times: np.ndarray
    Q: np.ndarray
    M: np.ndarray
    S: np.ndarray
    cost: float
    feasible: bool

    def __post_init__(self) -> None:
        n = self.horizon + 1
        for name in ("prices", "response_times", "Q", "M", "S"):
            if getattr(self, name).shape != (n,):
                raise InvalidInputError(f"{name} must have length horizon + 1 = {n}")

    @property
    def max_price(self) -> float:
        """Largest price of the schedule (compare with ``b``)."""
        return float(np.max(self.prices))


@dataclass(frozen=True)
class SteadyState:
    """Long-horizon limits of the closed form (Lemma 1 and Remark 1).

    Attributes
    ----------
    Q, M
        Eqs (16), (17); ``M = 2 Q (Q - 1)``.
    response_time
        Eq (23), ``W̄ = b (1 - rho) / (alpha rho)``. Only meaningful for
        ``alpha >= 1``: for ``alpha < 1`` the limit price ``b / alpha`` cannot be
        charged and under the box ``W̄(t)`` grows without bound (ERRATA 2); see
        ``meaningful``.
    price
        Eq (24), ``b / alpha``.
    pole
        Closed-loop pole ``c = 1 / (1 + rho alpha Q / b)`` (ERRATA).
    meaningful
        ``alpha >= 1``: the steady state respects ``p <= b``.
    """

    alpha: float
    b: float
    rho: float
    Q: float
    M: float
    response_time: float
    price: float
    pole: float
    meaningful: bool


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


@dataclass(frozen=True, eq=False)
class MonteCarloResult:
    """Simulated waiting time and payment of one UAV (eq 1), with confidence intervals.

    ``N`` is the number of slots without acceptance before the accepting slot. For a
    finite horizon ``Tw`` a run with no acceptance in slots ``0..Tw`` is censored at
    ``N = Tw + 1`` (same convention as :func:`expected_wait_slots`).

    Attributes
    ----------
    wait_mean, wait_ci
        Sample mean of ``N`` (slots) and its normal confidence interval.
    wait_pmf
        Empirical frequencies of ``N = 0, 1, ...`` (last bin is the censored value for
        a finite horizon).
    hitch_rate
        Fraction of runs with an acceptance within the horizon (1 for infinite).
    payment_mean, payment_ci
        Mean price paid per hitch (over runs with a hitch) and its interval; NaN when
        no run got a hitch.
    """

    alpha: float
    b: float
    rho: float
    horizon: int | None
    runs: int
    seed: int
    confidence: float
    wait_mean: float
    wait_ci: tuple[float, float]
    wait_pmf: np.ndarray
    hitch_rate: float
    payment_mean: float
    payment_ci: tuple[float, float]

    def summary(self) -> str:
        """One line with the estimates."""
        lo, hi = self.wait_ci
        plo, phi = self.payment_ci
        return (
            f"E[N] ≈ {self.wait_mean:.6g} slots [{lo:.6g}, {hi:.6g}], payment ≈ "
            f"{self.payment_mean:.6g} [{plo:.6g}, {phi:.6g}] ({self.runs} runs, "
            f"{self.confidence:.1%} CI, seed {self.seed})"
        )


# ---------------------------------------------------------------- closed form (paper)


def closed_form(alpha: float, *, b: float, rho: float, horizon: int) -> ClosedFormSchedule:
    """The paper's optimal schedule without the box (Proposition 1, eqs 6–9).

    ``Q_t``, ``M_t`` (eqs 8, 9) and ``S_t`` (ERRATA:
    ``S_t = rho S_{t+1} + rho (Q_{t+1} + M_{t+1}) / D_t - k rho^2 M_{t+1}^2 / (4 D_t)``,
    ``D_t = 1 + rho k Q_{t+1}``, ``k = alpha / b``) are computed backwards from
    ``Q_Tw = 1``, ``M_Tw = S_Tw = 0``; then prices (eq 6, using ``Q_{t+1}``,
    ``M_{t+1}``) and response times (eq 5) forwards from ``W̄(0) = 0``.

    Parameters
    ----------
    alpha
        Probability that a suitable vehicle passes in one slot, in (0, 1].
    b
        Private carrying costs are uniform on ``[0, b]``; ``b > 0``.
    rho
        Discount factor in (0, 1).
    horizon
        ``Tw >= 0``; slots ``0..Tw``.

    Returns
    -------
    ClosedFormSchedule
        With ``feasible = False`` (and a logged warning) when some price exceeds ``b``.
    """
    alpha, b, rho = _check_all(alpha, b, rho)
    tw = _check_horizon(horizon)
    sol = solve_box(alpha / b, b, rho, tw, box=False)
    prices = np.append(sol.prices, 0.0)
    tol = 1e-9 * b
    over = int(np.count_nonzero(prices > b + tol))
    feasible = over == 0 and bool(np.all(prices >= -tol))
    if not feasible:
        _log.warning(
            "closed form (eq 6) breaks p <= b = %g in %d of %d slots (max p = %.6g, "
            "alpha = %g < 1); use constrained_optimum() for the box-constrained optimum",
            b,
            over,
            tw + 1,
            float(prices.max()),
            alpha,
        )
    return ClosedFormSchedule(
        alpha=alpha,
        b=b,
        rho=rho,
        horizon=tw,
        prices=_ro(prices),
        response_times=sol.response_times,
        Q=sol.Q,
        M=sol.M,
        S=sol.S,
        cost=sol.cost,
        feasible=feasible,
    )


def response_times_eq7(schedule: ClosedFormSchedule) -> np.ndarray:
    """``W̄(0..Tw)`` evaluated literally from eq (7) with the schedule's ``Q_t``, ``M_t``.

    ``W̄(t) = a_t + sum_{s=1}^{t-1} a_s prod_{i=s+1}^{t} 1/(1 + rho Q_i k)`` with
    ``a_s = (2 - rho M_s k) / (2 + 2 rho Q_s k)``; equal to the forward simulation of
    eq (5) under eq (6) (a cross-check of the paper's derivation; ``O(Tw^2)`` time).
    """
    k = schedule.alpha / schedule.b
    rho = schedule.rho
    q = schedule.Q
    m = schedule.M
    a = (2.0 - rho * m * k) / (2.0 + 2.0 * rho * q * k)
    f = 1.0 / (1.0 + rho * q * k)
    w = np.zeros(schedule.horizon + 1)
    for t in range(1, schedule.horizon + 1):
        total = float(a[t])
        prod = 1.0
        for s in range(t - 1, 0, -1):  # prod_{i=s+1}^{t} f_i, built from the right
            prod *= float(f[s + 1])
            total += float(a[s]) * prod
        w[t] = total
    return w


def steady_state(alpha: float, *, b: float, rho: float) -> SteadyState:
    """Steady states of Lemma 1 and Remark 1: ``Q`` (16), ``M`` (17), ``W̄`` (23), ``p`` (24).

    Parameters
    ----------
    alpha, b, rho
        As in :func:`closed_form`.

    Returns
    -------
    SteadyState
        ``response_time`` is eq (23), equal to ``b (1 - rho) / (alpha rho)``; it is
        only meaningful for ``alpha >= 1`` (ERRATA 2), see ``SteadyState.meaningful``.
    """
    alpha, b, rho = _check_all(alpha, b, rho)
    k = alpha / b
    q, m = steady_qm(alpha, b, rho)
    w = (1.0 - rho) * (1.0 + rho * q * k) / (rho * q * (k * (1.0 - rho) + rho * q * k * k))
    return SteadyState(
        alpha=alpha,
        b=b,
        rho=rho,
        Q=q,
        M=m,
        response_time=w,
        price=b / alpha,
        pole=1.0 / (1.0 + rho * k * q),
        meaningful=alpha >= 1.0,
    )


# ------------------------------------------------------------- box-constrained optima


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


# ------------------------------------------------------------- waiting and payment


def _survival(prices: np.ndarray, alpha: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """Acceptance probabilities ``pi_s`` and survival ``P(N >= n)`` for ``n = 0..L``."""
    pi = alpha * np.clip(prices, 0.0, b) / b
    surv = np.concatenate([[1.0], np.cumprod(1.0 - pi)])
    return pi, surv


def _wait_from_prices(prices: np.ndarray, alpha: float, b: float, *, infinite: bool) -> float:
    """``E[N]`` (infinite: price ``b`` after the window) or ``E[min(N, L)]`` (finite)."""
    _, surv = _survival(prices, alpha, b)
    if infinite:
        # slots >= L have price b, so P(N >= L + j) = P(N >= L) (1 - alpha)^j.
        return float(np.sum(surv[1:-1]) + surv[-1] / alpha)
    return float(np.sum(surv[1:]))


def _payment_from_prices(prices: np.ndarray, alpha: float, b: float, *, infinite: bool) -> float:
    """Expected price paid per hitch (conditional on a hitch for a finite window)."""
    charged = np.clip(prices, 0.0, b)
    pi, surv = _survival(charged, alpha, b)
    paid = float(np.sum(surv[:-1] * pi * charged))
    # every charged price is <= b, so the mean is too; clip what rounding adds when the
    # hitch probability is tiny (the conditional divides two nearly vanishing sums)
    if infinite:
        return min(paid + float(surv[-1]) * b, b)
    hitch = 1.0 - float(surv[-1])
    return min(paid / hitch, b) if hitch > 0.0 else math.nan


def _schedule_prices(
    alpha: float, b: float, rho: float, horizon: int | None, schedule: str
) -> np.ndarray:
    if schedule not in ("constrained", "closed_form"):
        raise InvalidInputError(
            f"schedule must be 'constrained' or 'closed_form', got {schedule!r}"
        )
    if horizon is None:
        if schedule == "closed_form":
            raise InvalidInputError("schedule='closed_form' needs a finite horizon")
        return np.asarray(_infinite_schedule(alpha, b, rho).prices)
    if schedule == "closed_form":
        paper = closed_form(alpha, b=b, rho=rho, horizon=horizon).prices
        return np.clip(paper, 0.0, b)  # a price above b cannot be charged
    return np.asarray(constrained_optimum(alpha, b=b, rho=rho, horizon=horizon).prices)


def expected_wait_slots(
    alpha: float,
    *,
    b: float,
    rho: float,
    horizon: int | None = None,
    count_accepting_slot: bool = False,
    schedule: Literal["constrained", "closed_form"] = "constrained",
) -> float:
    """Expected waiting time of one UAV in slots, ``E[N]`` (ERRATA 3).

    ``N`` is the number of slots without acceptance before the first accepting slot;
    with ``pi_s = alpha min(p(s), b) / b``, ``P(N >= n) = prod_{s<n} (1 - pi_s)`` and
    ``E[N] = sum_{n>=1} P(N >= n)``. The accepting slot is not counted; with
    ``count_accepting_slot=True`` the result is ``E[N] + 1`` (slots until the ride
    starts, inclusive) — for a finite horizon ``E[min(N, Tw+1)] + 1``.

    Finite horizon ``Tw``: the UAV is offered ``p(0..Tw)`` (``p(Tw) = 0``, so no
    vehicle accepts in slot ``Tw``) and a UAV without acceptance in slots ``0..Tw``
    is censored at ``N = Tw + 1``; the result is the truncated mean
    ``E[min(N, Tw + 1)] = sum_{n=1}^{Tw+1} P(N >= n)``. Infinite horizon
    (``horizon=None``): the box-constrained infinite-horizon schedule
    (:func:`infinite_horizon_schedule`), where acceptance is certain.

    Parameters
    ----------
    alpha, b, rho
        As in :func:`closed_form`.
    horizon
        ``Tw``, or ``None`` for the infinite horizon.
    count_accepting_slot
        Add the accepting slot (``+1``).
    schedule
        ``"constrained"`` (the box-constrained optimum) or ``"closed_form"`` (the
        paper's eq 6 with prices clipped to ``[0, b]``, finite horizon only).

    Returns
    -------
    float
        Expected slots.
    """
    alpha, b, rho = _check_all(alpha, b, rho)
    h = None if horizon is None else _check_horizon(horizon)
    prices = _schedule_prices(alpha, b, rho, h, schedule)
    value = _wait_from_prices(prices, alpha, b, infinite=h is None)
    return value + 1.0 if count_accepting_slot else value


def expected_payment(
    alpha: float,
    *,
    b: float,
    rho: float,
    horizon: int | None = None,
    schedule: Literal["constrained", "closed_form"] = "constrained",
) -> float:
    """Expected price paid per hitch: ``E[p(N) | a hitch happens]``.

    ``sum_n P(N >= n) pi_n p(n)`` divided by the probability of a hitch (1 for the
    infinite horizon; ``1 - P(N > Tw)`` for a finite horizon). A vehicle is paid the
    offered price, not its cost. NaN if no hitch is possible (``Tw = 0``).

    Parameters
    ----------
    alpha, b, rho, horizon, schedule
        As in :func:`expected_wait_slots`.

    Returns
    -------
    float
    """
    alpha, b, rho = _check_all(alpha, b, rho)
    h = None if horizon is None else _check_horizon(horizon)
    prices = _schedule_prices(alpha, b, rho, h, schedule)
    return _payment_from_prices(prices, alpha, b, infinite=h is None)


# ------------------------------------------------------------------- Monte Carlo


def monte_carlo(
    alpha: float,
    *,
    b: float,
    rho: float,
    horizon: int | None = None,
    seed: int = 0,
    runs: int = 100_000,
    confidence: float = 0.999,
    schedule: Literal["constrained", "closed_form"] = "constrained",
) -> MonteCarloResult:
    """Simulate the real process (eq 1) for ``runs`` independent UAVs.

    In each slot ``t`` a vehicle passes with probability ``alpha``; its cost is drawn
    from ``U[0, b]`` and it accepts when the cost is at most ``p(t)`` (the schedule of
    :func:`expected_wait_slots`). Vectorised over runs, slot by slot. For the infinite
    horizon the schedule is ``b`` after its stored window, where a vehicle accepts as
    soon as one passes; runs still waiting there draw the remaining count of empty
    slots from the equivalent geometric law. Intervals are normal
    (``mean ± z sd / sqrt(runs)``).

    Parameters
    ----------
    alpha, b, rho, horizon, schedule
        As in :func:`expected_wait_slots`.
    seed
        Seed of ``numpy.random.default_rng``.
    runs
        Number of simulated UAVs, >= 2.
    confidence
        Two-sided level of the intervals, in (0, 1).

    Returns
    -------
    MonteCarloResult
    """
    from scipy.stats import norm

    alpha, b, rho = _check_all(alpha, b, rho)
    h = None if horizon is None else _check_horizon(horizon)
    if isinstance(runs, bool) or not isinstance(runs, int | np.integer) or runs < 2:
        raise InvalidInputError(f"runs must be an integer >= 2, got {runs!r}")
    conf = _check_float("confidence", confidence)
    if not 0.0 < conf < 1.0:
        raise InvalidInputError(f"confidence must be in (0, 1), got {conf!r}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise InvalidInputError(f"seed must be an integer, got {seed!r}")
    prices = _schedule_prices(alpha, b, rho, h, schedule)
    rng = np.random.default_rng(int(seed))
    n_runs = int(runs)
    wait = np.full(n_runs, -1, dtype=np.int64)
    paid = np.full(n_runs, np.nan)
    alive = np.arange(n_runs)
    for t, p in enumerate(prices):
        if alive.size == 0:
            break
        passes = rng.random(alive.size) < alpha
        cost = rng.uniform(0.0, b, alive.size)
        accept = passes & (cost <= p)
        done = alive[accept]
        wait[done] = t
        paid[done] = p
        alive = alive[~accept]
    if alive.size:
        if h is None:
            extra = rng.geometric(alpha, alive.size) - 1
            wait[alive] = prices.size + extra
            paid[alive] = b
        else:
            wait[alive] = h + 1  # censored: no acceptance in slots 0..Tw
    z = float(norm.ppf(0.5 + conf / 2.0))
    mean = float(wait.mean())
    half = z * float(wait.std(ddof=1)) / math.sqrt(n_runs)
    hits = paid[~np.isnan(paid)]
    if hits.size >= 2:
        pm = float(hits.mean())
        ph = z * float(hits.std(ddof=1)) / math.sqrt(hits.size)
    else:
        pm = float(hits.mean()) if hits.size else math.nan
        ph = math.nan
    pmf = np.bincount(wait).astype(np.float64) / n_runs
    return MonteCarloResult(
        alpha=alpha,
        b=b,
        rho=rho,
        horizon=h,
        runs=n_runs,
        seed=int(seed),
        confidence=conf,
        wait_mean=mean,
        wait_ci=(mean - half, mean + half),
        wait_pmf=_ro(pmf),
        hitch_rate=hits.size / n_runs,
        payment_mean=pm,
        payment_ci=(pm - ph, pm + ph),
    )


# ------------------------------------------------------ helpers for the network


@dataclass(frozen=True)
class PricingParams:
    """Stage I parameters shared by every interchange of a network.

    Attributes
    ----------
    b
        Private costs are uniform on ``[0, b]``, ``b > 0``.
    rho
        Discount factor in (0, 1).
    horizon
        ``Tw`` slots for finite-horizon quantities, ``>= 0``.
    slot_seconds
        Length of one slot in seconds, ``> 0``.
    wait_model
        ``"expected_wait"``: ``E[N]`` under the box-constrained infinite-horizon
        schedule (ERRATA 3; default). ``"paper_steady"``: the paper's steady ``W̄`` of
        eq (23), ``b (1 - rho) / (alpha rho)``, for reproduction only.
    """

    b: float = 2.0
    rho: float = 0.9
    horizon: int = 100
    slot_seconds: float = 30.0
    wait_model: WaitModel = "expected_wait"

    def __post_init__(self) -> None:
        object.__setattr__(self, "b", _check_b(self.b))
        object.__setattr__(self, "rho", _check_rho(self.rho))
        object.__setattr__(self, "horizon", _check_horizon(self.horizon))
        s = _check_float("slot_seconds", self.slot_seconds)
        if s <= 0.0:
            raise InvalidInputError(f"slot_seconds must be > 0, got {s!r}")
        if s > 3600.0:
            # waits of many slots would swamp the flight and ride times of a plan in
            # floating point; an hour per slot is far beyond any real pricing period
            raise InvalidInputError(f"slot_seconds must be <= 3600 (one hour), got {s!r}")
        object.__setattr__(self, "slot_seconds", s)
        if self.wait_model not in _WAIT_MODELS:
            raise InvalidInputError(
                f"wait_model must be one of {', '.join(_WAIT_MODELS)}, got {self.wait_model!r}"
            )

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> PricingParams:
        """Build from a mapping (e.g. a TOML table); unknown keys are an error."""
        known = {"b", "rho", "horizon", "slot_seconds", "wait_model"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InvalidInputError(f"unknown pricing parameter(s): {', '.join(unknown)}")
        return cls(**dict(data))


def _alpha_array(alpha: ArrayLike) -> np.ndarray:
    try:
        arr = np.asarray(alpha, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"alpha must be numeric: {exc}") from None
    bad = ~(np.isfinite(arr) & (arr > 0.0) & (arr <= 1.0))
    if np.any(bad):
        first = arr[bad].ravel()[0]
        raise InvalidInputError(
            f"alpha must be in (0, 1]; {int(bad.sum())} value(s) are not, e.g. {first!r}"
        )
    return arr


@functools.lru_cache(maxsize=65536)
def _infinite_stats(alpha: float, b: float, rho: float) -> tuple[float, float]:
    prices = np.asarray(_infinite_schedule(alpha, b, rho).prices)
    return (
        _wait_from_prices(prices, alpha, b, infinite=True),
        _payment_from_prices(prices, alpha, b, infinite=True),
    )


def _per_alpha(alpha: ArrayLike, params: PricingParams, which: int) -> np.ndarray:
    arr = _alpha_array(alpha)
    b, rho = params.b, params.rho
    # Box binds in every slot (ERRATA 1): N is geometric, payment b.
    geometric = (1.0 - arr) * rho / (1.0 - rho) ** 2 >= b
    out = np.where(geometric, (1.0 - arr) / arr, 0.0) if which == 0 else np.full(arr.shape, b)
    rest = ~geometric
    if np.any(rest):
        uniq, inv = np.unique(arr[rest], return_inverse=True)
        vals = np.array([_infinite_stats(float(a), b, rho)[which] for a in uniq])
        out = np.array(out, dtype=np.float64)
        out[rest] = vals[inv]
    return np.asarray(out, dtype=np.float64)


def waiting_time_seconds(alpha: ArrayLike, params: PricingParams) -> np.ndarray:
    """Waiting time ``W_i`` in seconds at interchanges with traffic ``alpha`` (vectorised).

    ``wait_model="expected_wait"``: ``E[N] * slot_seconds`` with ``E[N]`` the expected
    number of failed slots before the accepting one under the box-constrained
    infinite-horizon schedule (:func:`expected_wait_slots` with ``horizon=None``; the
    accepting slot is not counted). ``"paper_steady"``: eq (23),
    ``b (1 - rho) / (alpha rho) * slot_seconds`` (meaningless for ``alpha < 1``, ERRATA
    2; reproduction only). Results are cached per distinct ``alpha``.

    Parameters
    ----------
    alpha
        Array (any shape) of per-slot probabilities in (0, 1].
    params
        The pricing parameters.

    Returns
    -------
    numpy.ndarray
        float64, the shape of ``alpha``.
    """
    if params.wait_model == "paper_steady":
        arr = _alpha_array(alpha)
        return params.b * (1.0 - params.rho) / (arr * params.rho) * params.slot_seconds
    return _per_alpha(alpha, params, 0) * params.slot_seconds


def expected_payment_per_hitch(alpha: ArrayLike, params: PricingParams) -> np.ndarray:
    """Expected price paid per hitch at interchanges with traffic ``alpha`` (vectorised).

    Under the box-constrained infinite-horizon schedule (whatever ``wait_model``: it
    is the only schedule that can be charged for ``alpha < 1``); see
    :func:`expected_payment`. Cached per distinct ``alpha``.

    Parameters
    ----------
    alpha
        Array of per-slot probabilities in (0, 1].
    params
        The pricing parameters.

    Returns
    -------
    numpy.ndarray
        float64, the shape of ``alpha``; values in ``[0, b]``.
    """
    return _per_alpha(alpha, params, 1)


def alpha_from_flow(
    vehicles_per_hour: ArrayLike, *, share: float = 1.0, slot_seconds: float
) -> np.ndarray:
    """Per-slot probability that a suitable vehicle passes, from a vehicle flow (ERRATA 4).

    Suitable vehicles arrive as a Poisson process of rate
    ``lambda = share * vehicles_per_hour / 3600`` per second, so at least one passes in
    a slot of ``slot_seconds`` with probability ``1 - exp(-lambda * slot_seconds)``.

    Parameters
    ----------
    vehicles_per_hour
        Flows past the interchanges (any shape), finite and >= 0.
    share
        Fraction of vehicles willing (and able) to carry a UAV, in (0, 1].
    slot_seconds
        Slot length in seconds, > 0.

    Returns
    -------
    numpy.ndarray
        float64 in ``[0, 1)``; 0 where the flow is 0 (such an interchange has no
        waiting time and must not be used for rides).

    Examples
    --------
    >>> float(alpha_from_flow(120.0, slot_seconds=30.0).round(6))
    0.632121
    """
    try:
        flow = np.asarray(vehicles_per_hour, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"vehicles_per_hour must be numeric: {exc}") from None
    if np.any(~np.isfinite(flow) | (flow < 0.0)):
        raise InvalidInputError("vehicles_per_hour must be finite and >= 0")
    sh = _check_float("share", share)
    if not 0.0 < sh <= 1.0:
        raise InvalidInputError(f"share must be in (0, 1], got {sh!r}")
    dt = _check_float("slot_seconds", slot_seconds)
    if dt <= 0.0:
        raise InvalidInputError(f"slot_seconds must be > 0, got {dt!r}")
    return np.asarray(-np.expm1(-sh * flow * dt / 3600.0), dtype=np.float64)


# ----------------------------------------------------------------------- report


def _json_float(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _json_list(a: np.ndarray) -> list[float | None]:
    return [_json_float(float(v)) for v in a]


@dataclass(frozen=True, eq=False)
class PricingReport:
    """Everything Stage I says about one interchange (the ``uavhitch pricing`` output)."""

    closed_form: ClosedFormSchedule
    steady_state: SteadyState
    constrained: ConstrainedSchedule
    infinite: InfiniteSchedule
    wait_finite: float
    wait_infinite: float
    payment_finite: float
    payment_infinite: float
    no_hitch_probability: float
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (no NaN/Infinity: undefined values are ``None``).

        ``steady_state.response_time`` is ``None`` for ``alpha < 1`` (eq 23 has no
        meaning there, ERRATA 2); ``steady_state.paper_response_time`` keeps the value
        of the formula. ``expected_payment`` is per hitch under the infinite-horizon
        box-constrained schedule (the planner's value).
        """
        cf = self.closed_form
        ss = self.steady_state
        cs = self.constrained
        inf = self.infinite
        return {
            "params": {"alpha": cf.alpha, "b": cf.b, "rho": cf.rho, "horizon": cf.horizon},
            "closed_form": {
                "feasible": cf.feasible,
                "cost": _json_float(cf.cost),
                "prices": _json_list(cf.prices),
                "response_times": _json_list(cf.response_times),
                "Q": _json_list(cf.Q),
                "M": _json_list(cf.M),
                "S": _json_list(cf.S),
                "max_price": _json_float(cf.max_price),
            },
            "steady_state": {
                "Q": ss.Q,
                "M": ss.M,
                "response_time": ss.response_time if ss.meaningful else None,
                "price": ss.price,
                "paper_response_time": ss.response_time,
                "pole": ss.pole,
                "meaningful": ss.meaningful,
            },
            "constrained": {
                "cost": _json_float(cs.cost),
                "prices": _json_list(cs.prices),
                "response_times": _json_list(cs.response_times),
                "saturated_slots": list(cs.saturated),
                "iterations": cs.iterations,
            },
            "infinite_horizon": {
                "cost": _json_float(inf.cost),
                "prices": _json_list(inf.prices),
                "response_times": _json_list(inf.response_times),
                "saturation_slot": inf.saturation_slot,
                "tail_price": inf.tail_price,
            },
            "expected_wait_slots": {
                "finite_horizon": _json_float(self.wait_finite),
                "infinite_horizon": _json_float(self.wait_infinite),
                "accepting_slot_counted": False,
                "finite_horizon_definition": "E[min(N, Tw+1)]: censored at Tw+1",
                "no_hitch_within_horizon": _json_float(self.no_hitch_probability),
            },
            "expected_payment": _json_float(self.payment_infinite),
            "expected_payment_finite_horizon": _json_float(self.payment_finite),
            **self.extra,
        }

    def summary(self) -> str:
        """Readable multi-line summary."""
        cf = self.closed_form
        ss = self.steady_state
        cs = self.constrained
        lines = [
            f"Stage I pricing: alpha={cf.alpha:g}, b={cf.b:g}, rho={cf.rho:g}, Tw={cf.horizon}",
            f"  closed form (eqs 6-9): J = S_0 = {cf.cost:.10g}, max p = {cf.max_price:.6g}"
            + ("" if cf.feasible else f"  INFEASIBLE (p > b = {cf.b:g})"),
            f"  steady state: Q = {ss.Q:.10g}, M = {ss.M:.10g}, p = b/alpha = {ss.price:.10g}, "
            + (
                f"W̄ = {ss.response_time:.10g}"
                if ss.meaningful
                else f"W̄ (eq 23) = {ss.response_time:.6g} is meaningless for alpha < 1"
            ),
            f"  box-constrained optimum: J = {cs.cost:.10g}, saturated slots: {len(cs.saturated)}",
            f"  E[N] (failed slots before the accepting one): finite horizon "
            f"{self.wait_finite:.10g}, infinite horizon {self.wait_infinite:.10g}",
            f"  expected payment per hitch: {self.payment_infinite:.10g} (infinite horizon), "
            f"{self.payment_finite:.10g} (finite horizon)",
        ]
        return "\n".join(lines)


def analyse(alpha: float, *, b: float = 2.0, rho: float = 0.9, horizon: int = 100) -> PricingReport:
    """Run every Stage I computation for one interchange.

    Parameters
    ----------
    alpha, b, rho, horizon
        As in :func:`closed_form` (defaults: the paper's ``b = 2``, ``rho = 0.9``,
        ``Tw = 100``).

    Returns
    -------
    PricingReport
    """
    alpha, b, rho = _check_all(alpha, b, rho)
    tw = _check_horizon(horizon)
    cs = constrained_optimum(alpha, b=b, rho=rho, horizon=tw)
    fin = np.asarray(cs.prices)
    _, surv = _survival(fin, alpha, b)
    wait_inf, pay_inf = _infinite_stats(alpha, b, rho)
    return PricingReport(
        closed_form=closed_form(alpha, b=b, rho=rho, horizon=tw),
        steady_state=steady_state(alpha, b=b, rho=rho),
        constrained=cs,
        infinite=infinite_horizon_schedule(alpha, b=b, rho=rho),
        wait_finite=_wait_from_prices(fin, alpha, b, infinite=False),
        wait_infinite=wait_inf,
        payment_finite=_payment_from_prices(fin, alpha, b, infinite=False),
        payment_infinite=pay_inf,
        no_hitch_probability=float(surv[-1]),
    )
