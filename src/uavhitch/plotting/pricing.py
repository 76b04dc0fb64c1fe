"""Figures of Stage I: the paper's Figs. 2–4 (price, response time, ``Q_t`` and ``M_t``).

Each function takes a :class:`uavhitch.pricing.ClosedFormSchedule` (and optionally the
box-constrained schedule to overlay) and writes PNG files; nothing is shown on screen.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from uavhitch._io import atomic_savefig
from uavhitch.pricing import ClosedFormSchedule, ConstrainedSchedule

__all__ = ["plot_paper_figures", "plot_pricing"]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _title(cf: ClosedFormSchedule) -> str:
    return f"α = {cf.alpha:g}, b = {cf.b:g}, ρ = {cf.rho:g}, $T_w$ = {cf.horizon}"


def _draw_price(ax: Any, cf: ClosedFormSchedule, cs: ConstrainedSchedule | None) -> None:
    t = np.arange(cf.horizon + 1)
    ax.plot(t, cf.prices, label="closed form p(t) (eq 6)")
    if cs is not None and not np.allclose(cs.prices, cf.prices):
        ax.plot(t, cs.prices, "--", label="box-constrained p*(t)")
    ax.axhline(cf.b, color="grey", lw=0.8, ls=":", label="b")
    ax.set_xlabel("time slot t")
    ax.set_ylabel("price p(t)")
    ax.set_title("Fig. 2: optimal dynamic price")
    ax.legend(loc="best", fontsize=8)


def _draw_wait(ax: Any, cf: ClosedFormSchedule, cs: ConstrainedSchedule | None) -> None:
    t = np.arange(cf.horizon + 1)
    ax.plot(t, cf.response_times, label="closed form W̄(t) (eqs 5/7)")
    if cs is not None and not np.allclose(cs.response_times, cf.response_times):
        ax.plot(t, cs.response_times, "--", label="box-constrained W̄*(t)")
    ax.set_xlabel("time slot t")
    ax.set_ylabel("expected response time W̄(t) (slots)")
    ax.set_title("Fig. 3: vehicle response time")
    ax.legend(loc="best", fontsize=8)


def _draw_qm(ax: Any, cf: ClosedFormSchedule) -> None:
    t = np.arange(cf.horizon + 1)
    ax.plot(t, cf.Q, label="$Q_t$ (eq 8)")
    ax.plot(t, cf.M, label="$M_t$ (eq 9)")
    ax.set_xlabel("time slot t")
    ax.set_ylabel("value-function coefficient")
    ax.set_title("Fig. 4: $Q_t$ and $M_t$")
    ax.legend(loc="best", fontsize=8)


def plot_pricing(
    cf: ClosedFormSchedule,
    path: str | Path,
    *,
    constrained: ConstrainedSchedule | None = None,
    dpi: int = 120,
) -> Path:
    """Write one PNG with three panels: p(t), W̄(t), and ``Q_t``/``M_t``.

    Parameters
    ----------
    cf
        The closed-form schedule.
    path
        Output file (PNG).
    constrained
        Box-constrained schedule to overlay where it differs from the closed form.
    dpi
        Resolution.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    plt = _pyplot()
    out = Path(path)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    _draw_price(axes[0], cf, constrained)
    _draw_wait(axes[1], cf, constrained)
    _draw_qm(axes[2], cf)
    fig.suptitle(f"Stage I dynamic pricing ({_title(cf)})")
    fig.tight_layout()
    atomic_savefig(fig, out, dpi=dpi)
    plt.close(fig)
    return out


def plot_paper_figures(
    cf: ClosedFormSchedule,
    directory: str | Path,
    *,
    constrained: ConstrainedSchedule | None = None,
    dpi: int = 120,
) -> tuple[Path, Path, Path]:
    """Write the paper's Figs. 2, 3, 4 as ``fig2_price.png``, ``fig3_response_time.png``
    and ``fig4_QM.png`` in ``directory`` (created if needed).

    Parameters
    ----------
    cf
        The closed-form schedule (the paper uses alpha = 1, b = 2, rho = 0.9, Tw = 100).
    directory
        Output directory.
    constrained
        Box-constrained schedule to overlay where it differs.
    dpi
        Resolution.

    Returns
    -------
    tuple of pathlib.Path
        The three files.
    """
    plt = _pyplot()
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    paths = (out / "fig2_price.png", out / "fig3_response_time.png", out / "fig4_QM.png")
    for i, target in enumerate(paths):
        fig, ax = plt.subplots(figsize=(6, 4.2))
        if i == 0:
            _draw_price(ax, cf, constrained)
        elif i == 1:
            _draw_wait(ax, cf, constrained)
        else:
            _draw_qm(ax, cf)
        ax.set_title(f"{ax.get_title()}\n{_title(cf)}", fontsize=10)
        fig.tight_layout()
        atomic_savefig(fig, target, dpi=dpi)
        plt.close(fig)
    return paths
