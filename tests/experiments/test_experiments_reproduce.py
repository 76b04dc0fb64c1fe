"""The quick experiments end to end (local pool and Dask), and ``uavhitch reproduce``."""

from __future__ import annotations

import builtins
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np
import pytest

from uavhitch.cli import main
from uavhitch.errors import DataUnavailableError
from uavhitch.experiments import get_experiment, run_experiment, run_sweep
from uavhitch.experiments.executors import DaskExecutor, LocalExecutor
from uavhitch.experiments.results import load_results
from uavhitch.experiments.runner import ExperimentConfig


def by_key(records: Any) -> dict[str, Any]:
    return {r.key: r for r in records}


# --------------------------------------------------------------------------- local


def test_quick_pricing_end_to_end(tmp_path: Path) -> None:
    sweep, written = run_experiment(
        "pricing", out_dir=tmp_path, quick=True, runs=1, executor=LocalExecutor(2)
    )
    assert sweep.count("ok") == len(sweep.records) == 4
    assert {p.name for p in written} >= {"pricing.md", "pricing.csv", "pricing.png"}
    assert all(p.stat().st_size > 0 for p in written)
    for r in sweep.records:
        a = r.setting["alpha"]
        m = r.metrics
        # Independent check (ERRATA 3): where the box binds in every slot, N is geometric.
        if a < 1:
            assert m["analytic_wait_slots"] == pytest.approx((1 - a) / a, rel=1e-9)
            assert m["closed_form_feasible"] == 0
        else:
            assert m["closed_form_feasible"] == 1
        # Simulation agrees with the analytic mean (|z| < 5 with 2000 UAVs).
        assert abs(m["wait_z"]) < 5.0
        assert m["paper_steady_wait_slots"] == pytest.approx(2 * 0.1 / (a * 0.9))


def test_quick_table1_end_to_end(tmp_path: Path) -> None:
    sweep, _ = run_experiment(
        "table1", out_dir=tmp_path, quick=True, runs=1, executor=LocalExecutor(2)
    )
    assert sweep.count("ok") == len(sweep.records) == 18
    assert {r.setting["method"] for r in sweep.records} == {"mct_paper", "mct"}
    for r in sweep.records:
        m = r.metrics
        assert m["makespan_s"] >= m["lower_bound_s"] * (1 - 1e-9) > 0
        assert m["runtime_s"] > 0
    text = (tmp_path / "table1" / "table1.md").read_text()
    assert "[paper 5.989]" in text and "(1/1)" in text and "method 'mct_paper'" in text
    assert (tmp_path / "table1" / "table1.png").stat().st_size > 0


def test_table1_road_times_match_networkx() -> None:
    from uavhitch.experiments.table1 import _road_network, road_time_matrix
    from uavhitch.network.cities import load_city

    csr, _, nodes = _road_network("coquimbo")
    graph = load_city("coquimbo").road
    rng = np.random.default_rng(3)
    points = rng.choice(len(nodes), size=4, replace=False)
    times = road_time_matrix(csr, points)
    for i, a in enumerate(points):
        for j, b in enumerate(points):
            expected = nx.shortest_path_length(graph, nodes[a], nodes[b], weight="travel_time")
            assert times[i, j] == pytest.approx(expected, rel=1e-9, abs=1e-9)


def test_quick_fig6_pairs_planners_on_the_same_scenarios(tmp_path: Path) -> None:
    experiment = get_experiment("fig6")
    config = experiment.load_config(quick=True)
    sweep = run_sweep(experiment, config, out_dir=tmp_path, executor=LocalExecutor(2))
    assert len(sweep.records) == 20  # 2 route counts x 2 runs x 5 planner variants
    ok = [r for r in sweep.records if r.status == "ok"]
    assert ok, "every quick fig6 run failed"
    assert all(r.metrics["plan_valid"] == 1 for r in ok)  # the independent verifier agrees
    rate: dict[tuple[int, int, str], float] = {}
    for r in sweep.records:
        seeds = {
            q.seed
            for q in sweep.records
            if q.run == r.run and q.setting["n_routes"] == r.setting["n_routes"]
        }
        assert seeds == {r.seed}  # one scenario per (routes, run) for all planners
        rate[(r.setting["n_routes"], r.run, r.setting["planner"])] = (
            r.metrics["failure_rate"] if r.status == "ok" else 1.0
        )
    for (routes, run, planner), value in rate.items():
        if planner in ("single_hop", "cabps"):
            # With the same allocation, hitching can only add options to direct flight
            # on the same scenario (the "+own" variants allocate differently).
            assert value <= rate[(routes, run, "direct")] + 1e-12


# --------------------------------------------------------------------------- dask


@pytest.fixture(scope="module")
def dask_client() -> Iterator[Any]:
    distributed = pytest.importorskip("dask.distributed")
    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    )
    client = distributed.Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def test_dask_counts_failures_and_timeouts(tmp_path: Path, dask_client: Any) -> None:
    from test_experiments_engine import ENGINE, engine_config

    config = engine_config(["ok", "raise", "sleep"], runs=1, xs=(1,))
    sweep = run_sweep(ENGINE, config, out_dir=tmp_path, executor=DaskExecutor(dask_client))
    statuses = {r.setting["mode"]: r.status for r in sweep.records}
    assert statuses == {"ok": "ok", "raise": "failed", "sleep": "timeout"}
    local = run_sweep(ENGINE, config, out_dir=tmp_path / "local", executor=LocalExecutor(1))
    assert {k: dict(r.metrics) for k, r in by_key(sweep.records).items()} == {
        k: dict(r.metrics) for k, r in by_key(local.records).items()
    }


def test_quick_experiments_on_dask_match_the_local_pool(tmp_path: Path, dask_client: Any) -> None:
    for name, metric in (("pricing", "mc_wait_slots"), ("table1", "makespan_s")):
        experiment = get_experiment(name)
        config = experiment.load_config(quick=True).with_overrides(runs=1)
        if name == "table1":  # a smaller grid keeps the single Dask thread quick
            config = ExperimentConfig(
                name="table1", runs=1, time_limit=60.0, fixed=config.fixed,
                grid={"method": ("mct",), "M": (10, 100), "K": (2, 5)},
            )  # fmt: skip
        on_dask = run_sweep(
            experiment, config, out_dir=tmp_path / "dask", executor=DaskExecutor(dask_client)
        )
        local = run_sweep(experiment, config, out_dir=tmp_path / "local", executor=LocalExecutor(2))
        assert on_dask.count("ok") == len(on_dask.records) == len(config.settings())
        d, lo = by_key(on_dask.records), by_key(local.records)
        assert d.keys() == lo.keys()
        for key in d:  # same seeds give the same deterministic metrics
            assert d[key].metrics[metric] == lo[key].metrics[metric]


def test_dask_executor_without_dask_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    real_import = builtins.__import__

    def fake_import(name: str, *args: Any, **kwargs: Any) -> Any:
        if name.startswith("dask"):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    with pytest.raises(DataUnavailableError, match=r"pip install 'uavhitch\[dask\]'"):
        DaskExecutor("tcp://127.0.0.1:1")


# --------------------------------------------------------------------------- CLI


def test_cli_unknown_experiment(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["reproduce", "table9"]) == 2
    err = capsys.readouterr().err
    assert "uavhitch reproduce: error: unknown experiment 'table9'" in err
    assert "pricing, table1, table2, fig6, fig7, fig8, closed_loop or all" in err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--runs", "0"], "--runs must be >= 1"),
        (["--workers", "0"], "--workers must be >= 1"),
        (["--time-limit", "-3"], "--time-limit must be a positive number"),
        (["--config", "missing.toml"], "config file missing.toml does not exist"),
    ],
)
def test_cli_bad_arguments(
    capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    assert main(["reproduce", "pricing", *args]) == 2
    assert message in capsys.readouterr().err


def test_cli_runs_and_resumes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = [
        "reproduce",
        "pricing",
        "--quick",
        "--runs",
        "1",
        "--workers",
        "2",
        "--out",
        str(tmp_path),
    ]
    assert main(args) == 0
    captured = capsys.readouterr()
    assert "pricing: 4 runs (4 ok, 0 failed, 0 timeout; 0 already done)" in captured.out
    assert "pricing [" in captured.err and "4/4" in captured.err  # the progress bar
    assert (tmp_path / "pricing" / "pricing.png").exists()
    rows = [
        json.loads(line)
        for line in (tmp_path / "pricing" / "results.jsonl").read_text().splitlines()
    ]
    assert len(rows) == 4
    assert set(rows[0]) == {
        "experiment", "setting", "run", "seed", "status", "metrics", "error",
        "compute_seconds", "time_limit", "uavhitch_version", "finished_at",
    }  # fmt: skip
    assert main([*args, "--no-progress"]) == 0
    assert "4 already done" in capsys.readouterr().out
    assert len(load_results(tmp_path / "pricing" / "results.jsonl")) == 4


def test_cli_custom_config(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "mine.toml"
    config.write_text(
        "[experiment]\nname = 'table1'\nruns = 1\ntime_limit = 30.0\n"
        "[fixed]\nn_uavs = 2\nmethod = 'mct'\nnetwork = 'square'\ntimes = 'euclidean'\n"
        "speed = 10.0\nside = 1000.0\n[grid]\nM = [5]\nK = [2]\n"
    )
    out = tmp_path / "out"
    assert (
        main(["reproduce", "table1", "--config", str(config), "--out", str(out), "--no-progress"])
        == 0
    )
    (row,) = load_results(out / "table1" / "results.jsonl")
    assert row.status == "ok" and row.setting["network"] == "square"
    bad = tmp_path / "bad.toml"
    bad.write_text(config.read_text().replace("side = 1000.0\n", ""))
    assert main(["reproduce", "table1", "--config", str(bad), "--out", str(out)]) == 2
    assert "missing parameter(s) side" in capsys.readouterr().err


def test_dask_executor_unreachable_scheduler() -> None:
    pytest.importorskip("dask.distributed")
    executor = DaskExecutor("tcp://127.0.0.1:9", connect_timeout=1.0)
    with pytest.raises(DataUnavailableError, match="cannot reach the Dask scheduler"):
        executor.run([], lambda row: None)


@pytest.mark.parametrize("name", ["table2", "fig7", "fig8"])
def test_quick_stage2_experiments_end_to_end(tmp_path: Path, name: str) -> None:
    sweep, written = run_experiment(
        name, out_dir=tmp_path, quick=True, runs=1, executor=LocalExecutor(2)
    )
    assert len(sweep.records) == len(sweep.config.settings())
    assert all(p.exists() and p.stat().st_size > 0 for p in written)
    ok = [r for r in sweep.records if r.status == "ok"]
    assert ok, f"every quick {name} run failed"
    for r in ok:
        m = r.metrics
        assert m["plan_valid"] == 1  # the independent verifier accepts every plan
        assert m["delivered"] + m["failed"] == m["packages"] == r.setting["M"]
        if name == "fig7":
            assert m["max_wait_s"] == pytest.approx(r.setting["max_wait"])
        if name == "fig8":
            assert m["uav_speed"] == pytest.approx(1.3 * m["vehicle_speed"])
            assert m["vehicle_makespan_s"] > 0
    if name == "table2":  # N only splits the work: same scenario seed for every N
        seeds = {(r.setting["K"], r.run): set() for r in sweep.records}
        for r in sweep.records:
            seeds[(r.setting["K"], r.run)].add(r.seed)
        assert all(len(v) == 1 for v in seeds.values())


# --------------------------------------------------------------------------- closed loop


def _tiny_closed_loop() -> ExperimentConfig:
    base = get_experiment("closed_loop").load_config(quick=True)
    fixed = dict(base.fixed)
    fixed.update(n_interchanges=20, n_routes=10, K=2, M=8, N=3, sim_runs=2)
    return ExperimentConfig(
        name="closed_loop",
        runs=2,
        time_limit=120.0,
        fixed=fixed,
        grid={"capacity": (1, 2), "vehicle_share": (0.05, 0.2)},
        quick=True,
    )


def test_closed_loop_tiny_end_to_end(tmp_path: Path) -> None:
    from uavhitch.experiments import closed_loop
    from uavhitch.experiments._stage2 import build_scenario
    from uavhitch.simulate import alpha_by_interchange, simulate_plan
    from uavhitch.solver import solve

    config = _tiny_closed_loop()
    sweep, written = run_experiment(
        "closed_loop", out_dir=tmp_path, config=config, executor=LocalExecutor(2)
    )
    assert sweep.count("ok") == len(sweep.records) == 8
    assert {p.name for p in written} >= {"closed_loop.md", "closed_loop.csv", "closed_loop.png"}
    by_run: dict[int, dict[tuple[int, float], Any]] = {}
    for r in sweep.records:
        m = r.metrics
        assert m["plan_valid"] == 1
        for p in closed_loop.POLICIES:  # the verifier accepted every executed run
            assert m[f"{p}_invalid"] == 0
            assert m[f"{p}_overrun"] == pytest.approx(
                m[f"{p}_makespan_s"] / m["planned_makespan_s"] - 1
            )
        for p in closed_loop.POLICIES[1:]:  # paired differences = differences of the means
            diff = (m[f"{p}_makespan_s"] - m["open_loop_makespan_s"]) / m["planned_makespan_s"]
            assert m[f"{p}_minus_open_loop_overrun"] == pytest.approx(diff, abs=1e-12)
        by_run.setdefault(r.run, {})[(r.setting["capacity"], r.setting["vehicle_share"])] = r
    for cells in by_run.values():
        assert len({r.seed for r in cells.values()}) == 1  # one scenario per run index
        for cap in (1, 2):  # fewer willing vehicles: longer expected waits
            assert (
                cells[(cap, 0.05)].metrics["max_wait_s"] > cells[(cap, 0.2)].metrics["max_wait_s"]
            )
    # an independent path to the same numbers: simulate_plan on the same plan and seed
    r = by_run[1][(1, 0.05)]
    scenario = build_scenario(r.setting, r.seed)
    plan = solve(scenario, planner="cabps").plan
    assert plan.makespan == r.metrics["planned_makespan_s"]
    for p in ("open_loop", "ordered"):
        sim = simulate_plan(
            plan,
            alpha=alpha_by_interchange(scenario),
            pricing=scenario.pricing,
            runs=2,
            seed=r.seed,
            policy=p,
        )
        assert sim.makespan.mean() == pytest.approx(r.metrics[f"{p}_makespan_s"], rel=1e-12)
    text = (tmp_path / "closed_loop" / "closed_loop.md").read_text()
    assert text.count("\n| 1 |") == 2 and text.count("\n| 2 |") == 2
    assert "replan − open_loop overrun" in text
