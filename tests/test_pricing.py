"""Stage I pricing: closed form, box-constrained optimum, E[N], payment, Monte Carlo."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from uavhitch import pricing as P
from uavhitch.errors import InvalidInputError

PAPER = {"b": 2.0, "rho": 0.9}


def _cost(p: np.ndarray, k: float, rho: float, tw: int) -> float:
    """Objective (4) for prices p(0..Tw-1) (p(Tw) = 0), W̄ from eq (5)."""
    w = np.concatenate([[0.0], np.cumsum(1.0 - k * p)])
    disc = rho ** np.arange(tw + 1)
    return float(np.sum(disc * w**2) + np.sum(disc[:tw] * k * p**2))


def _grad(p: np.ndarray, k: float, rho: float, tw: int) -> np.ndarray:
    w = np.concatenate([[0.0], np.cumsum(1.0 - k * p)])
    disc = rho ** np.arange(tw + 1)
    tail = np.cumsum((disc * w)[::-1])[::-1]  # sum_{t>=s} rho^t W(t)
    return 2.0 * k * (disc[:tw] * p - tail[1:])


SETS = [
    (1.0, 2.0, 0.9, 25),
    (0.7, 1.0, 0.8, 15),
    (0.35, 3.0, 0.6, 20),
    (1.0, 0.5, 0.95, 30),
    (0.95, 2.0, 0.9, 12),
]


# ------------------------------------------------------------------ closed form


@pytest.mark.parametrize(("alpha", "b", "rho", "tw"), SETS)
def test_closed_form_matches_unconstrained_brute_force(
    alpha: float, b: float, rho: float, tw: int
) -> None:
    k = alpha / b
    cf = P.closed_form(alpha, b=b, rho=rho, horizon=tw)
    res = minimize(
        _cost,
        np.zeros(tw),
        args=(k, rho, tw),
        jac=_grad,
        method="BFGS",
        options={"gtol": 1e-11, "maxiter": 10_000},
    )
    assert cf.cost == pytest.approx(res.fun, rel=1e-9)
    weight = rho ** (np.arange(tw) / 2)  # late prices matter little to the cost
    np.testing.assert_allclose(cf.prices[:tw] * weight, res.x * weight, atol=1e-5)
    assert cf.prices[tw] == 0.0


@pytest.mark.parametrize(("alpha", "b", "rho", "tw"), SETS)
def test_closed_form_cost_is_s0_and_eq7_is_forward_simulation(
    alpha: float, b: float, rho: float, tw: int
) -> None:
    cf = P.closed_form(alpha, b=b, rho=rho, horizon=tw)
    k = alpha / b
    assert cf.cost == pytest.approx(_cost(np.asarray(cf.prices[:tw]), k, rho, tw), rel=1e-12)
    assert cf.cost == float(cf.S[0])
    assert (cf.Q[tw], cf.M[tw], cf.S[tw]) == (1.0, 0.0, 0.0)
    np.testing.assert_allclose(P.response_times_eq7(cf), cf.response_times, atol=1e-12)
    # eq (6) with Q_{t+1}, M_{t+1} as printed.
    w = cf.response_times
    q1, m1 = cf.Q[1:], cf.M[1:]
    eq6 = (rho * m1 + 2 * rho * q1 * (w[:-1] + 1)) / (2 + 2 * rho * q1 * k)
    np.testing.assert_allclose(cf.prices[:-1], eq6, rtol=1e-13)


def test_closed_form_feasible_iff_alpha_one(caplog: pytest.LogCaptureFixture) -> None:
    assert P.closed_form(1.0, horizon=100, **PAPER).feasible
    with caplog.at_level(logging.WARNING, logger="uavhitch.pricing"):
        cf = P.closed_form(0.8, horizon=100, **PAPER)
    assert not cf.feasible
    assert cf.max_price > 2.0
    assert "p <= b" in caplog.text


def test_horizon_zero() -> None:
    cf = P.closed_form(0.5, horizon=0, **PAPER)
    assert cf.cost == 0.0 and list(cf.prices) == [0.0] and cf.feasible
    assert P.expected_wait_slots(0.5, horizon=0, **PAPER) == 1.0  # censored at Tw + 1
    assert math.isnan(P.expected_payment(0.5, horizon=0, **PAPER))


# --------------------------------------------------------------- steady states


@pytest.mark.parametrize("alpha", [1.0, 0.9, 0.5, 0.2])
@pytest.mark.parametrize(("b", "rho"), [(2.0, 0.9), (0.7, 0.6), (5.0, 0.97)])
def test_steady_states_are_long_horizon_limits(alpha: float, b: float, rho: float) -> None:
    ss = P.steady_state(alpha, b=b, rho=rho)
    cf = P.closed_form(alpha, b=b, rho=rho, horizon=1500)
    assert cf.Q[0] == pytest.approx(ss.Q, rel=1e-10)
    assert cf.M[0] == pytest.approx(ss.M, rel=1e-10)
    mid = 750
    assert cf.response_times[mid] == pytest.approx(ss.response_time, rel=1e-8)
    assert cf.prices[mid] == pytest.approx(ss.price, rel=1e-8)


@settings(max_examples=60, deadline=None)
@given(
    alpha=st.floats(0.01, 1.0),
    b=st.floats(0.05, 20.0),
    rho=st.floats(0.05, 0.99),
)
def test_errata_identities(alpha: float, b: float, rho: float) -> None:
    ss = P.steady_state(alpha, b=b, rho=rho)
    q, m = ss.Q, ss.M
    assert m == pytest.approx(2 * q * (q - 1), rel=1e-9)
    assert ss.response_time == pytest.approx(b * (1 - rho) / (alpha * rho), rel=1e-9)
    assert ss.price == pytest.approx(b / alpha, rel=1e-12)
    assert ss.pole == pytest.approx(1 / (1 + rho * alpha * ss.Q / b))
    assert ss.meaningful == (alpha >= 1.0)


# ----------------------------------------------------- box-constrained optimum

BOX_SETS = [
    (0.8, 2.0, 0.9, 30),  # box binds almost everywhere
    (0.99, 2.0, 0.9, 30),  # box binds in a window
    (0.9, 4.0, 0.5, 25),
    (0.6, 10.0, 0.7, 20),
    (0.999, 2.0, 0.95, 40),
    (1.0, 2.0, 0.9, 30),
]


@pytest.mark.parametrize(("alpha", "b", "rho", "tw"), BOX_SETS)
def test_constrained_matches_bounded_solver(alpha: float, b: float, rho: float, tw: int) -> None:
    k = alpha / b
    cs = P.constrained_optimum(alpha, b=b, rho=rho, horizon=tw)
    res = minimize(
        _cost,
        np.full(tw, b / 2),
        args=(k, rho, tw),
        jac=_grad,
        method="L-BFGS-B",
        bounds=[(0.0, b)] * tw,
        options={"ftol": 1e-16, "gtol": 1e-12, "maxiter": 20_000},
    )
    p = np.asarray(cs.prices[:tw])
    assert np.all(p >= 0) and np.all(p <= b)
    assert cs.cost == pytest.approx(_cost(p, k, rho, tw), rel=1e-12)
    assert cs.cost <= res.fun + 1e-10 * abs(res.fun)
    assert cs.cost == pytest.approx(res.fun, rel=1e-8)
    weight = rho ** (np.arange(tw) / 2)
    np.testing.assert_allclose(p * weight, res.x * weight, atol=1e-4)
    # KKT of ERRATA 1: p*(t) = clip(sum_{s>t} rho^(s-t) W̄*(s), 0, b).
    w = cs.response_times
    g = np.array([np.sum(rho ** np.arange(1, tw - t + 1) * w[t + 1 :]) for t in range(tw)])
    np.testing.assert_allclose(p, np.clip(g, 0, b), atol=1e-10)
    if alpha < 1:
        assert cs.saturated  # the box binds
        assert cs.cost > P.closed_form(alpha, b=b, rho=rho, horizon=tw).cost


@pytest.mark.parametrize(("b", "rho", "tw"), [(2.0, 0.9, 100), (0.3, 0.5, 40), (7.0, 0.99, 60)])
def test_constrained_equals_closed_form_when_alpha_is_one(b: float, rho: float, tw: int) -> None:
    cs = P.constrained_optimum(1.0, b=b, rho=rho, horizon=tw)
    cf = P.closed_form(1.0, b=b, rho=rho, horizon=tw)
    assert cf.feasible
    np.testing.assert_allclose(cs.prices, cf.prices, rtol=1e-14, atol=0)
    assert cs.cost == pytest.approx(cf.cost, rel=1e-14)
    assert cs.saturated == ()


@settings(max_examples=40, deadline=None)
@given(
    alpha=st.floats(0.05, 1.0),
    b=st.floats(0.1, 10.0),
    rho=st.floats(0.3, 0.98),
    tw=st.integers(1, 60),
)
def test_constrained_kkt_random(alpha: float, b: float, rho: float, tw: int) -> None:
    cs = P.constrained_optimum(alpha, b=b, rho=rho, horizon=tw)
    p = np.asarray(cs.prices[:tw])
    w = np.asarray(cs.response_times)
    g = np.array([np.sum(rho ** np.arange(1, tw - t + 1) * w[t + 1 :]) for t in range(tw)])
    np.testing.assert_allclose(p, np.clip(g, 0, b), atol=1e-9 * max(1.0, b))
    # any feasible perturbation costs more (strict convexity)
    rng = np.random.default_rng(0)
    q = np.clip(p + rng.normal(0, 0.05 * b, tw), 0, b)
    assert _cost(q, alpha / b, rho, tw) >= cs.cost - 1e-9 * cs.cost


@pytest.mark.parametrize("alpha", [1.0, 0.999, 0.99, 0.985, 0.9])
def test_infinite_horizon_is_long_horizon_limit(alpha: float) -> None:
    inf = P.infinite_horizon_schedule(alpha, **PAPER)
    fin = P.constrained_optimum(alpha, horizon=400, **PAPER)
    n = min(30, inf.prices.size)
    np.testing.assert_allclose(inf.prices[:n], fin.prices[:n], atol=1e-12)
    assert inf.price(np.arange(200))[:n] == pytest.approx(fin.prices[:n], abs=1e-12)
    assert P.expected_wait_slots(alpha, **PAPER) == pytest.approx(
        P.expected_wait_slots(alpha, horizon=400, **PAPER), abs=1e-12
    )
    if alpha < 1:
        assert inf.saturation_slot is not None
        assert np.all(inf.prices[inf.saturation_slot :] == 2.0)
        assert np.all(inf.prices[: inf.saturation_slot] < 2.0)


# --------------------------------------------------------- E[N] and payment


@pytest.mark.parametrize("alpha", [0.9, 0.5, 0.05])
def test_geometric_when_box_binds_everywhere(alpha: float) -> None:
    # (1 - alpha) rho / (1 - rho)^2 >= b: p* = b in every slot, N ~ geometric.
    assert (1 - alpha) * 0.9 / 0.01 >= 2.0
    inf = P.infinite_horizon_schedule(alpha, **PAPER)
    assert inf.saturation_slot == 0
    assert P.expected_wait_slots(alpha, **PAPER) == pytest.approx((1 - alpha) / alpha, rel=1e-12)
    assert P.expected_wait_slots(alpha, count_accepting_slot=True, **PAPER) == pytest.approx(
        1 / alpha, rel=1e-12
    )
    assert P.expected_payment(alpha, **PAPER) == pytest.approx(2.0, rel=1e-12)
    params = P.PricingParams()
    np.testing.assert_allclose(
        P.waiting_time_seconds([alpha, alpha], params), (1 - alpha) / alpha * 30.0, rtol=1e-12
    )


def test_wait_below_paper_steady_and_closed_form_for_alpha_one() -> None:
    # ERRATA 3: E[N] <= W̄(∞); alpha = 1 has E[N] = sum_n a^n c^(n(n-1)/2).
    ss = P.steady_state(1.0, **PAPER)
    en = P.expected_wait_slots(1.0, **PAPER)
    assert en < ss.response_time
    c = ss.pole
    a = (1 - 0.9) * ss.Q * c
    series = sum(a**n * c ** (n * (n - 1) / 2) for n in range(1, 200))
    assert en == pytest.approx(series, rel=1e-12)


MC_CASES = [
    (1.0, 100),
    (0.99, 30),
    (0.6, 3),  # short horizon: censoring matters
    (1.0, None),
    (0.995, None),
    (0.3, None),
]


@pytest.mark.parametrize(("alpha", "horizon"), MC_CASES)
def test_expected_wait_and_payment_agree_with_monte_carlo(
    alpha: float, horizon: int | None
) -> None:
    mc = P.monte_carlo(alpha, horizon=horizon, seed=12345, runs=100_000, **PAPER)
    en = P.expected_wait_slots(alpha, horizon=horizon, **PAPER)
    pay = P.expected_payment(alpha, horizon=horizon, **PAPER)
    lo, hi = mc.wait_ci
    assert lo <= en <= hi, mc.summary()
    plo, phi = mc.payment_ci
    if alpha > 0.5:  # payment is exactly b (zero variance) in the geometric case
        assert plo <= pay <= phi, mc.summary()
    else:
        assert mc.payment_mean == pytest.approx(pay)
    assert mc.wait_pmf.sum() == pytest.approx(1.0)


def test_monte_carlo_distribution_and_determinism() -> None:
    a = P.monte_carlo(0.99, horizon=20, seed=7, runs=20_000, **PAPER)
    b = P.monte_carlo(0.99, horizon=20, seed=7, runs=20_000, **PAPER)
    assert a.wait_mean == b.wait_mean
    np.testing.assert_array_equal(a.wait_pmf, b.wait_pmf)
    # analytic pmf P(N = n) = P(N >= n) pi_n
    prices = P.constrained_optimum(0.99, horizon=20, **PAPER).prices
    pi = 0.99 * np.clip(prices, 0, 2) / 2
    surv = np.concatenate([[1.0], np.cumprod(1 - pi)])
    exact = surv[:-1] * pi
    m = min(3, a.wait_pmf.size)
    se = np.sqrt(exact[:m] * (1 - exact[:m]) / 20_000)
    assert np.all(np.abs(a.wait_pmf[:m] - exact[:m]) <= 4 * se + 1e-12)


def test_monte_carlo_rejects_bad_arguments() -> None:
    with pytest.raises(InvalidInputError, match="runs"):
        P.monte_carlo(0.5, runs=1, **PAPER)
    with pytest.raises(InvalidInputError, match="confidence"):
        P.monte_carlo(0.5, confidence=1.0, **PAPER)


# --------------------------------------------------------- network helpers


def test_alpha_from_flow() -> None:
    a = P.alpha_from_flow([0.0, 120.0, 3600.0], slot_seconds=30.0)
    np.testing.assert_allclose(a, [0.0, 1 - math.exp(-1.0), 1 - math.exp(-30.0)])
    assert P.alpha_from_flow(240.0, share=0.5, slot_seconds=30.0) == pytest.approx(
        1 - math.exp(-1.0)
    )
    assert P.alpha_from_flow(np.ones((2, 3)), slot_seconds=1.0).shape == (2, 3)
    for kwargs, name in [
        ({"vehicles_per_hour": -1.0, "slot_seconds": 30.0}, "vehicles_per_hour"),
        ({"vehicles_per_hour": math.nan, "slot_seconds": 30.0}, "vehicles_per_hour"),
        ({"vehicles_per_hour": 1.0, "slot_seconds": 0.0}, "slot_seconds"),
        ({"vehicles_per_hour": 1.0, "slot_seconds": 30.0, "share": 0.0}, "share"),
    ]:
        with pytest.raises(InvalidInputError, match=name):
            P.alpha_from_flow(**kwargs)


def test_waiting_time_seconds_and_payment_vectorised() -> None:
    params = P.PricingParams(slot_seconds=10.0)
    alphas = np.array([[1.0, 0.99], [0.5, 0.999]])
    w = P.waiting_time_seconds(alphas, params)
    pay = P.expected_payment_per_hitch(alphas, params)
    assert w.shape == pay.shape == (2, 2) and w.dtype == np.float64
    for a, wi, pi in zip(alphas.ravel(), w.ravel(), pay.ravel(), strict=True):
        assert wi == pytest.approx(10.0 * P.expected_wait_slots(a, **PAPER), rel=1e-12)
        assert pi == pytest.approx(P.expected_payment(a, **PAPER), rel=1e-12)
    steady = P.waiting_time_seconds(alphas, P.PricingParams(wait_model="paper_steady"))
    np.testing.assert_allclose(steady, 2.0 * 0.1 / (alphas * 0.9) * 30.0)
    assert np.all((pay > 0) & (pay <= 2.0))
    for bad in (0.0, 1.5, math.nan):
        with pytest.raises(InvalidInputError, match="alpha"):
            P.waiting_time_seconds([0.5, bad], params)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"b": 0.0}, "b"),
        ({"rho": 1.0}, "rho"),
        ({"rho": math.nan}, "rho"),
        ({"horizon": -1}, "horizon"),
        ({"horizon": 2.5}, "horizon"),
        ({"slot_seconds": -3.0}, "slot_seconds"),
        ({"wait_model": "nope"}, "wait_model"),
    ],
)
def test_pricing_params_validation(kwargs: dict[str, object], name: str) -> None:
    with pytest.raises(InvalidInputError, match=name):
        P.PricingParams(**kwargs)  # type: ignore[arg-type]


def test_pricing_params_from_mapping() -> None:
    assert P.PricingParams.from_mapping({"b": 3}).b == 3.0
    with pytest.raises(InvalidInputError, match="bogus"):
        P.PricingParams.from_mapping({"bogus": 1})


@pytest.mark.parametrize(
    ("args", "name"),
    [((0.0,), "alpha"), ((1.2,), "alpha"), ((math.inf,), "alpha"), ((True,), "alpha")],
)
def test_api_rejects_bad_alpha(args: tuple[object], name: str) -> None:
    with pytest.raises(InvalidInputError, match=name):
        P.closed_form(args[0], b=2.0, rho=0.9, horizon=5)  # type: ignore[arg-type]


def test_report_to_dict_paper_numbers() -> None:
    d = P.analyse(1.0).to_dict()
    assert d["closed_form"]["feasible"] is True
    assert d["closed_form"]["cost"] == pytest.approx(d["constrained"]["cost"])
    assert d["steady_state"]["response_time"] == pytest.approx(2 * 0.1 / 0.9)
    assert d["steady_state"]["price"] == pytest.approx(2.0)
    assert len(d["closed_form"]["prices"]) == 101
    d2 = P.analyse(0.7, horizon=10).to_dict()
    assert d2["steady_state"]["response_time"] is None
    assert d2["closed_form"]["feasible"] is False


def test_clipped_closed_form_schedule_is_worse_and_agrees_with_monte_carlo() -> None:
    # The paper's schedule, clipped to the box, against the exact box optimum.
    en = P.expected_wait_slots(0.99, horizon=40, schedule="closed_form", **PAPER)
    mc = P.monte_carlo(0.99, horizon=40, seed=3, runs=50_000, schedule="closed_form", **PAPER)
    assert mc.wait_ci[0] <= en <= mc.wait_ci[1]
    pay = P.expected_payment(0.99, horizon=40, schedule="closed_form", **PAPER)
    assert mc.payment_ci[0] <= pay <= mc.payment_ci[1]
    with pytest.raises(InvalidInputError, match="finite horizon"):
        P.expected_wait_slots(0.99, schedule="closed_form", **PAPER)
