"""Stage I pricing: the paper's Figs. 2–4 and the UAV waiting time against traffic.

Two parts, both from :mod:`uavhitch.pricing`:

* Figs. 2–4 (deterministic): the closed-form schedule (eqs 6–9) for ``alpha_fig``
  (the paper: ``alpha = 1``, ``b = 2``, ``rho = 0.9``, ``Tw = 100``): ``p(t)`` (Fig. 2),
  ``W̄(t)`` (Fig. 3), ``Q_t`` and ``M_t`` (Fig. 4). Computed once in the summary.
* A sweep over the traffic density ``alpha``: each run simulates ``mc_uavs`` UAVs
  waiting for a ride under the box-constrained infinite-horizon schedule (eq 1,
  :func:`uavhitch.pricing.monte_carlo`, seeded by the run's seed) and records the
  simulated mean wait and payment beside the analytic ``E[N]`` and expected payment
  (ERRATA 3) and the paper's steady ``W̄`` (eq 23). The runs check the analytic
  waiting time that the planner uses; the paper's ``W̄`` is shown to explain why it
  is not used for ``alpha < 1`` (ERRATA 2–3).

Metrics per run: ``mc_wait_slots``, ``mc_payment``, ``analytic_wait_slots``,
``analytic_payment``, ``paper_steady_wait_slots``, ``closed_form_max_price``,
``closed_form_feasible`` (0/1), ``wait_z`` (simulated − analytic mean, in standard
errors).
"""

from __future__ import annotations

import contextlib
import logging
import math
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uavhitch import pricing
from uavhitch.experiments.results import SettingSummary, saved_figure, write_table
from uavhitch.experiments.runner import Experiment, ExperimentConfig

__all__ = ["EXPERIMENT", "run"]


@contextlib.contextmanager
def _quiet(name: str) -> Iterator[None]:
    log = logging.getLogger(name)
    old = log.level
    log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        log.setLevel(old)


def run(setting: Mapping[str, Any], *, seed: int) -> dict[str, Any]:
    """One run: simulate ``mc_uavs`` waiting UAVs at density ``alpha``."""
    alpha, b, rho = float(setting["alpha"]), float(setting["b"]), float(setting["rho"])
    horizon = int(setting["horizon"])
    n = int(setting["mc_uavs"])
    mc = pricing.monte_carlo(alpha, b=b, rho=rho, horizon=None, seed=seed, runs=n)
    wait = pricing.expected_wait_slots(alpha, b=b, rho=rho)
    pay = pricing.expected_payment(alpha, b=b, rho=rho)
    steady = pricing.steady_state(alpha, b=b, rho=rho)
    with _quiet("uavhitch.pricing"):  # its warning that eq 6 breaks p <= b is expected here
        cf = pricing.closed_form(alpha, b=b, rho=rho, horizon=horizon)
    lo, hi = mc.wait_ci
    # The interval is mean ± z·se at confidence mc.confidence; recover se from it.
    from scipy.stats import norm

    z = float(norm.ppf(0.5 + mc.confidence / 2.0))
    se = (hi - lo) / (2.0 * z) if hi > lo else 0.0
    return {
        "mc_wait_slots": mc.wait_mean,
        "mc_payment": mc.payment_mean,
        "analytic_wait_slots": wait,
        "analytic_payment": pay,
        "paper_steady_wait_slots": steady.response_time,
        "closed_form_max_price": cf.max_price,
        "closed_form_feasible": int(cf.feasible),
        "wait_z": (mc.wait_mean - wait) / se if se > 0 else 0.0,
    }


def summarize(
    summaries: Sequence[SettingSummary], config: ExperimentConfig, out_dir: Path
) -> list[Path]:
    """Write ``pricing.md``/``.csv`` (wait and payment against alpha) and the figure."""
    header = [
        "alpha",
        "runs ok",
        "E[N] analytic (slots)",
        "E[N] simulated (mean ± sd over runs)",
        "payment analytic",
        "payment simulated",
        "paper W̄ eq 23 (slots)",
        "closed form max p",
    ]
    rows: list[list[Any]] = []
    csv_rows: list[list[Any]] = []
    for s in summaries:
        sim = s.metrics.get("mc_wait_slots")
        simp = s.metrics.get("mc_payment")
        rows.append(
            [
                s.setting["alpha"],
                s.ok_fraction(),
                s.mean("analytic_wait_slots"),
                f"{sim.mean:.4g} ± {sim.std:.2g}" if sim else None,
                s.mean("analytic_payment"),
                s.mean("mc_payment") if simp else None,
                s.mean("paper_steady_wait_slots"),
                s.mean("closed_form_max_price"),
            ]
        )
        csv_rows.append(
            [
                s.setting["alpha"],
                s.n_total,
                s.n_ok,
                s.n_failed,
                s.n_timeout,
                s.mean("analytic_wait_slots"),
                sim.mean if sim else None,
                sim.std if sim else None,
                s.mean("analytic_payment"),
                s.mean("mc_payment"),
                s.mean("paper_steady_wait_slots"),
                s.mean("closed_form_max_price"),
            ]
        )
    b, rho = config.fixed.get("b"), config.fixed.get("rho")
    notes = [
        f"b = {b}, rho = {rho}; {config.runs} runs per alpha, each simulating "
        f"{config.fixed.get('mc_uavs')} UAVs under the box-constrained infinite-horizon "
        "schedule. E[N] counts the slots without acceptance before the accepting one.",
        "The paper's W̄ (eq 23) is the expected count of non-accepting slots of a process "
        "that never stops, not one UAV's wait, and needs prices above b when alpha < 1 "
        "(ERRATA 2-3).",
    ]
    md, csv_path = out_dir / "pricing.md", out_dir / "pricing.csv"
    write_table(header, rows, markdown=md, title="Stage I: waiting time and payment", notes=notes)
    write_table(
        [
            "alpha",
            "n_total",
            "n_ok",
            "n_failed",
            "n_timeout",
            "wait_analytic_slots",
            "wait_simulated_mean_slots",
            "wait_simulated_std_slots",
            "payment_analytic",
            "payment_simulated",
            "paper_steady_wait_slots",
            "closed_form_max_price",
        ],
        csv_rows,
        csv_path=csv_path,
    )
    fig = out_dir / "pricing.png"
    _plot(summaries, config, fig)
    return [md, csv_path, fig]


def _plot(summaries: Sequence[SettingSummary], config: ExperimentConfig, path: Path) -> None:
    b, rho = float(config.fixed["b"]), float(config.fixed["rho"])
    horizon = int(config.fixed["horizon"])
    alpha_fig = float(config.fixed["alpha_fig"])
    with _quiet("uavhitch.pricing"):
        cf = pricing.closed_form(alpha_fig, b=b, rho=rho, horizon=horizon)
    t = np.arange(horizon + 1)
    with saved_figure(path, 2, 2, figsize=(9.0, 6.6)) as (_, axes):
        ax = axes[0, 0]
        ax.plot(t, cf.prices, "-", color="C0")
        ax.axhline(b, color="grey", lw=0.8, ls=":")
        ax.set(xlabel="slot t", ylabel="price p(t)", title=f"Fig. 2: p(t), alpha = {alpha_fig:g}")
        ax = axes[0, 1]
        ax.plot(t, cf.response_times, "-", color="C1")
        ax.set(xlabel="slot t", ylabel="W̄(t) (slots)", title="Fig. 3: response time W̄(t)")
        ax = axes[1, 0]
        ax.plot(t, cf.Q, "-", label="Q_t (eq 8)")
        ax.plot(t, cf.M, "-", label="M_t (eq 9)")
        ax.set(xlabel="slot t", title=f"Fig. 4: Q_t, M_t (b = {b:g}, rho = {rho:g})")
        ax.legend()
        ax = axes[1, 1]
        alphas = [float(s.setting["alpha"]) for s in summaries]
        analytic = [s.mean("analytic_wait_slots") for s in summaries]
        sim = [s.metrics.get("mc_wait_slots") for s in summaries]
        ax.plot(alphas, analytic, "-", color="C2", label="E[N], analytic (planner)")
        ax.errorbar(
            alphas,
            [m.mean if m else math.nan for m in sim],
            yerr=[m.std if m else 0.0 for m in sim],
            fmt="o",
            color="C2",
            ms=4,
            label="E[N], simulated (± sd over runs)",
        )
        ax.plot(
            alphas,
            [s.mean("paper_steady_wait_slots") for s in summaries],
            "--",
            color="C3",
            label="paper W̄ (eq 23)",
        )
        ax.set_yscale("log")
        ax.set(xlabel="traffic density alpha", ylabel="slots", title="UAV waiting time")
        ax.legend(fontsize=7)


EXPERIMENT = Experiment(
    name="pricing",
    runner="uavhitch.experiments.pricing:run",
    parameters={
        "alpha": (int, float),
        "b": (int, float),
        "rho": float,
        "horizon": int,
        "mc_uavs": int,
        "alpha_fig": (int, float),
    },
    summarize=summarize,
    description="Stage I: Figs. 2-4 and the UAV waiting time against traffic density",
)
