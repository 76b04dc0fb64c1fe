"""The sweep engine: seeds, configs, results file, executors, time limits, resumption.

The science is not tested here: a dedicated test experiment (``engine_run`` below)
returns values derived from its seed, raises, sleeps past the limit or kills its own
process, so that every path of the engine can be checked exactly.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import time
from pathlib import Path
from typing import Any

import pytest

from uavhitch.errors import InvalidInputError
from uavhitch.experiments import (
    EXPERIMENT_NAMES,
    Experiment,
    ExperimentConfig,
    Progress,
    derive_seed,
    expand_tasks,
    get_experiment,
    load_config,
    run_sweep,
)
from uavhitch.experiments.executors import LocalExecutor, run_task_with_limit
from uavhitch.experiments.results import (
    ResultsFile,
    RunRecord,
    load_results,
    run_key,
    summarize,
)
from uavhitch.experiments.runner import Task, execute_task, results_path

# --------------------------------------------------------------------------- the test experiment


def engine_run(setting: dict[str, Any], *, seed: int) -> dict[str, Any]:
    """Deterministic metrics from the seed, or a deliberate failure."""
    mode = setting["mode"]
    if mode == "raise":
        raise ValueError(f"deliberate failure for x={setting['x']}")
    if mode == "sleep":
        time.sleep(60.0)
    if mode == "crash":
        os._exit(3)
    if mode == "slow":
        time.sleep(0.2)
    if mode == "bad":
        return {"value": float("nan")}
    return {"value": seed % 997, "double": 2 * setting["x"], "label": f"x{setting['x']}"}


ENGINE = Experiment(
    name="engine",
    runner=f"{__name__}:engine_run",
    parameters={"mode": str, "x": int},
)


def engine_config(
    modes: list[str], *, runs: int = 2, xs: tuple[int, ...] = (1, 2)
) -> ExperimentConfig:
    return ExperimentConfig(
        name="engine", runs=runs, time_limit=1.0, grid={"mode": modes, "x": list(xs)}
    )


def metric_set(records: Any) -> set[tuple[str, str, str]]:
    return {(r.key, r.status, json.dumps(dict(r.metrics), sort_keys=True)) for r in records}


# --------------------------------------------------------------------------- seeds


def test_seed_derivation_is_stable_and_order_independent() -> None:
    # Golden values: SHA-256 based, so they must never change between versions.
    assert derive_seed("table1", {"M": 10, "K": 2}, 0) == 2033939169
    assert derive_seed("table1", {"M": 10, "K": 2}, 49) == 488384223
    assert derive_seed("fig6", {"planner": "cabps", "routes": 20, "x": 1.5}, 7) == 1120892623
    assert derive_seed("table1", {"K": 2, "M": 10}, 0) == 2033939169
    seeds = {derive_seed("table1", {"M": m, "K": 2}, r) for m in range(20) for r in range(50)}
    assert len(seeds) == 1000
    assert all(0 <= s < 2**31 for s in seeds)
    assert derive_seed("table1", {"M": 10, "K": 2}, 0) != derive_seed(
        "pricing", {"M": 10, "K": 2}, 0
    )
    with pytest.raises(InvalidInputError):
        derive_seed("table1", {}, -1)


def test_tasks_are_run_major_with_derived_seeds() -> None:
    tasks = expand_tasks(ENGINE, engine_config(["ok"], runs=3))
    assert [(t.setting["x"], t.run) for t in tasks] == [
        (1, 0),
        (2, 0),
        (1, 1),
        (2, 1),
        (1, 2),
        (2, 2),
    ]
    for t in tasks:
        assert t.seed == derive_seed("engine", t.setting, t.run)
        assert t.key == run_key("engine", t.setting, t.run)
    assert len({t.key for t in tasks}) == 6


# --------------------------------------------------------------------------- configs


@pytest.mark.parametrize("name", EXPERIMENT_NAMES)
@pytest.mark.parametrize("quick", [False, True])
def test_checked_in_configs_load_and_match_their_experiment(name: str, quick: bool) -> None:
    experiment = get_experiment(name)
    config = experiment.load_config(quick=quick)
    assert config.name == name
    assert config.quick is quick
    assert config.settings()
    if not quick and name != "closed_loop":  # the paper's: 50 runs, 300 s each
        assert config.runs == 50
        assert config.time_limit == 300.0
    if not quick and name == "closed_loop":  # not the paper's: 30 runs x 20 executions
        assert (config.runs, config.fixed["sim_runs"]) == (30, 20)


def test_quick_sections_are_smaller() -> None:
    for name in EXPERIMENT_NAMES:
        full = load_config(name)
        quick = load_config(name, quick=True)
        assert len(quick.settings()) * quick.runs < len(full.settings()) * full.runs


def test_table1_config_is_the_papers_grid() -> None:
    config = load_config("table1")
    assert config.grid["M"] == (10, 20, 50, 100, 200, 400, 600)
    assert config.grid["K"] == (2, 3, 4, 5, 10, 15, 20)
    assert config.grid["method"] == ("mct_paper", "mct")
    assert len(config.settings()) == 98


def write_toml(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "c.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[experiment]\nname='engine'\nruns=0\ntime_limit=1.0\n", "runs must be"),
        ("[experiment]\nname='engine'\nruns=1\ntime_limit=-1\n", "time_limit"),
        ("[experiment]\nname='engine'\nruns=1\n", "lacks 'time_limit'"),
        ("[experiment]\nname='engine'\nruns=1\ntime_limit=1\n[extra]\n", "unknown section"),
        ("[experiment]\nname='engine'\nruns=1\ntime_limit=1\n[grid]\nx=[]\n", "non-empty list"),
        ("[experiment]\nname='engine'\nruns=1\ntime_limit=1\n[grid]\nx=[1,1]\n", "twice"),
        (
            "[experiment]\nname='engine'\nruns=1\ntime_limit=1\n[fixed]\nx=1\n[grid]\nx=[2]\n",
            "both fixed and in the grid",
        ),
        ("[experiment]\nname='engine'\nruns=1\ntime_limit=1\n[grid]\nx=[{a=1}]\n", "must be a"),
        ("[experiment\n", "not valid TOML"),
    ],
)
def test_bad_configs_are_refused_with_the_reason(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(InvalidInputError, match=message):
        load_config(write_toml(tmp_path, text))


def test_quick_section_checks(tmp_path: Path) -> None:
    base = (
        "[experiment]\nname='engine'\nruns=5\ntime_limit=1\n[fixed]\nmode='ok'\n[grid]\nx=[1,2,3]\n"
    )
    with pytest.raises(InvalidInputError, match="no \\[quick\\]"):
        load_config(write_toml(tmp_path, base), quick=True)
    typo = base + "[quick]\nruns=1\n[quick.grid]\ny=[1]\n"
    with pytest.raises(InvalidInputError, match="not in \\[grid\\]"):
        load_config(write_toml(tmp_path, typo), quick=True)
    good = base + "[quick]\nruns=1\n[quick.grid]\nx=[2]\n"
    config = load_config(write_toml(tmp_path, good), quick=True)
    assert config.runs == 1
    assert config.settings() == [{"mode": "ok", "x": 2}]


def test_experiment_checks_config_parameters() -> None:
    bad = ExperimentConfig(name="engine", runs=1, time_limit=1.0, grid={"mode": ["ok"]})
    with pytest.raises(InvalidInputError, match="missing parameter"):
        ENGINE.check_config(bad)
    bad = ExperimentConfig(name="engine", runs=1, time_limit=1.0, grid={"mode": ["ok"], "x": [1.5]})
    with pytest.raises(InvalidInputError, match="x must be int"):
        ENGINE.check_config(bad)
    bad = ExperimentConfig(name="other", runs=1, time_limit=1.0, grid={"mode": ["ok"], "x": [1]})
    with pytest.raises(InvalidInputError, match="is for experiment 'other'"):
        ENGINE.check_config(bad)


def test_unknown_experiment() -> None:
    with pytest.raises(InvalidInputError, match="unknown experiment 'nope'"):
        get_experiment("nope")


# --------------------------------------------------------------------------- results file


def record(run: int, **kw: Any) -> RunRecord:
    return RunRecord(
        experiment="engine",
        setting={"mode": "ok", "x": 1},
        run=run,
        seed=run,
        status=kw.pop("status", "ok"),
        metrics=kw.pop("metrics", {"value": run}),
        **kw,
    )


def test_results_file_appends_and_repairs_a_torn_last_line(tmp_path: Path) -> None:
    path = tmp_path / "r.jsonl"
    with ResultsFile(path) as f:
        f.append(record(0))
        f.append(record(1, status="failed", error="ValueError: x"))
    full = path.read_bytes()
    torn = record(2).to_json_line().encode()[:25]
    path.write_bytes(full + torn)
    assert [r.run for r in load_results(path)] == [0, 1]  # reading ignores, not repairs
    assert path.read_bytes() == full + torn
    with ResultsFile(path) as f:
        assert len(f) == 2
        assert path.read_bytes() == full  # repaired
        f.append(record(2))
    assert [r.run for r in load_results(path)] == [0, 1, 2]
    # A complete but unparseable last line counts as torn too.
    path.write_bytes(path.read_bytes() + b'{"experiment": \n')
    with ResultsFile(path) as f:
        assert len(f) == 3
    assert path.read_bytes().endswith(b"}\n")


def test_results_file_refuses_a_corrupt_middle_line(tmp_path: Path) -> None:
    path = tmp_path / "r.jsonl"
    path.write_bytes(
        record(0).to_json_line().encode() + b"garbage\n" + record(1).to_json_line().encode()
    )
    with pytest.raises(InvalidInputError, match="line 2 is not a valid row"):
        ResultsFile(path)
    with pytest.raises(InvalidInputError, match="line 2"):
        load_results(path)


def test_results_file_is_locked_against_a_second_sweep(tmp_path: Path) -> None:
    path = tmp_path / "r.jsonl"
    with ResultsFile(path), pytest.raises(InvalidInputError, match="in use by another sweep"):
        ResultsFile(path, lock_timeout=0.2)
    with ResultsFile(path):  # released
        pass


def test_run_record_validation() -> None:
    with pytest.raises(InvalidInputError, match="needs an error message"):
        record(0, status="failed")
    with pytest.raises(InvalidInputError, match="status must be one of"):
        record(0, status="weird", error="x")
    with pytest.raises(InvalidInputError, match="unknown field"):
        RunRecord.from_dict({**record(0).to_dict(), "extra": 1})


def test_summarize_counts_failures_and_timeouts_in_the_rates() -> None:
    records = [
        record(0, metrics={"value": 1.0}),
        record(1, metrics={"value": 3.0}),
        record(2, status="failed", error="boom"),
        record(3, status="timeout", error="limit"),
    ]
    (s,) = summarize(records, [{"mode": "ok", "x": 1}], runs=5)
    assert (s.n_total, s.n_ok, s.n_failed, s.n_timeout, s.n_missing) == (5, 2, 1, 1, 1)
    assert s.failure_rate == pytest.approx(0.5)
    assert s.mean("value") == pytest.approx(2.0)
    assert s.ok_fraction() == "2/5"


# --------------------------------------------------------------------------- executing tasks


def test_execute_task_turns_exceptions_and_bad_metrics_into_failed_rows() -> None:
    (ok, raise_, bad) = [
        Task("engine", f"{__name__}:engine_run", {"mode": m, "x": 1}, 0, 5, 1.0)
        for m in ("ok", "raise", "bad")
    ]
    row = execute_task(ok)
    assert row["status"] == "ok"
    assert row["metrics"] == {"value": 5, "double": 2, "label": "x1"}
    row = execute_task(raise_)
    assert row["status"] == "failed"
    assert row["error"] == "ValueError: deliberate failure for x=1"
    assert execute_task(bad)["status"] == "failed"
    missing = Task("engine", "uavhitch.no_such_module:run", {}, 0, 0, 1.0)
    assert "ModuleNotFoundError" in execute_task(missing)["error"]


def test_local_executor_counts_failures_timeouts_and_crashes(tmp_path: Path) -> None:
    config = engine_config(["ok", "raise", "sleep", "crash"], runs=1)
    seen: list[Progress] = []
    start = time.monotonic()
    sweep = run_sweep(
        ENGINE, config, out_dir=tmp_path, executor=LocalExecutor(2), progress=seen.append
    )
    elapsed = time.monotonic() - start
    assert elapsed < 10.0  # the two 60 s sleepers were killed at 1 s
    by_mode = {}
    for r in sweep.records:
        by_mode.setdefault(r.setting["mode"], []).append(r)
    assert [r.status for r in by_mode["ok"]] == ["ok", "ok"]
    assert all(r.status == "failed" and "deliberate" in (r.error or "") for r in by_mode["raise"])
    assert all(
        r.status == "timeout" and "time limit of 1 s" in (r.error or "") for r in by_mode["sleep"]
    )
    assert all(1.0 <= r.compute_seconds < 5.0 for r in by_mode["sleep"])
    assert all(r.status == "failed" and "exit code 3" in (r.error or "") for r in by_mode["crash"])
    assert len(load_results(sweep.path)) == 8
    # Progress: from 0 to 8, failures and timeouts counted, ETA at the end is 0.
    assert seen[0].done == 0 and seen[-1].done == seen[-1].total == 8
    assert (seen[-1].ok, seen[-1].failed, seen[-1].timeout) == (2, 4, 2)
    assert [p.done for p in seen] == sorted(p.done for p in seen)
    assert seen[-1].eta == 0.0
    # Summaries: the failure rate includes the failed and timed-out runs.
    summaries = summarize(sweep.records, config.settings(), runs=1)
    assert [s.failure_rate for s in summaries] == [0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]


def test_run_task_with_limit_kills_a_runaway_run() -> None:
    sleeper = Task("engine", f"{__name__}:engine_run", {"mode": "sleep", "x": 1}, 0, 0, 0.5)
    start = time.monotonic()
    row = run_task_with_limit(sleeper)
    assert row["status"] == "timeout"
    assert time.monotonic() - start < 5.0
    ok = Task("engine", f"{__name__}:engine_run", {"mode": "ok", "x": 3}, 0, 1000, 5.0)
    assert run_task_with_limit(ok)["metrics"]["value"] == 3


# --------------------------------------------------------------------------- resumption


def test_resume_after_a_stop_loses_and_repeats_nothing(tmp_path: Path) -> None:
    config = engine_config(["ok", "raise"], runs=3)  # 12 tasks
    reference = run_sweep(ENGINE, config, out_dir=tmp_path / "ref", executor=LocalExecutor(2))
    out = tmp_path / "resumed"
    first = run_sweep(ENGINE, config, out_dir=out, executor=LocalExecutor(2), max_tasks=5)
    assert first.n_run == 5 and len(first.records) == 5
    path = results_path(out, "engine")
    # Simulate a kill in the middle of writing the next row.
    path.write_bytes(path.read_bytes() + b'{"experiment":"engine","setting":{"mo')
    second = run_sweep(ENGINE, config, out_dir=out, executor=LocalExecutor(2))
    assert second.n_skipped == 5 and second.n_run == 7
    rows = load_results(path)
    assert len(rows) == 12
    assert len({r.key for r in rows}) == 12
    assert metric_set(rows) == metric_set(reference.records)
    # A third start finds everything done and runs nothing.
    third = run_sweep(ENGINE, config, out_dir=out, executor=LocalExecutor(2))
    assert third.n_run == 0 and third.n_skipped == 12
    assert len(load_results(path)) == 12


def _sweep_in_child(out: str) -> None:
    run_sweep(ENGINE, engine_config(["slow"], runs=4), out_dir=out, executor=LocalExecutor(1))


def test_resume_after_a_real_kill(tmp_path: Path) -> None:
    config = engine_config(["slow"], runs=4)  # 8 tasks of 0.2 s on one worker
    out = tmp_path / "killed"
    path = results_path(out, "engine")
    ctx = multiprocessing.get_context("fork")
    child = ctx.Process(target=_sweep_in_child, args=(str(out),))
    child.start()
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        if path.exists() and path.read_bytes().count(b"\n") >= 3:
            break
        time.sleep(0.02)
    os.kill(child.pid, signal.SIGKILL)  # type: ignore[arg-type]
    child.join()
    done = path.read_bytes().count(b"\n")
    assert 3 <= done < 8
    # Tear the last row, as a kill during its write would.
    data = path.read_bytes()
    path.write_bytes(data[:-10])
    resumed = run_sweep(ENGINE, config, out_dir=out, executor=LocalExecutor(2))
    assert resumed.n_skipped == done - 1
    rows = load_results(path)
    assert len(rows) == 8 and len({r.key for r in rows}) == 8
    reference = run_sweep(ENGINE, config, out_dir=tmp_path / "ref", executor=LocalExecutor(2))
    assert metric_set(rows) == metric_set(reference.records)


def test_changing_a_fixed_value_changes_the_keys(tmp_path: Path) -> None:
    a = ExperimentConfig(
        name="engine", runs=1, time_limit=1.0, fixed={"mode": "ok"}, grid={"x": [1]}
    )
    b = ExperimentConfig(
        name="engine", runs=1, time_limit=1.0, fixed={"mode": "raise"}, grid={"x": [1]}
    )
    run_sweep(ENGINE, a, out_dir=tmp_path, executor=LocalExecutor(1))
    second = run_sweep(ENGINE, b, out_dir=tmp_path, executor=LocalExecutor(1))
    assert second.n_skipped == 0 and second.n_run == 1
    assert len(load_results(results_path(tmp_path, "engine"))) == 2


def test_local_executor_argument_checks() -> None:
    with pytest.raises(InvalidInputError, match="workers"):
        LocalExecutor(0)
    with pytest.raises(InvalidInputError, match="start method"):
        LocalExecutor(1, start_method="teleport")


def test_run_task_with_limit_in_a_fresh_interpreter(monkeypatch: pytest.MonkeyPatch) -> None:
    # What a daemonic Dask worker (which may not fork) does: one interpreter per run.
    from uavhitch.experiments import executors

    monkeypatch.setattr(executors, "_can_fork_child", lambda: False)
    ok = Task("engine", f"{__name__}:engine_run", {"mode": "ok", "x": 2}, 0, 1001, 60.0)
    row = run_task_with_limit(ok)
    assert row["status"] == "ok" and row["metrics"]["value"] == 4
    crash = Task("engine", f"{__name__}:engine_run", {"mode": "crash", "x": 1}, 0, 0, 60.0)
    row = run_task_with_limit(crash)
    assert row["status"] == "failed" and "exit code 3" in row["error"]
    sleeper = Task("engine", f"{__name__}:engine_run", {"mode": "sleep", "x": 1}, 0, 0, 1.5)
    assert run_task_with_limit(sleeper)["status"] == "timeout"


def test_tables_in_markdown_and_csv(tmp_path: Path) -> None:
    from uavhitch.experiments.results import markdown_table, write_table

    text = markdown_table(["a", "b"], [[1, 0.123456], [None, float("nan")]], title="T")
    assert text.splitlines() == [
        "### T",
        "",
        "| a | b |",
        "|---|---|",
        "| 1 | 0.1235 |",
        "| — | — |",
    ]
    write_table(["a", "b"], [[1, 2.5]], markdown=tmp_path / "t.md", csv_path=tmp_path / "t.csv")
    assert (tmp_path / "t.csv").read_text() == "a,b\n1,2.5\n"
    with pytest.raises(InvalidInputError, match="as many cells as the header"):
        markdown_table(["a"], [[1, 2]])
