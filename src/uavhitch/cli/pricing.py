"""``uavhitch pricing``: Stage I dynamic pricing at one interchange."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from uavhitch._io import check_output_dir
from uavhitch.cli._common import check_distinct, check_plot_path
from uavhitch.errors import InvalidInputError

_DESCRIPTION = """\
Stage I of the paper for one interchange: the closed-form schedule (eqs 6-9 with the
missing constant S_t), steady states (eqs 16, 17, 23, 24), the exact optimum under the
price box [0, b], one UAV's expected waiting time E[N] (failed slots before the
accepting one; the accepting slot is not counted) and the expected payment per hitch.

--json prints one JSON object (keys: params, closed_form, steady_state, constrained,
infinite_horizon, expected_wait_slots, expected_payment, ...). Undefined values are
null; steady_state.response_time is null for alpha < 1, where eq (23) has no meaning.
"""


def register(subparsers: Any) -> None:
    """Add the ``pricing`` subcommand."""
    p = subparsers.add_parser(
        "pricing",
        help="Stage I dynamic pricing of rides at one interchange",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--alpha",
        type=str,
        default="1",
        help="probability that a suitable vehicle passes in one slot, in (0, 1] (default 1)",
    )
    p.add_argument("--b", type=str, default="2", help="private costs ~ U[0, b], b > 0 (default 2)")
    p.add_argument("--rho", type=str, default="0.9", help="discount factor in (0, 1) (default 0.9)")
    p.add_argument(
        "--horizon", type=str, default="100", help="horizon Tw >= 0 in slots (default 100)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        help="write one PNG with three panels: p(t), W̄(t), Q_t and M_t",
    )
    p.add_argument(
        "--figures-dir",
        metavar="DIR",
        help="write the paper's Figs 2-4 separately as DIR/fig2_price.png, "
        "DIR/fig3_response_time.png and DIR/fig4_QM.png",
    )
    p.set_defaults(func=run)


def _number(flag: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise InvalidInputError(f"{flag} must be a number, got {text!r}") from None


def _check_args(args: argparse.Namespace) -> tuple[float, float, float, int]:
    """Parse and check the parameters; bad ones raise one-line InvalidInputError."""
    alpha = _number("--alpha", args.alpha)
    if not (math.isfinite(alpha) and 0.0 < alpha <= 1.0):
        raise InvalidInputError(f"--alpha must be in (0, 1], got {args.alpha!r}")
    b = _number("--b", args.b)
    if not (math.isfinite(b) and b > 0.0):
        raise InvalidInputError(f"--b must be a finite number > 0, got {args.b!r}")
    rho = _number("--rho", args.rho)
    if not (math.isfinite(rho) and 0.0 < rho < 1.0):
        raise InvalidInputError(f"--rho must be in (0, 1), got {args.rho!r}")
    try:
        horizon = int(str(args.horizon))
    except ValueError:
        raise InvalidInputError(
            f"--horizon must be an integer >= 0, got {args.horizon!r}"
        ) from None
    if horizon < 0:
        raise InvalidInputError(f"--horizon must be an integer >= 0, got {horizon}")
    return alpha, b, rho, horizon


def run(args: argparse.Namespace) -> int:
    """Run ``uavhitch pricing``; return the exit code."""
    alpha, b, rho, horizon = _check_args(args)
    check_plot_path(args.plot)
    check_output_dir(args.figures_dir, option="--figures-dir")
    if args.figures_dir is not None and args.plot is not None:
        names = ("fig2_price.png", "fig3_response_time.png", "fig4_QM.png")
        check_distinct(
            [("--plot", Path(args.plot))]
            + [("--figures-dir", Path(args.figures_dir) / n) for n in names]
        )
    from uavhitch.pricing import analyse

    report = analyse(alpha, b=b, rho=rho, horizon=horizon)
    if args.plot or args.figures_dir:
        from uavhitch.plotting.pricing import plot_paper_figures, plot_pricing

        if args.plot:
            plot_pricing(report.closed_form, args.plot, constrained=report.constrained)
        if args.figures_dir:
            plot_paper_figures(report.closed_form, args.figures_dir, constrained=report.constrained)
    if args.json:
        print(json.dumps(report.to_dict(), allow_nan=False))
    else:
        print(report.summary())
        if args.plot:
            print(f"  figure: {args.plot}")
        if args.figures_dir:
            print(
                f"  figures: {args.figures_dir}/fig2_price.png, fig3_response_time.png, fig4_QM.png"
            )
    return 0
