"""Everything Stage I says about one interchange, as one value (the ``uavhitch pricing`` output)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavhitch.pricing._checks import _check_all, _check_horizon
from uavhitch.pricing.box import (
    ConstrainedSchedule,
    InfiniteSchedule,
    constrained_optimum,
    infinite_horizon_schedule,
)
from uavhitch.pricing.interchanges import _infinite_stats
from uavhitch.pricing.paper import ClosedFormSchedule, SteadyState, closed_form, steady_state
from uavhitch.pricing.waiting import _payment_from_prices, _survival, _wait_from_prices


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
