"""Shared by the Stage II experiments (Table 2, Figs. 6–8): one scenario, one plan.

Every run builds a fresh multimodal network (interchanges and interchange routes
drawn with the run's seed, :func:`uavhitch.scenario.build_network`), places depots
and packages on random road nodes (:func:`uavhitch.scenario.make_scenario`), runs
Algorithm 1 (:func:`uavhitch.solve`: Layer 1 allocation, then the Layer 2
planner), checks the plan with the independent verifier and returns the
metrics below. The run's seed drives every draw, so a run is reproducible alone.

Setting keys (all experiments of this family):

``city``, ``n_interchanges``, ``n_routes``, ``bus``, ``vehicle_share``
    The multimodal network (``n_routes`` generated road routes; ``bus`` adds the
    city's real bus line).
``K``, ``M``, ``N``
    Depots, packages, UAVs.
``uav_speed`` (m/s), ``flight_budget`` (s), ``budget_mode``
    The UAV (``per_leg``: the paper's T̄/2 for each of d→g and g→d').
``capacity``
    C̄, UAVs that may wait at one interchange at once.
``planner``
    ``"direct"``, ``"single_hop"``, ``"cabps"`` or ``"cbs"``.
``max_wait``
    0: the W_i of Stage I as priced; > 0: every W_i scaled by one factor so that the
    largest is ``max_wait`` seconds (Fig. 7's "maximum vehicle response time").
``verify``
    Run :func:`uavhitch.verify.verify_plan` on the plan (``plan_valid`` metric).

Metrics: ``packages``, ``delivered``, ``failed``, ``failure_rate`` (failed / M),
``makespan_s`` (latest end of any subtask: the paper's "max delivery time"),
``delivery_per_subtask_s`` (mean ``end − start`` of the delivering subtasks),
``compute_per_subtask_s`` (mean planner wall-clock time per subtask),
``planning_s``, ``rides``, ``rides_per_delivery``, ``allocation_makespan_s`` (Layer
1's estimate), ``max_wait_s`` (largest W_i used), ``plan_valid`` (1/0; −1 if not
verified).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uavhitch.errors import InvalidInputError
from uavhitch.experiments.results import SettingSummary, saved_figure, write_table
from uavhitch.scenario import UavParams, make_scenario
from uavhitch.scenario import build_network as build_city_network
from uavhitch.solver import solve
from uavhitch.types import Estimate
from uavhitch.verify import verify_plan

logger = logging.getLogger(__name__)

#: Parameters shared by every Stage II experiment (name -> accepted types).
STAGE2_PARAMETERS: dict[str, type | tuple[type, ...]] = {
    "city": str,
    "n_interchanges": int,
    "n_routes": int,
    "bus": bool,
    "vehicle_share": (int, float),
    "K": int,
    "M": int,
    "N": int,
    "uav_speed": (int, float),
    "flight_budget": (int, float),
    "budget_mode": str,
    "capacity": int,
    "planner": str,
    "max_wait": (int, float),
    "verify": bool,
}


def vehicle_speed(network: Any) -> float:
    """Mean road speed (m/s) of the network: total length / total travel time."""
    length = 0.0
    seconds = 0.0
    for _, _, data in network.road.edges(data=True):
        length += float(data["length"])
        seconds += float(data["travel_time"])
    if not seconds > 0:
        raise InvalidInputError("the road network has no travel times")
    return length / seconds


def build_network(setting: Mapping[str, Any], seed: int) -> Any:
    """The run's multimodal network, W_i rescaled when ``max_wait > 0``."""
    network = build_city_network(
        str(setting["city"]),
        n_interchanges=int(setting["n_interchanges"]),
        n_routes=int(setting["n_routes"]),
        seed=seed,
        bus=bool(setting["bus"]),
        vehicle_share=float(setting["vehicle_share"]),
    )
    max_wait = float(setting["max_wait"])
    if max_wait < 0:
        raise InvalidInputError(f"max_wait must be >= 0 s, got {max_wait}")
    if max_wait > 0 and network.wait.size:
        top = float(np.max(network.wait))
        if top > 0:
            network = dataclasses.replace(network, wait=network.wait * (max_wait / top))
    return network


def build_scenario(
    setting: Mapping[str, Any],
    seed: int,
    *,
    network: Any = None,
    uav_speed: float | None = None,
    flight_budget: float | None = None,
) -> Any:
    """The run's scenario (depots, packages, fleet) on ``network`` (built if None)."""
    if network is None:
        network = build_network(setting, seed)
    uav = UavParams(
        speed=float(setting["uav_speed"] if uav_speed is None else uav_speed),
        flight_budget=float(setting["flight_budget"] if flight_budget is None else flight_budget),
        budget_mode=str(setting["budget_mode"]),  # type: ignore[arg-type]
    )
    return make_scenario(
        network,
        n_depots=int(setting["K"]),
        n_packages=int(setting["M"]),
        n_uavs=int(setting["N"]),
        uav=uav,
        capacity=int(setting["capacity"]),
        seed=seed,
    )


#: Suffix of a planner name that gives Layer 1 the planner's own ride limit.
OWN_ALLOCATION = "+own"


def planner_and_estimate(name: str) -> tuple[str, Estimate]:
    """Split a setting's planner into the planner and Layer 1's passage-time estimate.

    ``"direct"`` plans with the paper's allocation on multimodal passage times;
    ``"direct+own"`` allocates on the planner's own network instead (flight-only times
    for ``direct``, one ride per leg for ``single_hop``; see
    :func:`uavhitch.solve`'s ``estimate``).
    """
    if name.endswith(OWN_ALLOCATION):
        return name[: -len(OWN_ALLOCATION)], "planner"
    return name, "multimodal"


def plan_metrics(scenario: Any, setting: Mapping[str, Any]) -> dict[str, Any]:
    """Plan ``scenario`` with the setting's planner (:func:`uavhitch.solve`); the metrics."""
    return plan_with_metrics(scenario, setting)[1]


def plan_with_metrics(scenario: Any, setting: Mapping[str, Any]) -> tuple[Any, dict[str, Any]]:
    """The plan of :func:`plan_metrics` and its metrics."""
    planner, estimate = planner_and_estimate(str(setting["planner"]))
    solution = solve(scenario, planner=planner, estimate=estimate)
    plan = solution.plan
    s = solution.to_dict()
    valid = -1
    if bool(setting["verify"]):
        violations = verify_plan(plan)
        valid = 0 if violations else 1
        if violations:
            logger.warning("plan breaks %d rule(s), first: %s", len(violations), violations[0])
    m, delivered, rides = s["packages"], s["delivered"], int(s["rides"])
    return plan, {
        "packages": m,
        "delivered": delivered,
        "failed": s["failed"],
        "failure_rate": s["failed"] / m if m else 0.0,
        "makespan_s": s["makespan_s"],
        "delivery_per_subtask_s": s["mean_subtask_time_s"] if delivered else None,
        "compute_per_subtask_s": s["compute_s_per_subtask_mean"],
        "planning_s": s["compute_s"]["planning"],
        "rides": rides,
        "rides_per_delivery": rides / delivered if delivered else 0.0,
        "allocation_makespan_s": _finite(s["allocation_makespan_estimate_s"]),
        "max_wait_s": float(np.max(scenario.network.wait)) if scenario.network.wait.size else 0.0,
        "plan_valid": valid,
    }


def run_planner(setting: Mapping[str, Any], *, seed: int) -> dict[str, Any]:
    """One run: a fresh scenario planned with the setting's planner (Table 2, Figs. 6, 7)."""
    return plan_metrics(build_scenario(setting, seed), setting)


def _finite(value: Any) -> float | None:
    if value is None:
        return None
    x = float(value)
    return x if math.isfinite(x) else None


def failure_rate_with_failed_runs(s: SettingSummary) -> float:
    """Package failure rate of a setting, counting a failed or timed-out run as 100 %.

    Mean over finished runs of the run's ``failure_rate``; a run that raised or passed
    its time limit delivered nothing, so it counts as 1. NaN if no run finished.
    """
    if s.n_done == 0:
        return math.nan
    ok = s.metrics.get("failure_rate")
    total = (ok.mean * ok.n if ok else 0.0) + s.n_failed + s.n_timeout
    return total / s.n_done


def setting_values(
    summaries: Sequence[SettingSummary],
    key: str,
    cast: Callable[[Any], Any],
    *,
    sort: bool = True,
) -> list[Any]:
    """The distinct values of setting ``key`` (through ``cast``): sorted, or first seen first."""
    values = [cast(s.setting[key]) for s in summaries]
    return sorted(set(values)) if sort else list(dict.fromkeys(values))


def by_setting(
    summaries: Sequence[SettingSummary], *keys: tuple[str, Callable[[Any], Any]]
) -> dict[tuple[Any, ...], SettingSummary]:
    """The summaries by the tuple of their ``(key, cast)`` setting values."""
    return {tuple(cast(s.setting[k]) for k, cast in keys): s for s in summaries}


def grid_rows(
    row_values: Sequence[Any],
    col_values: Sequence[Any],
    cell: Mapping[tuple[Any, ...], SettingSummary],
    text: Callable[[SettingSummary], Any],
) -> list[list[Any]]:
    """Table rows ``[r, text(cell[(r, c)]) for each c]``, ``None`` where a cell is absent."""
    return [
        [r] + [text(cell[(r, c)]) if (r, c) in cell else None for c in col_values]
        for r in row_values
    ]


Column = str | tuple[str, Callable[[SettingSummary], Any]]
"""A CSV column: a metric name (its mean), or ``(header, value of a summary)``."""

RUN_COUNTS: tuple[Column, ...] = (
    ("n_total", lambda s: s.n_total),
    ("n_ok", lambda s: s.n_ok),
    ("n_failed", lambda s: s.n_failed),
    ("n_timeout", lambda s: s.n_timeout),
)
"""The run counts of a setting, as CSV columns."""

PACKAGE_FAILURE_RATE: Column = ("package_failure_rate", failure_rate_with_failed_runs)
"""The column of :func:`failure_rate_with_failed_runs`."""

PLAN_VALID_MEAN: Column = ("plan_valid_mean", lambda s: s.mean("plan_valid"))
"""The column of the mean ``plan_valid`` metric."""


def setting_column(key: str, cast: Callable[[Any], Any] = lambda v: v) -> Column:
    """The CSV column of setting ``key`` (through ``cast``)."""
    return (key, lambda s: cast(s.setting[key]))


def write_summary_csv(
    path: Path, summaries: Sequence[SettingSummary], columns: Sequence[Column]
) -> None:
    """One CSV row per summary, one column per entry of ``columns``."""
    header = [c if isinstance(c, str) else c[0] for c in columns]
    rows = [[s.mean(c) if isinstance(c, str) else c[1](s) for c in columns] for s in summaries]
    write_table(header, rows, csv_path=path)


def plot_lines(
    summaries: Any,
    *,
    x_key: str,
    line_key: str | None,
    y: Any,
    path: Any,
    xlabel: str,
    ylabel: str,
    title: str,
    line_label: Any = str,
    percent: bool = False,
) -> None:
    """One line per value of ``line_key``: ``y(summary)`` against ``setting[x_key]``."""
    groups: dict[str, list[SettingSummary]] = {}
    for s in summaries:
        label = line_label(s.setting[line_key]) if line_key else ""
        groups.setdefault(label, []).append(s)
    with saved_figure(path, figsize=(6.4, 4.4)) as (_, ax):
        for label, items in groups.items():
            items = sorted(items, key=lambda s: s.setting[x_key])
            xs = [s.setting[x_key] for s in items]
            ys = [y(s) for s in items]
            if percent:
                ys = [100.0 * v for v in ys]
            ax.plot(xs, ys, "o-", label=label or None)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=10)
        ax.grid(True, alpha=0.3)
        if line_key:
            ax.legend(fontsize=8)


def counts_note(config: Any) -> str:
    """A sentence with the runs per setting, the time limit and the fixed values."""
    fixed = ", ".join(f"{k} = {v}" for k, v in config.fixed.items())
    return (
        f"{config.runs} runs per setting (each on a freshly generated scenario), time limit "
        f"{config.time_limit:g} s per run. Fixed: {fixed}."
    )
