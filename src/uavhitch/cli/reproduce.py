"""``uavhitch reproduce``: run (or resume) the paper's experiments.

Runs one experiment, or ``all``, on the local process pool or on a Dask cluster,
appending one row per run to ``<out>/<experiment>/results.jsonl`` and writing the
experiment's table and figure. Restarted with the same ``--out``, it skips the runs
already finished. A progress bar with the runs done, the failures and an ETA is drawn
on standard error.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any, TextIO

from uavhitch._io import check_output_dir
from uavhitch.errors import InvalidInputError

DEFAULT_OUT = "reproduction"


def register(subparsers: Any) -> None:
    """Add the ``reproduce`` subcommand."""
    parser = subparsers.add_parser(
        "reproduce",
        help="run the paper's experiments (tables 1-2, figs 6-8, pricing) and closed_loop",
        description=(
            "Run or resume one of the paper's experiments, or all of them. Each run is "
            "an independent (setting, seed) task; results append to "
            "OUT/<experiment>/results.jsonl and a restarted sweep skips finished runs."
        ),
    )
    parser.add_argument(
        "experiment",
        metavar="EXPERIMENT",
        help="pricing, table1, table2, fig6, fig7, fig8, closed_loop or all",
    )
    parser.add_argument("--quick", action="store_true", help="the reduced version (about a minute)")
    parser.add_argument("--runs", type=int, default=None, help="runs per setting (paper: 50)")
    parser.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: all CPUs)"
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on a Dask cluster, e.g. tcp://HOST:8786 (needs uavhitch[dask])",
    )
    parser.add_argument(
        "--out", default=DEFAULT_OUT, help=f"output folder (default: {DEFAULT_OUT})"
    )
    parser.add_argument(
        "--time-limit",
        type=float,
        default=None,
        metavar="SECONDS",
        help=(
            "per-run time limit; a run past it is killed and counted as a timeout "
            "(default: the config's, 300 s for the paper's settings)"
        ),
    )
    parser.add_argument(
        "--config",
        default=None,
        metavar="TOML",
        help="use this config file instead of the checked-in one (one experiment only)",
    )
    parser.add_argument("--no-progress", action="store_true", help="do not draw the progress bar")
    parser.set_defaults(func=run)


def _format_seconds(seconds: float | None) -> str:
    if seconds is None or not math.isfinite(seconds):
        return "--:--:--"
    s = round(seconds)
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class _ProgressBar:
    """Draws sweep progress on a stream: redrawn in place on a terminal, else lines."""

    def __init__(self, label: str, stream: TextIO, *, width: int = 28) -> None:
        self.label = label
        self.stream = stream
        self.width = width
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self._last = 0.0
        self._drawn = False

    def __call__(self, p: Any) -> None:
        now = time.monotonic()
        final = p.done >= p.total
        interval = 0.2 if self.tty else 10.0
        if not final and self._drawn and now - self._last < interval:
            return
        self._last = now
        filled = int(self.width * p.done / p.total) if p.total else self.width
        bar = "#" * filled + "-" * (self.width - filled)
        line = (
            f"{self.label} [{bar}] {p.done}/{p.total}  ok {p.ok} failed {p.failed} "
            f"timeout {p.timeout}  elapsed {_format_seconds(p.elapsed)} "
            f"eta {_format_seconds(0.0 if final else p.eta)}"
        )
        if self.tty:
            self.stream.write("\r" + line + ("\n" if final else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
        self._drawn = True


def _check_args(args: argparse.Namespace) -> None:
    if args.runs is not None and args.runs < 1:
        raise InvalidInputError(f"--runs must be >= 1, got {args.runs}")
    if args.workers is not None and args.workers < 1:
        raise InvalidInputError(f"--workers must be >= 1, got {args.workers}")
    if args.time_limit is not None and not (math.isfinite(args.time_limit) and args.time_limit > 0):
        raise InvalidInputError(f"--time-limit must be a positive number, got {args.time_limit}")
    if args.scheduler is not None and args.workers is not None:
        raise InvalidInputError("--workers is for the local pool; a Dask cluster has its own")
    if args.config is not None and args.experiment == "all":
        raise InvalidInputError("--config needs one experiment, not all")


def run(args: argparse.Namespace) -> int:
    """Run the ``reproduce`` subcommand; return the exit code."""
    from uavhitch.experiments import (
        EXPERIMENT_NAMES,
        get_experiment,
        load_config,
        run_experiment,
    )
    from uavhitch.experiments.executors import DaskExecutor, LocalExecutor

    _check_args(args)
    check_output_dir(args.out, option="--out", inputs=[args.config])
    names = EXPERIMENT_NAMES if args.experiment == "all" else (args.experiment,)
    experiments = [get_experiment(n) for n in names]  # unknown name -> InvalidInputError
    config = None
    if args.config is not None:
        config = load_config(args.config, quick=args.quick)
        experiments[0].check_config(config)
    executor: Any
    if args.scheduler is not None:
        executor = DaskExecutor(args.scheduler)
    else:
        executor = LocalExecutor(args.workers)
    all_failed: list[str] = []
    for experiment in experiments:
        bar = None if args.no_progress else _ProgressBar(experiment.name, sys.stderr)
        sweep, written = run_experiment(
            experiment,
            out_dir=args.out,
            quick=args.quick,
            runs=args.runs,
            time_limit=args.time_limit,
            config=config,
            executor=executor,
            progress=bar,
        )
        n = len(sweep.records)
        print(
            f"{experiment.name}: {n} runs ({sweep.count('ok')} ok, {sweep.count('failed')} "
            f"failed, {sweep.count('timeout')} timeout; {sweep.n_skipped} already done) "
            f"in {sweep.elapsed:.1f} s"
        )
        for path in written:
            print(f"  wrote {path}")
        if n and sweep.count("ok") == 0:
            # failed runs are results, but a sweep in which every run failed is an error
            first = next((r.error for r in sweep.records if r.error), "")
            print(
                f"uavhitch reproduce: every run of {experiment.name} failed; first error: {first}",
                file=sys.stderr,
            )
            all_failed.append(experiment.name)
    return 1 if all_failed else 0
