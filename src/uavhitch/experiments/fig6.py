"""Fig. 6: delivery failure rate against the number of transit edges.

Direct flight, single-hop (Algorithm 3) and multi-hop CABPS (Algorithm 4) plan the
same scenarios (runs that differ only in the planner share their seed) with a small
flight budget, for a growing number of interchange routes (``n_routes``, the
"transit edges"). The paper: multi-hop failures fall to 0 % against about 70 % for
direct flight and 65 % for single-hop.

The failure rate of a setting is the mean package failure rate over its runs, a run
that raised or passed its time limit counting as 100 % (it delivered nothing).

As in the paper, Layer 1 allocates on the multimodal passage times whatever the
planner. A planner name with the suffix ``+own`` (``direct+own``, ``single_hop+own``)
allocates on the planner's own network instead: a fairer baseline for the planners
that cannot use several rides.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from uavhitch.experiments._stage2 import (
    PLAN_VALID_MEAN,
    RUN_COUNTS,
    STAGE2_PARAMETERS,
    by_setting,
    counts_note,
    failure_rate_with_failed_runs,
    grid_rows,
    plot_lines,
    run_planner,
    setting_column,
    setting_values,
    write_summary_csv,
)
from uavhitch.experiments.results import SettingSummary, write_table
from uavhitch.experiments.runner import Experiment, ExperimentConfig

__all__ = ["EXPERIMENT", "PAPER_FIG6", "run"]

#: What the paper states about Fig. 6 (final failure rates, read from its text).
PAPER_FIG6 = {"direct": 0.70, "single_hop": 0.65, "cabps": 0.0}

_LABELS = {"direct": "direct flight", "single_hop": "single-hop", "cabps": "multi-hop (CABPS)",
           "cbs": "multi-hop (CBS)", "direct+own": "direct flight, own allocation",
           "single_hop+own": "single-hop, own allocation"}  # fmt: skip


run = run_planner
"""One run: a fresh scenario planned with the setting's planner."""


def summarize(
    summaries: Sequence[SettingSummary], config: ExperimentConfig, out_dir: Path
) -> list[Path]:
    """Write ``fig6.png`` and ``fig6.md``/``.csv`` (failure rate by routes × planner)."""
    routes = setting_values(summaries, "n_routes", int)
    planners = setting_values(summaries, "planner", str, sort=False)
    cell = by_setting(summaries, ("n_routes", int), ("planner", str))
    rows = grid_rows(
        routes,
        planners,
        cell,
        lambda s: f"{100 * failure_rate_with_failed_runs(s):.1f} % ({s.ok_fraction()})",
    )
    md = out_dir / "fig6.md"
    notes = [
        "Package failure rate (a failed or timed-out run counts as 100 %); runs ok / total "
        "in brackets. Paper (final values): direct about 70 %, single-hop about 65 %, "
        "multi-hop 0 %.",
        counts_note(config),
    ]
    write_table(
        ["routes"] + [_LABELS.get(p, p) for p in planners],
        rows,
        markdown=md,
        title="Fig. 6: delivery failure rate",
        notes=notes,
    )
    csv_path = out_dir / "fig6.csv"
    write_summary_csv(
        csv_path,
        summaries,
        [
            setting_column("n_routes", int),
            setting_column("planner"),
            *RUN_COUNTS,
            ("failure_rate", failure_rate_with_failed_runs),
            ("failure_rate_ok_runs", lambda s: s.mean("failure_rate")),
            "rides_per_delivery",
            PLAN_VALID_MEAN,
            ("paper_final", lambda s: PAPER_FIG6.get(str(s.setting["planner"]))),
        ],
    )
    fig = out_dir / "fig6.png"
    plot_lines(
        summaries,
        x_key="n_routes",
        line_key="planner",
        y=failure_rate_with_failed_runs,
        path=fig,
        xlabel="number of interchange routes (transit edges)",
        ylabel="package delivery failure rate (%)",
        title="Fig. 6: failure rate vs transit edges",
        line_label=lambda p: _LABELS.get(p, p),
        percent=True,
    )
    return [md, csv_path, fig]


EXPERIMENT = Experiment(
    name="fig6",
    runner="uavhitch.experiments.fig6:run",
    parameters=STAGE2_PARAMETERS,
    summarize=summarize,
    paired=("planner",),
    description="Fig. 6: failure rate against transit edges for direct, single-hop, multi-hop",
)
