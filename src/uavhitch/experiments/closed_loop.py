"""Closed loop (issue 13): realised makespan and delivery time per execution policy.

Not an experiment of the paper, which plans with expected waits and stops there. Each
run builds a scenario as the Stage II experiments do (:mod:`._stage2`), plans it with
CABPS on the Stage I waits W_i of its ``vehicle_share`` and ``capacity``, then executes
the plan ``sim_runs`` times against random vehicles (:func:`uavhitch.execute.execute_plan`,
the Stage I process of eq 1) under each policy of :data:`POLICIES`: ``open_loop`` (the
plan's commands, FCFS queues), ``ordered`` (the planned order at every interchange kept)
and ``replan`` (CABPS re-planning and Layer 1 in the loop). Execution ``r`` of a run
draws the same vehicles under every policy (paired), and every executed run goes
through the verifier.

``vehicle_share`` is the share of the road traffic willing to carry a UAV: it scales
the per-slot vehicle probability alpha of every interchange
(:func:`uavhitch.pricing.alpha_from_flow`'s ``share``), so a smaller share means longer
and more variable waits. Runs that differ only in ``vehicle_share`` or ``capacity``
share their seed, hence their network geometry, depots and packages.

Extra setting key: ``sim_runs`` (executions per policy per run). Metrics, besides
those of :func:`._stage2.plan_metrics`:

``planned_delivery_s``, ``planned_arrival_s``
    The plan's mean delivery time (first arrival at the package − subtask start) and
    mean arrival time at the packages (seconds from the plan's start).
``<policy>_makespan_s``, ``<policy>_overrun``
    Mean realised makespan over the executions, and its relative overrun
    ``realised / planned − 1``.
``<policy>_delivery_s``, ``<policy>_arrival_s``
    Mean realised delivery time and arrival time (as above).
``<policy>_queue_s``, ``<policy>_wait_s``
    Mean total time spent queueing (holds) and waiting for vehicles.
``<policy>_invalid``
    Executed runs the verifier rejected (should be 0; capacity and flight budget
    included).
``<policy>_exec_s``
    Wall clock per execution.
``<p>_minus_open_loop_overrun``, ``<p>_minus_open_loop_arrival_s``
    Paired differences against ``open_loop`` (mean over the executions of the
    run-by-run difference), for ``ordered`` and ``replan``.

The table gives means over runs with normal 95 % confidence intervals over the runs
(the runs, each a fresh scenario, are the independent units; the executions inside a
run are averaged first).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uavhitch.errors import InvalidInputError
from uavhitch.experiments._stage2 import (
    RUN_COUNTS,
    STAGE2_PARAMETERS,
    Column,
    build_scenario,
    counts_note,
    plan_with_metrics,
    setting_values,
    write_summary_csv,
)
from uavhitch.experiments.results import SettingSummary, saved_figure, write_table
from uavhitch.experiments.runner import Experiment, ExperimentConfig

__all__ = ["EXPERIMENT", "POLICIES", "run"]

logger = logging.getLogger(__name__)

#: The policies every run executes, in this order (``open_loop`` is the baseline).
POLICIES: tuple[str, ...] = ("open_loop", "ordered", "replan")

_PARAMETERS: dict[str, type | tuple[type, ...]] = {**STAGE2_PARAMETERS, "sim_runs": int}

_Z95 = 1.959963984540054


def _delivery_times(plan: Any) -> tuple[float, float]:
    """(mean first-arrival − start, mean first-arrival time) over delivering subtasks."""
    from uavhitch.plan import FlyLeg

    own, clock = [], []
    for _, s in plan.subtasks():
        if s.package is None:
            continue
        reach = next(
            (leg.arrive for leg in s.legs if isinstance(leg, FlyLeg) and leg.to == s.package),
            None,
        )
        if reach is None:
            continue
        own.append(reach - s.start)
        clock.append(reach)
    if not own:
        return math.nan, math.nan
    return float(np.mean(own)), float(np.mean(clock))


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def run(setting: Mapping[str, Any], *, seed: int) -> dict[str, Any]:
    """One run: plan a fresh scenario, execute it ``sim_runs`` times per policy."""
    from uavhitch.execute import StageIWaits, execute_plan, execution_context
    from uavhitch.simulate import alpha_by_interchange
    from uavhitch.verify import verify_plan

    sim_runs = int(setting["sim_runs"])
    if sim_runs < 1:
        raise InvalidInputError(f"sim_runs must be >= 1, got {sim_runs}")
    if str(setting["planner"]) != "cabps":
        raise InvalidInputError("the closed-loop experiment re-plans with CABPS: planner = 'cabps'")
    scenario = build_scenario(setting, seed)
    plan, metrics = plan_with_metrics(scenario, setting)
    planned = plan.makespan
    planned_delivery, planned_arrival = _delivery_times(plan)
    metrics.update(
        planned_makespan_s=planned,
        planned_delivery_s=_finite(planned_delivery),
        planned_arrival_s=_finite(planned_arrival),
        sim_runs=sim_runs,
    )
    waits = StageIWaits(alpha_by_interchange(scenario), scenario.pricing)
    waits.check([k for k, n in plan.nodes.items() if n.kind == "interchange"])
    context = execution_context(plan)
    per: dict[str, dict[str, list[float]]] = {}
    for policy in POLICIES:
        rows: dict[str, list[float]] = {
            k: [] for k in ("makespan", "delivery", "arrival", "queue", "wait")
        }
        invalid = 0
        start = time.perf_counter()
        for r in range(sim_runs):
            ex = execute_plan(plan, policy=policy, waits=waits, seed=seed, run=r, context=context)
            if bool(setting["verify"]):
                violations = verify_plan(ex)
                if violations:
                    invalid += 1
                    logger.warning("run %d (%s) is invalid: %s", r, policy, violations[0])
            delivery, arrival = _delivery_times(ex)
            rows["makespan"].append(ex.makespan)
            rows["delivery"].append(delivery)
            rows["arrival"].append(arrival)
            rows["queue"].append(float(ex.metrics["total_hold_time"]))
            rows["wait"].append(float(ex.metrics["total_wait_time"]))
        seconds = (time.perf_counter() - start) / sim_runs
        per[policy] = rows
        mk = float(np.mean(rows["makespan"]))
        metrics.update(
            {
                f"{policy}_makespan_s": mk,
                f"{policy}_overrun": mk / planned - 1.0 if planned > 0 else None,
                f"{policy}_delivery_s": _finite(float(np.nanmean(rows["delivery"]))),
                f"{policy}_arrival_s": _finite(float(np.nanmean(rows["arrival"]))),
                f"{policy}_queue_s": float(np.mean(rows["queue"])),
                f"{policy}_wait_s": float(np.mean(rows["wait"])),
                f"{policy}_invalid": invalid if bool(setting["verify"]) else -1,
                f"{policy}_exec_s": seconds,
            }
        )
    base = per["open_loop"]
    for policy in POLICIES[1:]:
        d_mk = np.asarray(per[policy]["makespan"]) - np.asarray(base["makespan"])
        d_arr = np.asarray(per[policy]["arrival"]) - np.asarray(base["arrival"])
        metrics[f"{policy}_minus_open_loop_overrun"] = (
            float(np.mean(d_mk)) / planned if planned > 0 else None
        )
        metrics[f"{policy}_minus_open_loop_arrival_s"] = _finite(float(np.nanmean(d_arr)))
    return metrics


# --------------------------------------------------------------------------- summary


def _ci(s: SettingSummary, metric: str) -> tuple[float, float]:
    """Mean of ``metric`` over the ok runs and the half-width of its 95 % interval."""
    m = s.metrics.get(metric)
    if m is None:
        return math.nan, math.nan
    half = _Z95 * m.std / math.sqrt(m.n) if m.n > 1 else math.nan
    return m.mean, half


def _half(metric: str) -> Callable[[SettingSummary], float]:
    """The CSV column function: half-width of the 95 % interval of ``metric``."""

    def column(s: SettingSummary) -> float:
        return _ci(s, metric)[1]

    return column


def _pct(s: SettingSummary, metric: str) -> str | None:
    mean, half = _ci(s, metric)
    if not math.isfinite(mean):
        return None
    if not math.isfinite(half):
        return f"{100 * mean:+.1f} %"
    return f"{100 * mean:+.1f} ± {100 * half:.1f} %"


def _sec(s: SettingSummary, metric: str) -> str | None:
    mean, half = _ci(s, metric)
    if not math.isfinite(mean):
        return None
    if not math.isfinite(half):
        return f"{mean:,.0f}"
    return f"{mean:,.0f} ± {half:,.0f}"


def _invalid(s: SettingSummary) -> int:
    total = 0
    for p in POLICIES:
        m = s.metrics.get(f"{p}_invalid")
        if m is not None:
            total += round(m.mean * m.n)
    return total


def summarize(
    summaries: Sequence[SettingSummary], config: ExperimentConfig, out_dir: Path
) -> list[Path]:
    """Write ``closed_loop.png`` and ``closed_loop.md``/``.csv``."""
    items = sorted(
        summaries, key=lambda s: (int(s.setting["capacity"]), float(s.setting["vehicle_share"]))
    )
    header = [
        "capacity",
        "vehicle share",
        "runs ok",
        "max W_i (s)",
        "planned makespan (s)",
        *(f"{p} overrun" for p in POLICIES),
        "replan − open_loop overrun",
        "planned arrival (s)",
        *(f"{p} arrival (s)" for p in POLICIES),
        "replan − open_loop arrival (s)",
        "invalid executed runs",
    ]
    rows = [
        [
            int(s.setting["capacity"]),
            float(s.setting["vehicle_share"]),
            s.ok_fraction(),
            s.mean("max_wait_s"),
            s.mean("planned_makespan_s"),
            *(_pct(s, f"{p}_overrun") for p in POLICIES),
            _pct(s, "replan_minus_open_loop_overrun"),
            s.mean("planned_arrival_s"),
            *(_sec(s, f"{p}_arrival_s") for p in POLICIES),
            _sec(s, "replan_minus_open_loop_arrival_s"),
            _invalid(s),
        ]
        for s in items
    ]
    sim_runs = config.fixed.get("sim_runs", "?")
    md = out_dir / "closed_loop.md"
    write_table(
        header,
        rows,
        markdown=md,
        title="Closed loop: realised makespan overrun and arrival time per policy",
        notes=[
            f"Each run plans a fresh scenario and executes it {sim_runs} times per policy "
            "against random vehicles (Stage I), the same vehicles for every policy. "
            "Overrun = realised / planned makespan − 1; arrival = mean time from the plan's "
            "start to the UAV's arrival at its package. Mean ± half-width of the normal 95 % "
            "interval over runs; differences are paired run by run.",
            counts_note(config),
        ],
    )
    csv_path = out_dir / "closed_loop.csv"
    columns: list[Column] = [
        ("capacity", lambda s: int(s.setting["capacity"])),
        ("vehicle_share", lambda s: float(s.setting["vehicle_share"])),
        *RUN_COUNTS,
        "max_wait_s",
        "planned_makespan_s",
        "planned_delivery_s",
        "planned_arrival_s",
        "failure_rate",
    ]
    for p in POLICIES:
        columns += [
            f"{p}_makespan_s",
            f"{p}_overrun",
            (f"{p}_overrun_ci95", _half(f"{p}_overrun")),
            f"{p}_delivery_s",
            f"{p}_arrival_s",
            (f"{p}_arrival_ci95", _half(f"{p}_arrival_s")),
            f"{p}_queue_s",
            f"{p}_exec_s",
        ]
    for p in POLICIES[1:]:
        for m in (f"{p}_minus_open_loop_overrun", f"{p}_minus_open_loop_arrival_s"):
            columns += [m, (f"{m}_ci95", _half(m))]
    columns.append(("invalid_executed_runs", _invalid))
    write_summary_csv(csv_path, items, columns)
    fig = out_dir / "closed_loop.png"
    _plot(items, fig)
    return [md, csv_path, fig]


def _plot(items: Sequence[SettingSummary], path: Path) -> None:
    """Top row: overrun per policy; bottom row: arrival time, paired against open_loop."""
    caps = setting_values(items, "capacity", int)
    with saved_figure(path, 2, len(caps), figsize=(4.0 * len(caps), 6.6), squeeze=False) as (
        fig,
        axes,
    ):
        for col, cap in enumerate(caps):
            group = sorted(
                (s for s in items if int(s.setting["capacity"]) == cap),
                key=lambda s: float(s.setting["vehicle_share"]),
            )
            xs = [float(s.setting["vehicle_share"]) for s in group]
            top, bottom = axes[0][col], axes[1][col]
            for p, marker in zip(POLICIES, "osd", strict=True):
                _errorbar(top, xs, [_ci(s, f"{p}_overrun") for s in group], 100.0, marker, p)
            bottom.axhline(0.0, color="C0", lw=1.0, label="open_loop")
            for p, marker, colour in zip(POLICIES[1:], "sd", ("C1", "C2"), strict=True):
                cis = [_ci(s, f"{p}_minus_open_loop_arrival_s") for s in group]
                _errorbar(bottom, xs, cis, 1.0, marker, f"{p} − open_loop", colour)
            top.set_ylabel("makespan overrun (%)")
            bottom.set_ylabel("mean arrival at package − open_loop's (s)")
            for ax in (top, bottom):
                ax.set_xscale("log")
                ax.set_xticks(xs, [f"{x:g}" for x in xs])
                ax.minorticks_off()
                ax.set_xlabel("vehicle share (scales every alpha)")
                ax.set_title(f"capacity {cap}", fontsize=10)
                ax.grid(True, alpha=0.3)
                if col == 0:
                    ax.legend(fontsize=8)
        fig.suptitle(
            "Closed loop: executed plans per policy (mean and 95 % interval over runs; "
            "bottom: paired)",
            fontsize=10,
        )


def _errorbar(
    ax: Any,
    xs: Sequence[float],
    cis: Sequence[tuple[float, float]],
    scale: float,
    marker: str,
    label: str,
    colour: str | None = None,
) -> None:
    ax.errorbar(
        xs,
        [scale * m for m, _ in cis],
        yerr=[scale * h if math.isfinite(h) else 0.0 for _, h in cis],
        marker=marker,
        capsize=3,
        label=label,
        color=colour,
    )


EXPERIMENT = Experiment(
    name="closed_loop",
    runner="uavhitch.experiments.closed_loop:run",
    parameters=_PARAMETERS,
    summarize=summarize,
    paired=("vehicle_share", "capacity"),
    description="Closed loop: overrun and delivery per policy against vehicle share and capacity",
)
