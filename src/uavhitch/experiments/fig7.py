"""Fig. 7: delivery time against interchange capacity, for several response times.

CABPS plans the same scenarios (runs that differ only in ``capacity`` or ``max_wait``
share their seed) with interchange capacity C̄ = 1, 2, ... and the Stage I waiting
times W_i scaled so that the largest is ``max_wait`` seconds (the paper's "maximum
vehicle response time"). The flight budget is small so that UAVs must hitch and
meet at interchanges. The paper: delivery time falls as C̄ grows (fewer conflicts)
and is lower for smaller response times.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from uavhitch.experiments._stage2 import (
    STAGE2_PARAMETERS,
    STAGE2_REQUIRES,
    build_scenario,
    counts_note,
    failure_rate_with_failed_runs,
    plan_metrics,
    plot_lines,
)
from uavhitch.experiments.results import SettingSummary, write_table
from uavhitch.experiments.runner import Experiment, ExperimentConfig

__all__ = ["EXPERIMENT", "run"]


def run(setting: Mapping[str, Any], *, seed: int) -> dict[str, Any]:
    """One run: a fresh scenario (W_i rescaled) planned with CABPS."""
    return plan_metrics(build_scenario(setting, seed), setting)


def summarize(
    summaries: Sequence[SettingSummary], config: ExperimentConfig, out_dir: Path
) -> list[Path]:
    """Write ``fig7.png`` and ``fig7.md``/``.csv``."""
    caps = sorted({int(s.setting["capacity"]) for s in summaries})
    waits = sorted({float(s.setting["max_wait"]) for s in summaries})
    cell = {(int(s.setting["capacity"]), float(s.setting["max_wait"])): s for s in summaries}
    rows = []
    for c in caps:
        row: list[Any] = [c]
        for w in waits:
            s = cell.get((c, w))
            row.append(
                None
                if s is None or not s.n_ok
                else f"{s.mean('delivery_per_subtask_s'):.1f} / {s.mean('makespan_s'):.0f} "
                f"({s.ok_fraction()})"
            )
        rows.append(row)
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
    write_table(
        ["capacity", "max_wait_s", "n_total", "n_ok", "n_failed", "n_timeout",
         "delivery_per_subtask_s", "makespan_s", "package_failure_rate", "rides_per_delivery",
         "plan_valid_mean"],
        [
            [int(s.setting["capacity"]), float(s.setting["max_wait"]), s.n_total, s.n_ok,
             s.n_failed, s.n_timeout, s.mean("delivery_per_subtask_s"), s.mean("makespan_s"),
             failure_rate_with_failed_runs(s), s.mean("rides_per_delivery"),
             s.mean("plan_valid")]
            for s in summaries
        ],
        csv_path=csv_path,
    )  # fmt: skip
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
    requires=STAGE2_REQUIRES,
    paired=("capacity", "max_wait"),
    description="Fig. 7: delivery time against interchange capacity and response time",
)
