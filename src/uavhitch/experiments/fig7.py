"""Fig. 7: delivery time against interchange capacity, for several response times.

CABPS plans the same scenarios (runs that differ only in ``capacity`` or ``max_wait``
share their seed) with interchange capacity C̄ = 1, 2, ... and the Stage I waiting
times W_i scaled so that the largest is ``max_wait`` seconds (the paper's "maximum
vehicle response time"). The flight budget is small so that UAVs must hitch and
meet at interchanges. The paper: delivery time falls as C̄ grows (fewer conflicts)
and is lower for smaller response times.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from uavhitch.experiments._stage2 import (
    PACKAGE_FAILURE_RATE,
    PLAN_VALID_MEAN,
    RUN_COUNTS,
    STAGE2_PARAMETERS,
    by_setting,
    counts_note,
    grid_rows,
    plot_lines,
    run_planner,
    setting_column,
    setting_values,
    write_summary_csv,
)
from uavhitch.experiments.results import SettingSummary, write_table
from uavhitch.experiments.runner import Experiment, ExperimentConfig

__all__ = ["EXPERIMENT", "run"]


run = run_planner
"""One run: a fresh scenario (W_i rescaled) planned with the setting's planner (CABPS)."""


def summarize(
    summaries: Sequence[SettingSummary], config: ExperimentConfig, out_dir: Path
) -> list[Path]:
    """Write ``fig7.png`` and ``fig7.md``/``.csv``."""
    caps = setting_values(summaries, "capacity", int)
    waits = setting_values(summaries, "max_wait", float)
    cell = by_setting(summaries, ("capacity", int), ("max_wait", float))
    rows = grid_rows(
        caps,
        waits,
        cell,
        lambda s: (
            f"{s.mean('delivery_per_subtask_s'):.1f} / {s.mean('makespan_s'):.0f} "
            f"({s.ok_fraction()})"
            if s.n_ok
            else None
        ),
    )
    md = out_dir / "fig7.md"
    write_table(
        ["capacity"] + [f"max W = {w:g} s" for w in waits],
        rows,
        markdown=md,
        title="Fig. 7: delivery time per subtask / makespan (s)",
        notes=[
            "Means over the successful runs (n_ok/n_total). Paper: delivery time falls "
            "with capacity and is lower for smaller response times.",
            counts_note(config),
        ],
    )
    csv_path = out_dir / "fig7.csv"
    write_summary_csv(
        csv_path,
        summaries,
        [
            setting_column("capacity", int),
            ("max_wait_s", lambda s: float(s.setting["max_wait"])),
            *RUN_COUNTS,
            "delivery_per_subtask_s",
            "makespan_s",
            PACKAGE_FAILURE_RATE,
            "rides_per_delivery",
            PLAN_VALID_MEAN,
        ],
    )
    fig = out_dir / "fig7.png"
    plot_lines(
        summaries,
        x_key="capacity",
        line_key="max_wait",
        y=lambda s: s.mean("delivery_per_subtask_s"),
        path=fig,
        xlabel="interchange capacity C̄",
        ylabel="average delivery time per subtask (s)",
        title="Fig. 7: delivery time vs interchange capacity",
        line_label=lambda w: f"max response time {w:g} s",
    )
    return [md, csv_path, fig]


EXPERIMENT = Experiment(
    name="fig7",
    runner="uavhitch.experiments.fig7:run",
    parameters=STAGE2_PARAMETERS,
    summarize=summarize,
    paired=("capacity", "max_wait"),
    description="Fig. 7: delivery time against interchange capacity and response time",
)
