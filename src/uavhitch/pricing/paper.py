"""The paper's closed-form schedule and its steady states (Section III, eqs 6–9, 16–24).

:func:`closed_form` gives ``Q_t``, ``M_t`` (eqs 8, 9), the constant ``S_t`` the paper
omits (ERRATA), prices (eq 6), response times (eqs 5/7) and the optimal cost
``J = S_0``; it ignores the box ``p <= b`` and says whether it keeps it.
:func:`response_times_eq7` evaluates eq (7) literally as a cross-check, and
:func:`steady_state` gives the limits of Lemma 1 and Remark 1.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from uavhitch.errors import InvalidInputError
from uavhitch.pricing._checks import _check_all, _check_horizon, _ro
from uavhitch.pricing._lq import solve_box, steady_qm

#: One logger for all of Stage I (its messages keep the name they always had).
_log = logging.getLogger("uavhitch.pricing")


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
