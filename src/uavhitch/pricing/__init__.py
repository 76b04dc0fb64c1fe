"""Stage I: dynamic pricing of rides at one interchange (paper Section III).

At an interchange a suitable ground vehicle passes in a slot with probability
``alpha``; its private cost of carrying a UAV is uniform on ``[0, b]`` and it accepts
the offered price ``p(t)`` when its cost is at most the price (eq 1). The platform
chooses ``p(0..Tw)`` to minimise ``sum_t rho^t (W̄(t)^2 + alpha p(t)^2 / b)`` subject to
``W̄(t+1) = W̄(t) + 1 - alpha p(t) / b`` and ``p(t) in [0, b]`` (eqs 4–5).

The subpackage has one module per job; import everything from ``uavhitch.pricing``:

* :func:`closed_form` — the paper's schedule: ``Q_t``, ``M_t`` (eqs 8, 9), the constant
  ``S_t`` the paper omits (ERRATA), prices (eq 6), response times (eqs 5/7) and the
  optimal cost ``J = S_0``. It ignores the box; ``feasible`` says whether it keeps
  ``p <= b`` (it does exactly when ``alpha = 1``, ERRATA 1) and a warning is logged
  when it does not;
* :func:`steady_state` — ``Q``, ``M``, ``W̄``, ``p`` of eqs (16), (17), (23), (24);
* :func:`constrained_optimum` — the exact optimum under the box for any
  ``alpha in (0, 1]`` (strictly convex; active-set method, see
  :mod:`uavhitch.pricing._lq`), and :func:`infinite_horizon_schedule`, its long-horizon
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

from uavhitch.pricing.box import (
    ConstrainedSchedule,
    InfiniteSchedule,
    constrained_optimum,
    infinite_horizon_schedule,
)
from uavhitch.pricing.box import _infinite_schedule as _infinite_schedule
from uavhitch.pricing.interchanges import (
    PricingParams,
    WaitModel,
    alpha_from_flow,
    expected_payment_per_hitch,
    waiting_time_seconds,
)
from uavhitch.pricing.interchanges import _infinite_stats as _infinite_stats
from uavhitch.pricing.montecarlo import MonteCarloResult, monte_carlo
from uavhitch.pricing.paper import (
    ClosedFormSchedule,
    SteadyState,
    closed_form,
    response_times_eq7,
    steady_state,
)
from uavhitch.pricing.report import PricingReport, analyse
from uavhitch.pricing.waiting import expected_payment, expected_wait_slots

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

# ``_infinite_schedule`` and ``_infinite_stats`` are the two caches of Stage I; they are
# reachable here so that a benchmark can clear them (``.cache_clear()``).
