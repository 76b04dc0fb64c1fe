"""Table 2: computation and delivery times against the fleet N and depots K (M = 100).

For every (N, K) the paper reports, over 50 runs, the average computation time of a
subtask's path planning, the average delivery time of a subtask and the maximum
delivery time of any UAV (the makespan). Each run here plans a fresh scenario with
CABPS (Algorithm 1 → Algorithm 4; see :mod:`uavhitch.experiments._stage2` for the
scenario and the metrics). Runs that differ only in N share their seed, so for one K
every fleet size plans the same depots and packages.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from uavhitch.experiments._stage2 import (
    PACKAGE_FAILURE_RATE,
    PLAN_VALID_MEAN,
    RUN_COUNTS,
    STAGE2_PARAMETERS,
    by_setting,
    counts_note,
    grid_rows,
    run_planner,
    setting_column,
    setting_values,
    write_summary_csv,
)
from uavhitch.experiments.results import SettingSummary, saved_figure, write_table
from uavhitch.experiments.runner import Experiment, ExperimentConfig

__all__ = ["EXPERIMENT", "PAPER_TABLE2", "run"]

#: The paper's Table 2: (avg computation s, avg delivery s, max delivery s) by N, K.
PAPER_TABLE2: dict[int, dict[int, tuple[float, float, float]]] = {
    1: {1: (0.237, 52.0, 5202), 3: (0.037, 27.8, 2779), 5: (0.005, 15.4, 1541),
        10: (0.005, 12.9, 1289), 20: (0.003, 9.5, 945), 30: (0.0002, 7.5, 747)},
    5: {1: (0.236, 52.1, 1244), 3: (0.038, 27.8, 666), 5: (0.005, 15.3, 404),
        10: (0.005, 12.7, 312), 20: (0.003, 9.2, 220), 30: (0.0001, 7.0, 170)},
    10: {1: (0.243, 52.2, 688), 3: (0.038, 27.8, 383), 5: (0.004, 15.2, 224),
         10: (0.005, 12.6, 182), 20: (0.002, 8.6, 128), 30: (0.0002, 6.5, 96)},
    20: {1: (0.244, 52.3, 392), 3: (0.038, 27.7, 223), 5: (0.004, 15.0, 139),
         10: (0.005, 12.3, 112), 20: (0.002, 8.3, 78), 30: (0.0001, 6.0, 60)},
    30: {1: (0.245, 52.5, 301), 3: (0.039, 27.7, 179), 5: (0.004, 14.8, 108),
         10: (0.005, 12.1, 94), 20: (0.002, 8.1, 64), 30: (0.0001, 5.8, 50)},
}  # fmt: skip


run = run_planner
"""One run: a fresh scenario planned with the setting's planner."""


def _paper_cell(values: tuple[float, float, float]) -> str:
    return "{" + ", ".join(f"{v:g}" for v in values) + "}"


def _triple(s: SettingSummary) -> str:
    if not s.n_ok:
        return f"— ({s.ok_fraction()})"
    return (
        f"{{{s.mean('compute_per_subtask_s'):.4f}, {s.mean('delivery_per_subtask_s'):.1f}, "
        f"{s.mean('makespan_s'):.0f}}} ({s.ok_fraction()})"
    )


def summarize(
    summaries: Sequence[SettingSummary], config: ExperimentConfig, out_dir: Path
) -> list[Path]:
    """Write ``table2.md`` (the paper's layout) and ``table2.csv`` (one row per setting)."""
    ns = setting_values(summaries, "N", int)
    ks = setting_values(summaries, "K", int)
    cell = by_setting(summaries, ("N", int), ("K", int))
    rows = grid_rows(ns, ks, cell, _triple)
    paper_rows = [
        [n]
        + [_paper_cell(PAPER_TABLE2[n][k]) if k in PAPER_TABLE2.get(n, {}) else None for k in ks]
        for n in ns
    ]
    md = out_dir / "table2.md"
    notes = [
        "Cells: {avg computation time per subtask (s), avg delivery time per subtask (s), "
        "max delivery time = makespan (s)} over the successful runs (n_ok/n_total).",
        counts_note(config),
    ]
    write_table(
        ["N"] + [f"K={k}" for k in ks],
        rows,
        markdown=md,
        title="Table 2 (this run)",
        notes=notes,
    )
    paper_md = out_dir / "table2-paper.md"
    write_table(
        ["N"] + [f"K={k}" for k in ks], paper_rows, markdown=paper_md, title="Table 2 (paper)"
    )
    csv_path = out_dir / "table2.csv"
    write_summary_csv(
        csv_path,
        summaries,
        [
            setting_column("N", int),
            setting_column("K", int),
            *RUN_COUNTS,
            "compute_per_subtask_s",
            "delivery_per_subtask_s",
            "makespan_s",
            ("makespan_std_s", _makespan_std),
            PACKAGE_FAILURE_RATE,
            "rides_per_delivery",
            PLAN_VALID_MEAN,
            ("paper_compute_s", lambda s: _paper(s)[0]),
            ("paper_delivery_s", lambda s: _paper(s)[1]),
            ("paper_makespan_s", lambda s: _paper(s)[2]),
        ],
    )
    fig = out_dir / "table2.png"
    _plot(cell, ns, ks, fig)
    return [md, paper_md, csv_path, fig]


def _makespan_std(s: SettingSummary) -> float | None:
    mk = s.metrics.get("makespan_s")
    return mk.std if mk else None


def _paper(s: SettingSummary) -> tuple[float | None, float | None, float | None]:
    """The paper's Table 2 cell of the summary's (N, K), or three ``None``."""
    return PAPER_TABLE2.get(int(s.setting["N"]), {}).get(int(s.setting["K"]), (None, None, None))


def _plot(
    cell: Mapping[tuple[Any, ...], SettingSummary], ns: list[int], ks: list[int], path: Path
) -> None:
    with saved_figure(path, 1, 2, figsize=(10.0, 4.0)) as (_, axes):
        for n in ns:
            xs = [k for k in ks if (n, k) in cell]
            axes[0].plot(xs, [cell[(n, k)].mean("makespan_s") for k in xs], "o-", label=f"N={n}")
            axes[1].plot(
                xs, [cell[(n, k)].mean("delivery_per_subtask_s") for k in xs], "o-", label=f"N={n}"
            )
        axes[0].set(xlabel="depots K", ylabel="max delivery time (s)", title="Makespan")
        axes[1].set(xlabel="depots K", ylabel="delivery time per subtask (s)", title="Per subtask")
        for ax in axes:
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)


EXPERIMENT = Experiment(
    name="table2",
    runner="uavhitch.experiments.table2:run",
    parameters=STAGE2_PARAMETERS,
    summarize=summarize,
    paired=("N",),
    description="Table 2: computation and delivery times against UAVs N and depots K",
)
