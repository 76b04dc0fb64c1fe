"""The paper's experiments as resumable sweeps of independent (setting, seed) runs.

Each experiment (``pricing``, ``table1``, ``table2``, ``fig6``, ``fig7``, ``fig8``
and ``closed_loop``, which is not the paper's: executed plans per policy, issue 13)
is one module of this package with a checked-in TOML config under ``configs/`` (the
paper's settings, plus a ``[quick]`` section that runs in about a minute). A sweep
expands the config's grid into tasks, runs them on a local process pool or a Dask
cluster (:mod:`~uavhitch.experiments.executors`), appends one row per run to
``<out>/<experiment>/results.jsonl`` (:mod:`~uavhitch.experiments.results`), resumes
where a killed sweep stopped, and writes the experiment's table (Markdown and CSV)
and figure (PNG).

Examples
--------
>>> from uavhitch.experiments import EXPERIMENT_NAMES, get_experiment
>>> EXPERIMENT_NAMES
('pricing', 'table1', 'table2', 'fig6', 'fig7', 'fig8', 'closed_loop')
>>> get_experiment("table1").name
'table1'
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from pathlib import Path

from uavhitch.errors import InvalidInputError
from uavhitch.experiments.runner import (
    Executor,
    Experiment,
    ExperimentConfig,
    Progress,
    SweepResult,
    Task,
    derive_seed,
    expand_tasks,
    load_config,
    run_sweep,
    summarize_sweep,
)

__all__ = [
    "EXPERIMENT_NAMES",
    "Experiment",
    "ExperimentConfig",
    "Progress",
    "SweepResult",
    "Task",
    "derive_seed",
    "expand_tasks",
    "get_experiment",
    "load_config",
    "run_experiment",
    "run_sweep",
    "summarize_sweep",
]

EXPERIMENT_NAMES: tuple[str, ...] = (
    "pricing",
    "table1",
    "table2",
    "fig6",
    "fig7",
    "fig8",
    "closed_loop",
)


def get_experiment(name: str) -> Experiment:
    """The experiment called ``name``.

    Raises
    ------
    InvalidInputError
        ``name`` is not one of :data:`EXPERIMENT_NAMES`.
    """
    if name not in EXPERIMENT_NAMES:
        raise InvalidInputError(
            f"unknown experiment {name!r}; choose from {', '.join(EXPERIMENT_NAMES)} or all"
        )
    module = importlib.import_module(f"{__name__}.{name}")
    experiment: Experiment = module.EXPERIMENT
    return experiment


def run_experiment(
    name: str | Experiment,
    *,
    out_dir: str | os.PathLike[str],
    quick: bool = False,
    runs: int | None = None,
    time_limit: float | None = None,
    config: ExperimentConfig | None = None,
    executor: Executor | None = None,
    progress: Callable[[Progress], None] | None = None,
) -> tuple[SweepResult, list[Path]]:
    """Run (or resume) one experiment's sweep, then write its tables and figures.

    Parameters
    ----------
    name
        An experiment name or an :class:`Experiment`.
    out_dir
        Output folder; the experiment writes under ``out_dir/<name>/``.
    quick
        Use the config's ``[quick]`` section.
    runs, time_limit
        Override the config's runs per setting and per-run time limit (s).
    config
        Use this config instead of the checked-in one.
    executor
        Local process pool (default) or a Dask executor.
    progress
        Called after every finished run.

    Returns
    -------
    (SweepResult, list of Path)
        The sweep and the files written (config copy, tables, figure).
    """
    experiment = get_experiment(name) if isinstance(name, str) else name
    if config is None:
        config = experiment.load_config(quick=quick)
    config = config.with_overrides(runs=runs, time_limit=time_limit)
    sweep = run_sweep(experiment, config, out_dir=out_dir, executor=executor, progress=progress)
    return sweep, summarize_sweep(experiment, sweep, out_dir=out_dir)
