"""Fig. 8: delivery time against the maximum flight distance, beside vehicles only.

The UAV flies at ``speed_factor`` (the paper: 1.3) times the network's mean road
speed (total length / total travel time); its flight budget is
``max_flight_m / uav_speed`` seconds, so ``max_flight_m`` is the distance one battery
flies (with ``budget_mode = "per_leg"`` each of d→g and g→d' gets half). The
multimodal system plans with CABPS on 60 interchange routes; the vehicles-only
baseline serves the same packages from the same depots with N ground vehicles on
shortest road paths: Layer 1's allocation on the road-time matrix, whose tour costs
are the vehicles' delivery times. Runs that differ only in ``max_flight_m`` share
their seed (same scenarios). The paper: the multimodal system is at least twice as
fast, and faster the longer the UAV may fly.

Extra metrics: ``uav_speed``, ``vehicle_speed``, ``vehicle_makespan_s``,
``vehicle_delivery_per_subtask_s``, ``speedup_makespan`` and ``speedup_per_subtask``
(vehicles-only time / multimodal time).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uavhitch.allocation import allocate
from uavhitch.experiments._stage2 import (
    PACKAGE_FAILURE_RATE,
    RUN_COUNTS,
    STAGE2_PARAMETERS,
    build_network,
    build_scenario,
    counts_note,
    failure_rate_with_failed_runs,
    plan_metrics,
    setting_column,
    vehicle_speed,
    write_summary_csv,
)
from uavhitch.experiments.results import SettingSummary, saved_figure, write_table
from uavhitch.experiments.runner import Experiment, ExperimentConfig

__all__ = ["EXPERIMENT", "run", "vehicles_only"]

_PARAMETERS = {
    k: v for k, v in STAGE2_PARAMETERS.items() if k not in ("uav_speed", "flight_budget")
}
_PARAMETERS.update({"speed_factor": (int, float), "max_flight_m": (int, float)})


def vehicles_only(scenario: Any, *, seed: int) -> tuple[float, float]:
    """(makespan, mean delivery time per subtask) of N vehicles on shortest road paths."""
    points = list(scenario.depot_nodes) + list(scenario.package_nodes)
    times = scenario.network.road_times(points, points)
    k, m = len(scenario.depot_nodes), len(scenario.package_nodes)
    alloc = allocate(times, list(range(k)), list(range(k, k + m)), int(scenario.n_uavs), seed=seed)
    per = [
        float(times[d, g] + times[g, d2])
        for tour in alloc.tours
        for d, g, d2 in tour
        if g is not None
    ]
    return float(alloc.makespan), float(np.mean(per)) if per else 0.0


def run(setting: Mapping[str, Any], *, seed: int) -> dict[str, Any]:
    """One run: the multimodal plan and the vehicles-only baseline on one scenario."""
    network = build_network(setting, seed)
    v = vehicle_speed(network)
    uav_speed = float(setting["speed_factor"]) * v
    budget = float(setting["max_flight_m"]) / uav_speed
    scenario = build_scenario(
        setting, seed, network=network, uav_speed=uav_speed, flight_budget=budget
    )
    metrics = plan_metrics(scenario, setting)
    makespan, per = vehicles_only(scenario, seed=seed)
    uav_per = metrics["delivery_per_subtask_s"]
    metrics.update(
        uav_speed=uav_speed,
        vehicle_speed=v,
        vehicle_makespan_s=makespan,
        vehicle_delivery_per_subtask_s=per,
        speedup_makespan=makespan / metrics["makespan_s"] if metrics["makespan_s"] > 0 else None,
        speedup_per_subtask=per / uav_per if uav_per else None,
    )
    return metrics


def summarize(
    summaries: Sequence[SettingSummary], config: ExperimentConfig, out_dir: Path
) -> list[Path]:
    """Write ``fig8.png`` and ``fig8.md``/``.csv``."""
    items = sorted(summaries, key=lambda s: float(s.setting["max_flight_m"]))
    rows = [
        [
            float(s.setting["max_flight_m"]),
            s.ok_fraction(),
            s.mean("delivery_per_subtask_s"),
            s.mean("vehicle_delivery_per_subtask_s"),
            s.mean("speedup_per_subtask"),
            s.mean("makespan_s"),
            s.mean("vehicle_makespan_s"),
            s.mean("speedup_makespan"),
            f"{100 * failure_rate_with_failed_runs(s):.1f} %",
        ]
        for s in items
    ]
    header = [
        "max flight (m)",
        "runs ok",
        "multimodal per subtask (s)",
        "vehicles per subtask (s)",
        "speed-up per subtask",
        "multimodal makespan (s)",
        "vehicles makespan (s)",
        "speed-up makespan",
        "package failures",
    ]
    md = out_dir / "fig8.md"
    write_table(
        header,
        rows,
        markdown=md,
        title="Fig. 8: delivery time, multimodal vs vehicles only",
        notes=[
            "Multimodal times are over delivered packages only (see the failure column); "
            "vehicles deliver every package. Paper: multimodal at least twice as fast.",
            counts_note(config),
        ],
    )
    csv_path = out_dir / "fig8.csv"
    write_summary_csv(
        csv_path,
        items,
        [
            setting_column("max_flight_m", float),
            *RUN_COUNTS,
            "delivery_per_subtask_s",
            "vehicle_delivery_per_subtask_s",
            "speedup_per_subtask",
            "makespan_s",
            "vehicle_makespan_s",
            "speedup_makespan",
            PACKAGE_FAILURE_RATE,
            "uav_speed",
            "vehicle_speed",
        ],
    )
    fig = out_dir / "fig8.png"
    _plot(items, fig)
    return [md, csv_path, fig]


def _plot(items: Sequence[SettingSummary], path: Path) -> None:
    xs = [float(s.setting["max_flight_m"]) / 1000.0 for s in items]
    with saved_figure(path, figsize=(6.4, 4.4)) as (_, ax):
        ax.plot(xs, [s.mean("delivery_per_subtask_s") for s in items], "o-", label="UAV + hitching")
        ax.plot(
            xs,
            [s.mean("vehicle_delivery_per_subtask_s") for s in items],
            "s--",
            label="vehicles only",
        )
        ax.set_xlabel("maximum flight distance (km)")
        ax.set_ylabel("average delivery time per subtask (s)")
        ax.set_title("Fig. 8: delivery time vs maximum flight distance", fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend()


EXPERIMENT = Experiment(
    name="fig8",
    runner="uavhitch.experiments.fig8:run",
    parameters=_PARAMETERS,
    summarize=summarize,
    paired=("max_flight_m",),
    description="Fig. 8: delivery time against maximum flight distance, vs vehicles only",
)
