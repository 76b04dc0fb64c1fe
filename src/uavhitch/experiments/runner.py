"""Experiment configs, grid expansion into (setting, seed) tasks, and resumable sweeps.

An experiment of the paper is a grid of independent runs. Its checked-in TOML config
(``uavhitch/experiments/configs/<name>.toml``) reads::

    [experiment]
    name = "table1"
    runs = 50              # runs per setting, each on a freshly generated scenario
    time_limit = 300.0     # seconds per run (the paper's limit)

    [fixed]                # values shared by every setting
    n_uavs = 10

    [grid]                 # the Cartesian product of these lists gives the settings
    M = [10, 20, 50]
    K = [2, 3]

    [quick]                # a reduced version that runs in about a minute
    runs = 2
    grid = { M = [10], K = [2, 3] }

A *setting* is the fixed values together with one grid point. A *task* is one run of
one setting: its seed is derived from (experiment, setting, run index) with SHA-256
(:func:`derive_seed`), so it is stable across machines, processes and Python versions
(unlike the built-in ``hash``). Tasks are ordered run-major (every setting's run 0,
then every setting's run 1, ...), so an interrupted sweep covers all settings evenly.

:func:`run_sweep` skips tasks whose rows are already in the results file, sends the
others to an executor (:mod:`uavhitch.experiments.executors`) and appends each row as
it finishes.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.resources
import importlib.util
import itertools
import json
import logging
import math
import os
import time
import tomllib
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from uavhitch._io import atomic_write
from uavhitch._version import __version__
from uavhitch.errors import InvalidInputError
from uavhitch.experiments.results import (
    RESULTS_FILENAME,
    ResultsFile,
    RunRecord,
    canonical_json,
    run_key,
)

if TYPE_CHECKING:
    from uavhitch.experiments.results import SettingSummary

__all__ = [
    "Experiment",
    "ExperimentConfig",
    "Progress",
    "SweepResult",
    "Task",
    "derive_seed",
    "execute_task",
    "expand_tasks",
    "load_config",
    "run_sweep",
]

logger = logging.getLogger(__name__)

_SCALARS = (str, int, float, bool)
_SEED_BITS = 31


def derive_seed(experiment: str, setting: Mapping[str, Any], run: int) -> int:
    """The seed of one run: SHA-256 of the canonical JSON of (experiment, setting, run).

    The first 4 bytes of the digest, masked to 31 bits (so that every consumer, from
    ``numpy.random.default_rng`` to solvers that take an ``int32``, accepts it).
    Independent of the order of the setting's keys.

    Examples
    --------
    >>> derive_seed("table1", {"M": 10, "K": 2}, 0) == derive_seed("table1", {"K": 2, "M": 10}, 0)
    True
    >>> derive_seed("table1", {"M": 10, "K": 2}, 0) == derive_seed("table1", {"M": 10, "K": 2}, 1)
    False
    """
    if isinstance(run, bool) or not isinstance(run, int) or run < 0:
        raise InvalidInputError(f"run index must be an integer >= 0, got {run!r}")
    payload = canonical_json(["uavhitch-seed-v1", experiment, dict(setting), run]).encode()
    digest = hashlib.sha256(payload).digest()
    return int.from_bytes(digest[:4], "big") & ((1 << _SEED_BITS) - 1)


# --------------------------------------------------------------------------- configs


def _check_value(name: str, value: Any, *, where: str) -> None:
    if isinstance(value, _SCALARS):
        if isinstance(value, float) and not math.isfinite(value):
            raise InvalidInputError(f"{where}: {name} must be finite, got {value!r}")
        return
    if isinstance(value, list) and all(isinstance(v, _SCALARS) for v in value):
        return
    raise InvalidInputError(
        f"{where}: {name} must be a string, number, boolean or a list of them, got {value!r}"
    )


@dataclass(frozen=True)
class ExperimentConfig:
    """The settings of one sweep: fixed values, a grid, runs per setting, time limit.

    Load one with :func:`load_config`. Parameter names and values are checked here;
    whether they are the ones an experiment expects is checked by
    :meth:`Experiment.check_config`.
    """

    name: str
    runs: int
    time_limit: float
    fixed: Mapping[str, Any] = field(default_factory=dict)
    grid: Mapping[str, tuple[Any, ...]] = field(default_factory=dict)
    description: str = ""
    quick: bool = False

    def __post_init__(self) -> None:
        where = f"config {self.name!r}"
        if not isinstance(self.name, str) or not self.name:
            raise InvalidInputError("config: experiment.name must be a non-empty string")
        if isinstance(self.runs, bool) or not isinstance(self.runs, int) or self.runs < 1:
            raise InvalidInputError(f"{where}: runs must be an integer >= 1, got {self.runs!r}")
        if (
            isinstance(self.time_limit, bool)
            or not isinstance(self.time_limit, int | float)
            or not math.isfinite(self.time_limit)
            or self.time_limit <= 0
        ):
            raise InvalidInputError(
                f"{where}: time_limit must be a positive number of seconds, got {self.time_limit!r}"
            )
        for name, value in self.fixed.items():
            _check_value(name, value, where=f"{where} [fixed]")
        for name, values in self.grid.items():
            if not isinstance(values, tuple | list) or not values:
                raise InvalidInputError(f"{where} [grid]: {name} must be a non-empty list")
            for v in values:
                _check_value(name, v, where=f"{where} [grid]")
            if len({canonical_json(v) for v in values}) != len(values):
                raise InvalidInputError(f"{where} [grid]: {name} lists a value twice")
        both = sorted(set(self.fixed) & set(self.grid))
        if both:
            raise InvalidInputError(f"{where}: {', '.join(both)} is both fixed and in the grid")
        object.__setattr__(self, "grid", {k: tuple(v) for k, v in self.grid.items()})
        object.__setattr__(self, "fixed", dict(self.fixed))

    def settings(self) -> list[dict[str, Any]]:
        """Every setting: the fixed values with one grid point, in grid order.

        The product runs over the grid keys in the order the config lists them, the
        last key varying fastest.
        """
        keys = list(self.grid)
        out = []
        for point in itertools.product(*(self.grid[k] for k in keys)):
            setting = dict(self.fixed)
            setting.update(zip(keys, point, strict=True))
            out.append(setting)
        return out

    def with_overrides(
        self, *, runs: int | None = None, time_limit: float | None = None
    ) -> ExperimentConfig:
        """A copy with the number of runs and/or the time limit replaced."""
        return replace(
            self,
            runs=self.runs if runs is None else runs,
            time_limit=self.time_limit if time_limit is None else time_limit,
        )

    def to_toml_dict(self) -> dict[str, Any]:
        """The effective config (after ``quick`` and overrides) as a TOML-ready dict."""
        return {
            "experiment": {
                "name": self.name,
                "description": self.description,
                "runs": self.runs,
                "time_limit": float(self.time_limit),
                "quick": self.quick,
            },
            "fixed": dict(self.fixed),
            "grid": {k: list(v) for k, v in self.grid.items()},
        }


_TOP_KEYS = {"experiment", "fixed", "grid", "quick"}
_EXPERIMENT_KEYS = {"name", "description", "runs", "time_limit"}
_QUICK_KEYS = {"runs", "time_limit", "fixed", "grid"}


def _config_text(source: str | os.PathLike[str]) -> tuple[str, str]:
    """The TOML text of a checked-in config name or a path, and where it came from."""
    path = Path(source)
    if path.suffix == ".toml" or os.sep in str(source) or "/" in str(source) or path.is_file():
        if not path.is_file():
            raise InvalidInputError(f"config file {path} does not exist")
        try:
            return path.read_text(encoding="utf-8"), str(path)
        except UnicodeDecodeError:
            raise InvalidInputError(f"config file {path} is not a UTF-8 text file") from None
    name = str(source)
    resource = importlib.resources.files("uavhitch.experiments").joinpath("configs", f"{name}.toml")
    if not resource.is_file():
        raise InvalidInputError(f"no checked-in config named {name!r}")
    return resource.read_text(encoding="utf-8"), f"uavhitch/experiments/configs/{name}.toml"


def load_config(source: str | os.PathLike[str], *, quick: bool = False) -> ExperimentConfig:
    """Load an experiment config: a checked-in name (``"table1"``) or a TOML path.

    Parameters
    ----------
    source
        The name of a config under ``uavhitch/experiments/configs`` or a file path.
    quick
        Apply the config's ``[quick]`` section: it replaces ``runs`` and
        ``time_limit`` and, key by key, values of ``[fixed]`` and lists of ``[grid]``.

    Raises
    ------
    InvalidInputError
        Unknown sections or keys, bad values, or ``quick`` without a ``[quick]``.
    """
    text, where = _config_text(source)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidInputError(f"{where}: not valid TOML: {exc}") from exc
    _refuse_unknown(doc, _TOP_KEYS, f"{where}: unknown section(s)")
    head = doc.get("experiment")
    if not isinstance(head, dict):
        raise InvalidInputError(f"{where}: missing [experiment] section")
    _refuse_unknown(head, _EXPERIMENT_KEYS, f"{where}: unknown [experiment] key(s)")
    for key in ("name", "runs", "time_limit"):
        if key not in head:
            raise InvalidInputError(f"{where}: [experiment] lacks {key!r}")
    fixed = dict(doc.get("fixed", {}))
    grid = dict(doc.get("grid", {}))
    runs, time_limit = head["runs"], head["time_limit"]
    if quick:
        q = doc.get("quick")
        if not isinstance(q, dict):
            raise InvalidInputError(f"{where}: has no [quick] section")
        _refuse_unknown(q, _QUICK_KEYS, f"{where}: unknown [quick] key(s)")
        for name, table, base in (
            ("fixed", q.get("fixed", {}), fixed),
            ("grid", q.get("grid", {}), grid),
        ):
            extra = sorted(set(table) - set(base))
            if extra:
                raise InvalidInputError(
                    f"{where}: [quick.{name}] sets {', '.join(extra)}, not in [{name}]"
                )
            base.update(table)
        runs = q.get("runs", runs)
        time_limit = q.get("time_limit", time_limit)
    return ExperimentConfig(
        name=head["name"],
        runs=runs,
        time_limit=time_limit,
        fixed=fixed,
        grid=grid,
        description=head.get("description", ""),
        quick=quick,
    )


def _refuse_unknown(given: Mapping[str, Any], known: set[str], message: str) -> None:
    """Raise :class:`InvalidInputError` ``"<message> <the unknown keys, sorted>"`` if any."""
    unknown = sorted(set(given) - known)
    if unknown:
        raise InvalidInputError(f"{message} {', '.join(unknown)}")


# --------------------------------------------------------------------------- experiments

RunFunction = Callable[..., Mapping[str, Any]]
SummarizeFunction = Callable[["Sequence[SettingSummary]", ExperimentConfig, Path], list[Path]]


@dataclass(frozen=True)
class Experiment:
    """What an experiment does with one setting, and how its results are reported.

    Parameters
    ----------
    name
        The experiment's name (``"table1"``); also the results folder's name.
    runner
        ``"package.module:function"``: ``function(setting, *, seed) -> metrics``, a
        mapping of metric name to a JSON value. It is imported by name in the worker
        process, so it must be importable there.
    parameters
        Every setting key the runner needs, with its type (or a tuple of types).
        :meth:`check_config` refuses configs that lack one or add another.
    summarize
        ``summarize(summaries, config, out_dir) -> written paths``: tables and figures.
    config
        The name of its checked-in config (defaults to ``name``).
    paired
        Setting keys left out of the seed: runs that differ only in these keys share
        their seed and so their generated scenario (e.g. ``("planner",)`` compares
        planners on the same scenarios). They remain part of the run's key.
    """

    name: str
    runner: str
    parameters: Mapping[str, type | tuple[type, ...]]
    summarize: SummarizeFunction | None = None
    config: str | None = None
    description: str = ""
    paired: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        unknown = sorted(set(self.paired) - set(self.parameters))
        if unknown:
            raise InvalidInputError(
                f"experiment {self.name!r}: paired keys {', '.join(unknown)} are not parameters"
            )
        if not isinstance(self.name, str) or not self.name or "/" in self.name:
            raise InvalidInputError(f"experiment name must be a plain word, got {self.name!r}")
        module, sep, func = self.runner.partition(":")
        if not sep or not module or not func:
            raise InvalidInputError(
                f"experiment {self.name!r}: runner must be 'module:function', got {self.runner!r}"
            )

    def check_config(self, config: ExperimentConfig) -> None:
        """Check that every setting of ``config`` has exactly this experiment's keys."""
        where = f"config {config.name!r} for experiment {self.name!r}"
        if config.name != self.name:
            raise InvalidInputError(f"{where}: the config is for experiment {config.name!r}")
        keys = set(config.fixed) | set(config.grid)
        missing = sorted(set(self.parameters) - keys)
        extra = sorted(keys - set(self.parameters))
        problems = []
        if missing:
            problems.append(f"missing parameter(s) {', '.join(missing)}")
        if extra:
            problems.append(f"unknown parameter(s) {', '.join(extra)}")
        if not problems:
            values = [(k, v) for k, v in config.fixed.items()]
            values += [(k, v) for k, vs in config.grid.items() for v in vs]
            for name, value in values:
                kinds = self.parameters[name]
                kinds_t = kinds if isinstance(kinds, tuple) else (kinds,)
                if not isinstance(value, kinds_t) or (
                    isinstance(value, bool) and bool not in kinds_t
                ):
                    names = "/".join(k.__name__ for k in kinds_t)
                    problems.append(f"{name} must be {names}, got {value!r}")
        if problems:
            raise InvalidInputError(f"{where}: " + "; ".join(problems))

    def seed(self, setting: Mapping[str, Any], run: int) -> int:
        """The seed of one run (:func:`derive_seed`, without the ``paired`` keys)."""
        seeded = {k: v for k, v in setting.items() if k not in self.paired}
        return derive_seed(self.name, seeded, run)

    def load_config(self, *, quick: bool = False) -> ExperimentConfig:
        """Load and check this experiment's checked-in config."""
        config = load_config(self.config or self.name, quick=quick)
        self.check_config(config)
        return config


# --------------------------------------------------------------------------- tasks


@dataclass(frozen=True)
class Task:
    """One run: a setting, its run index and seed, and the runner to call.

    Plain data (picklable), so that it can go to a local worker process or a Dask
    worker.
    """

    experiment: str
    runner: str
    setting: Mapping[str, Any]
    run: int
    seed: int
    time_limit: float

    @property
    def key(self) -> str:
        """The run's key (experiment + setting + run index)."""
        return run_key(self.experiment, self.setting, self.run)


def expand_tasks(experiment: Experiment, config: ExperimentConfig) -> list[Task]:
    """Every task of the sweep, run-major: all settings' run 0, then run 1, ...

    Seeds come from :meth:`Experiment.seed` (stable, see :func:`derive_seed`).
    """
    settings = config.settings()
    return [
        Task(
            experiment=experiment.name,
            runner=experiment.runner,
            setting=setting,
            run=run,
            seed=experiment.seed(setting, run),
            time_limit=float(config.time_limit),
        )
        for run in range(config.runs)
        for setting in settings
    ]


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _resolve(ref: str) -> RunFunction:
    module, _, func = ref.partition(":")
    fn = getattr(importlib.import_module(module), func)
    if not callable(fn):
        raise InvalidInputError(f"runner {ref!r} is not callable")
    return fn


def failure_row(task: Task, status: str, error: str, seconds: float) -> dict[str, Any]:
    """The row of a task that failed or timed out outside the runner."""
    return RunRecord(
        experiment=task.experiment,
        setting=task.setting,
        run=task.run,
        seed=task.seed,
        status=status,  # type: ignore[arg-type]
        error=error,
        compute_seconds=float(seconds),
        time_limit=task.time_limit,
        uavhitch_version=__version__,
        finished_at=_now(),
    ).to_dict()


def execute_task(task: Task) -> dict[str, Any]:
    """Run one task in this process and return its results row (never raises).

    The runner's exceptions become a ``"failed"`` row naming the exception; metrics
    must be a mapping of names to JSON values without NaN or infinity. The time limit
    is *not* enforced here: executors run this in a process they can terminate.
    """
    start = time.perf_counter()
    try:
        fn = _resolve(task.runner)
        metrics = fn(dict(task.setting), seed=task.seed)
        if not isinstance(metrics, Mapping) or not all(isinstance(k, str) for k in metrics):
            raise InvalidInputError(
                f"runner {task.runner!r} must return a mapping of metric names, "
                f"got {type(metrics).__name__}"
            )
        metrics = dict(metrics)
        try:
            json.dumps(metrics, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(
                f"runner {task.runner!r} returned metrics that are not finite JSON: {exc}"
            ) from exc
    except Exception as exc:
        seconds = time.perf_counter() - start
        logger.debug("run %s failed:\n%s", task.key, traceback.format_exc())
        message = f"{type(exc).__name__}: {exc}"
        return failure_row(task, "failed", message[:2000], seconds)
    seconds = time.perf_counter() - start
    return RunRecord(
        experiment=task.experiment,
        setting=task.setting,
        run=task.run,
        seed=task.seed,
        status="ok",
        metrics=metrics,
        compute_seconds=seconds,
        time_limit=task.time_limit,
        uavhitch_version=__version__,
        finished_at=_now(),
    ).to_dict()


# --------------------------------------------------------------------------- sweeps


class Executor(Protocol):
    """Runs tasks and hands back each row (in the calling thread) as it finishes."""

    def run(self, tasks: Sequence[Task], on_result: Callable[[dict[str, Any]], None]) -> None:
        """Run every task; call ``on_result(row)`` once per task."""
        ...


@dataclass(frozen=True)
class Progress:
    """How far a sweep is, passed to the progress callback after every row."""

    done: int
    """Finished runs, including those skipped because they were already in the file."""
    total: int
    ok: int
    failed: int
    timeout: int
    skipped: int
    elapsed: float
    """Seconds since the sweep started."""
    eta: float | None
    """Estimated seconds left (from this session's pace); None before the first row."""


@dataclass(frozen=True)
class SweepResult:
    """What a sweep did: the records of its tasks (in task order) and counts."""

    experiment: str
    config: ExperimentConfig
    records: tuple[RunRecord, ...]
    path: Path
    n_skipped: int
    n_run: int
    elapsed: float

    def count(self, status: str) -> int:
        """Records with this status."""
        return sum(1 for r in self.records if r.status == status)


def results_path(out_dir: str | os.PathLike[str], experiment: str) -> Path:
    """Where an experiment's results file lives under ``out_dir``."""
    return Path(out_dir) / experiment / RESULTS_FILENAME


def run_sweep(
    experiment: Experiment,
    config: ExperimentConfig,
    *,
    out_dir: str | os.PathLike[str],
    executor: Executor | None = None,
    progress: Callable[[Progress], None] | None = None,
    max_tasks: int | None = None,
) -> SweepResult:
    """Run every task of ``config`` that is not in the results file yet.

    Parameters
    ----------
    experiment, config
        What to run; ``config`` is checked against the experiment first.
    out_dir
        The output folder; results go to ``out_dir/<experiment>/results.jsonl``.
    executor
        Defaults to :class:`~uavhitch.experiments.executors.LocalExecutor` with
        ``os.cpu_count()`` workers.
    progress
        Called after every finished row (and once at the start).
    max_tasks
        Run at most this many of the pending tasks (then stop, as an interrupted
        sweep would).

    Returns
    -------
    SweepResult
        The records of the sweep's tasks that are finished, in task order.
    """
    experiment.check_config(config)
    if executor is None:
        from uavhitch.experiments.executors import LocalExecutor

        executor = LocalExecutor()
    tasks = expand_tasks(experiment, config)
    path = results_path(out_dir, experiment.name)
    start = time.monotonic()
    with ResultsFile(path) as results:
        done_keys = {t.key for t in tasks if t.key in results}
        pending = [t for t in tasks if t.key not in done_keys]
        if max_tasks is not None:
            pending = pending[: max(0, max_tasks)]
        latest = results.latest()
        counts = {"ok": 0, "failed": 0, "timeout": 0}
        for key in done_keys:
            counts[latest[key].status] += 1
        logger.info(
            "%s: %d tasks, %d already in %s, %d to run",
            experiment.name,
            len(tasks),
            len(done_keys),
            path,
            len(pending),
        )
        n_new = 0
        wanted = {t.key for t in pending}

        def report() -> None:
            if progress is None:
                return
            elapsed = time.monotonic() - start
            remaining = len(tasks) - len(done_keys) - n_new
            eta = elapsed / n_new * remaining if n_new else None
            progress(
                Progress(
                    done=len(done_keys) + n_new,
                    total=len(tasks),
                    ok=counts["ok"],
                    failed=counts["failed"],
                    timeout=counts["timeout"],
                    skipped=len(done_keys),
                    elapsed=elapsed,
                    eta=eta,
                )
            )

        def on_result(row: dict[str, Any]) -> None:
            nonlocal n_new
            record = RunRecord.from_dict(row)
            if record.key not in wanted or record.key in results:
                logger.warning("ignoring an unexpected or repeated row for %s", record.key)
                return
            results.append(record)
            counts[record.status] += 1
            n_new += 1
            report()

        report()
        if pending:
            executor.run(pending, on_result)
        latest = results.latest()
    records = tuple(latest[t.key] for t in tasks if t.key in latest)
    return SweepResult(
        experiment=experiment.name,
        config=config,
        records=records,
        path=path,
        n_skipped=len(done_keys),
        n_run=n_new,
        elapsed=time.monotonic() - start,
    )


def summarize_sweep(
    experiment: Experiment, sweep: SweepResult, *, out_dir: str | os.PathLike[str]
) -> list[Path]:
    """Write the experiment's tables and figures for a sweep; return the paths written.

    Also writes the effective config as ``config.toml`` beside the results.
    """
    import tomli_w

    from uavhitch.experiments.results import summarize

    folder = Path(out_dir) / experiment.name
    folder.mkdir(parents=True, exist_ok=True)
    config_path = folder / ("config-quick.toml" if sweep.config.quick else "config.toml")
    atomic_write(config_path, tomli_w.dumps(sweep.config.to_toml_dict()))
    summaries = summarize(sweep.records, sweep.config.settings(), runs=sweep.config.runs)
    written = [config_path]
    if experiment.summarize is not None:
        written += experiment.summarize(summaries, sweep.config, folder)
    return written
