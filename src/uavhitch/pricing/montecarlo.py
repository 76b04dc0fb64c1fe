"""A seeded, vectorised simulation of the real acceptance process (eq 1)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavhitch._limits import check_count, check_seed, memory_budget
from uavhitch.errors import InvalidInputError
from uavhitch.pricing._checks import _check_all, _check_float, _check_horizon, _ro
from uavhitch.pricing.waiting import _schedule_prices
from uavhitch.types import PricingSchedule

#: Arrays per simulated UAV: waits (int64), prices (float64), the alive index and
#: the per-slot draws and masks.
_BYTES_PER_RUN = 64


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


def monte_carlo(
    alpha: float,
    *,
    b: float,
    rho: float,
    horizon: int | None = None,
    seed: int = 0,
    runs: int = 100_000,
    confidence: float = 0.999,
    schedule: PricingSchedule = "constrained",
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
    budget = memory_budget()
    check_count(
        "runs",
        runs,
        minimum=2,
        maximum=budget // _BYTES_PER_RUN,
        why=f"about {_BYTES_PER_RUN} bytes of arrays per run; the memory limit is "
        f"{budget / 2**30:,.1f} GiB (half of this machine's memory, or UAVHITCH_MEMORY_GB)",
    )
    conf = _check_float("confidence", confidence)
    if not 0.0 < conf < 1.0:
        raise InvalidInputError(f"confidence must be in (0, 1), got {conf!r}")
    check_seed(seed)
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
