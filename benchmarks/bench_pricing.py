"""Benchmark Stage I pricing: network helpers and the box-constrained solver.

Run: ``python benchmarks/bench_pricing.py`` (prints a Markdown table). Medians of
several runs; the baseline is scipy's L-BFGS-B on the same bounded problem, run in the
same process.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np
from scipy.optimize import minimize

from uavhitch import pricing as P


def _median_seconds(fn: Callable[[], object], repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _cold(alphas: np.ndarray, params: P.PricingParams) -> Callable[[], object]:
    def run() -> object:
        P._infinite_stats.cache_clear()
        P._infinite_schedule.cache_clear()
        return P.waiting_time_seconds(alphas, params)

    return run


def _lbfgsb(alpha: float, b: float, rho: float, tw: int) -> float:
    k = alpha / b
    disc = rho ** np.arange(tw + 1)

    def f(p: np.ndarray) -> tuple[float, np.ndarray]:
        w = np.concatenate([[0.0], np.cumsum(1.0 - k * p)])
        tail = np.cumsum((disc * w)[::-1])[::-1]
        val = float(np.sum(disc * w**2) + np.sum(disc[:tw] * k * p**2))
        return val, 2.0 * k * (disc[:tw] * p - tail[1:])

    res = minimize(f, np.full(tw, b / 2), jac=True, method="L-BFGS-B", bounds=[(0, b)] * tw)
    return float(res.fun)


def main() -> None:
    params = P.PricingParams()
    rng = np.random.default_rng(0)
    near_one = np.sort(rng.uniform(0.978, 1.0, 500))  # box binds only in part: full solve
    spread = np.sort(rng.uniform(0.01, 1.0, 500))
    rows = [
        (
            "waiting_time_seconds, 500 distinct alpha in (0.978, 1), cold cache",
            _median_seconds(_cold(near_one, params)),
        ),
        (
            "waiting_time_seconds, same, warm cache",
            _median_seconds(lambda: P.waiting_time_seconds(near_one, params)),
        ),
        (
            "waiting_time_seconds, 500 distinct alpha in (0.01, 1), cold cache",
            _median_seconds(_cold(spread, params)),
        ),
    ]
    for tw in (100, 1000):
        ours = _median_seconds(lambda tw=tw: P.constrained_optimum(0.99, b=2, rho=0.9, horizon=tw))
        base = _median_seconds(lambda tw=tw: _lbfgsb(0.99, 2.0, 0.9, tw), repeat=3)
        rows.append((f"constrained_optimum alpha=0.99, Tw={tw}", ours))
        rows.append((f"  baseline scipy L-BFGS-B, Tw={tw} (ratio {base / ours:.0f}x)", base))
    rows.append(
        (
            "constrained_optimum alpha=0.99, Tw=100000",
            _median_seconds(lambda: P.constrained_optimum(0.99, b=2, rho=0.9, horizon=100_000), 3),
        )
    )
    rows.append(
        (
            "monte_carlo alpha=1, Tw=100, 100000 runs",
            _median_seconds(lambda: P.monte_carlo(1.0, b=2, rho=0.9, horizon=100, runs=100_000), 3),
        )
    )
    print("| case | median time |")
    print("|---|---|")
    for name, sec in rows:
        print(f"| {name} | {sec * 1e3:.2f} ms |")


if __name__ == "__main__":
    main()
