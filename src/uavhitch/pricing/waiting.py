"""One UAV's expected waiting time ``E[N]`` and expected payment per hitch (ERRATA 3).

``N`` counts the slots *without* acceptance before the accepting slot; the accepting
slot itself is not counted (``count_accepting_slot=True`` adds it).
"""

from __future__ import annotations

import math

import numpy as np

from uavhitch.errors import InvalidInputError
from uavhitch.pricing._checks import _check_all, _check_horizon
from uavhitch.pricing.box import _infinite_schedule, constrained_optimum
from uavhitch.pricing.paper import closed_form
from uavhitch.types import PricingSchedule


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
    schedule: PricingSchedule = "constrained",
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
    schedule: PricingSchedule = "constrained",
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
