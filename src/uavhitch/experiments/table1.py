"""Table 1: computation time of the task allocation (Layer 1, Algorithm 2).

The paper (Sec. VI-A) picks K depots and M packages at random among the nodes of a
fixed 846-node road network, builds the (K+M)×(K+M) matrix of estimated passage times
and times the allocation algorithm on it, for M in {10, ..., 600} and K in
{2, ..., 20}, 50 runs per setting.

Here each run draws K + M distinct nodes (``numpy.random.default_rng(seed)``) of a
road network and times :func:`uavhitch.allocation.allocate` alone on the matrix
(building the matrix is not timed, as in the paper). The network (``network``):

``"coquimbo"``
    The bundled main-road network of Coquimbo – La Serena (about 1.2k nodes after
    simplification: the closest real network to the paper's 846 nodes that ships
    offline). The matrix holds shortest *road* travel times (``times = "road"``,
    Dijkstra over edge ``travel_time``) or straight-line times at ``speed``
    (``times = "euclidean"``).
``"square"``
    Uniform random points in a ``side`` × ``side`` metre square, straight-line times
    at ``speed`` (no road network at all).

The paper does not give the number of UAVs of Table 1; the config fixes
``n_uavs`` (the split into N tours is part of the timed algorithm).

Metrics per run: ``runtime_s`` (the timed call), ``makespan_s``, ``lower_bound_s``,
``gap`` (makespan / lower bound − 1).
"""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from uavhitch._io import atomic_write
from uavhitch.allocation import allocate
from uavhitch.errors import InvalidInputError
from uavhitch.experiments.results import SettingSummary, markdown_table, saved_figure, write_table
from uavhitch.experiments.runner import Experiment, ExperimentConfig
from uavhitch.network.cities import load_city

__all__ = ["EXPERIMENT", "PAPER_TABLE1", "road_time_matrix", "run"]

logger = logging.getLogger(__name__)

#: The paper's Table 1: mean allocation time (s) by M (rows) and K (columns).
PAPER_TABLE1: dict[int, dict[int, float]] = {
    10: {2: 0.010, 3: 0.016, 4: 0.037, 5: 0.088, 10: 0.258, 15: 0.923, 20: 1.875},
    20: {2: 0.013, 3: 0.019, 4: 0.041, 5: 0.100, 10: 0.294, 15: 0.975, 20: 2.192},
    50: {2: 0.013, 3: 0.024, 4: 0.048, 5: 0.133, 10: 0.350, 15: 1.182, 20: 2.646},
    100: {2: 0.015, 3: 0.021, 4: 0.051, 5: 0.128, 10: 0.360, 15: 1.203, 20: 2.685},
    200: {2: 0.019, 3: 0.034, 4: 0.082, 5: 0.216, 10: 0.533, 15: 1.802, 20: 3.790},
    400: {2: 0.029, 3: 0.047, 4: 0.123, 5: 0.263, 10: 0.735, 15: 2.644, 20: 5.024},
    600: {2: 0.036, 3: 0.057, 4: 0.152, 5: 0.403, 10: 11.585, 15: 2.880, 20: 5.989},
}

_NETWORKS = ("coquimbo", "square")
_TIMES = ("road", "euclidean")


@functools.lru_cache(maxsize=4)
def _road_network(name: str) -> tuple[Any, np.ndarray, Any]:
    """(CSR matrix of edge travel times, node xy (n, 2), node ids) of a city, cached."""
    graph = load_city(name).road
    nodes = sorted(graph.nodes)
    index = {node: i for i, node in enumerate(nodes)}
    best: dict[tuple[int, int], float] = {}
    for u, v, data in graph.edges(data=True):
        key = (index[u], index[v])
        t = float(data["travel_time"])
        if t < best.get(key, np.inf):
            best[key] = t
    rows = np.fromiter((k[0] for k in best), dtype=np.int64, count=len(best))
    cols = np.fromiter((k[1] for k in best), dtype=np.int64, count=len(best))
    vals = np.fromiter(best.values(), dtype=np.float64, count=len(best))
    n = len(nodes)
    csr = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
    xy = np.array([[graph.nodes[v]["x"], graph.nodes[v]["y"]] for v in nodes], dtype=np.float64)
    return csr, xy, tuple(nodes)


def road_time_matrix(csr: Any, points: Sequence[int] | np.ndarray) -> np.ndarray:
    """Shortest road times (s) between the given node indices, Dijkstra from each.

    Parameters
    ----------
    csr
        Sparse matrix of edge travel times (row = tail, column = head).
    points
        Node indices (rows of ``csr``).

    Returns
    -------
    numpy.ndarray
        ``(len(points), len(points))``; ``inf`` where unreachable.
    """
    from scipy.sparse.csgraph import dijkstra

    idx = np.asarray(points, dtype=np.int64)
    dist = dijkstra(csr, directed=True, indices=idx)
    return np.ascontiguousarray(dist[:, idx])


def _euclidean(xy: np.ndarray, speed: float) -> np.ndarray:
    diff = xy[:, None, :] - xy[None, :, :]
    return np.sqrt((diff**2).sum(axis=2)) / speed


def build_instance(setting: Mapping[str, Any], rng: np.random.Generator) -> np.ndarray:
    """The (K+M)×(K+M) time matrix of one run: depots first, then packages."""
    k, m = int(setting["K"]), int(setting["M"])
    if k < 1 or m < 1:
        raise InvalidInputError(f"K and M must be >= 1, got K={k}, M={m}")
    network, times, speed = setting["network"], setting["times"], float(setting["speed"])
    if network not in _NETWORKS:
        raise InvalidInputError(f"network must be one of {_NETWORKS}, got {network!r}")
    if times not in _TIMES:
        raise InvalidInputError(f"times must be one of {_TIMES}, got {times!r}")
    if not speed > 0:
        raise InvalidInputError(f"speed must be > 0, got {speed}")
    if network == "square":
        if times != "euclidean":
            raise InvalidInputError("network 'square' has no roads: use times = 'euclidean'")
        side = float(setting["side"])
        return _euclidean(rng.uniform(0.0, side, size=(k + m, 2)), speed)
    csr, xy, _ = _road_network(network)
    if k + m > xy.shape[0]:
        raise InvalidInputError(f"K + M = {k + m} exceeds the network's {xy.shape[0]} nodes")
    points = rng.choice(xy.shape[0], size=k + m, replace=False)
    if times == "road":
        return road_time_matrix(csr, points)
    return _euclidean(xy[points], speed)


@functools.lru_cache(maxsize=1)
def _warm_up(method: str) -> None:
    """Call the allocation once on a tiny instance, so that lazy imports (OR-Tools)
    and first-call costs of a fresh worker process are not timed."""
    rng = np.random.default_rng(0)
    times = _euclidean(rng.uniform(0.0, 1000.0, size=(5, 2)), 10.0)
    allocate(times, [0, 1], [2, 3, 4], 2, method=method, seed=0)


def run(setting: Mapping[str, Any], *, seed: int) -> dict[str, Any]:
    """One run of Table 1: a fresh random instance, the allocation timed alone."""
    _warm_up(str(setting["method"]))
    rng = np.random.default_rng(seed)
    times = build_instance(setting, rng)
    k, m = int(setting["K"]), int(setting["M"])
    start = time.perf_counter()
    alloc = allocate(
        times,
        list(range(k)),
        list(range(k, k + m)),
        int(setting["n_uavs"]),
        method=str(setting["method"]),
        seed=seed,
    )
    runtime = time.perf_counter() - start
    makespan, lower = float(alloc.makespan), float(alloc.lower_bound)
    return {
        "runtime_s": runtime,
        "makespan_s": makespan,
        "lower_bound_s": lower,
        "gap": makespan / lower - 1.0 if lower > 0 else 0.0,
        "status": str(getattr(alloc, "status", "")),
    }


def _grid_rows(items: Sequence[SettingSummary], ms: list[int], ks: list[int]) -> list[list[Any]]:
    cell = {(int(s.setting["M"]), int(s.setting["K"])): s for s in items}
    rows: list[list[Any]] = []
    for m in ms:
        row: list[Any] = [m]
        for k in ks:
            s = cell.get((m, k))
            if s is None:
                row.append(None)
                continue
            text = f"{s.mean('runtime_s'):.4f}" if s.n_ok else "—"
            text += f" ({s.ok_fraction()})"
            paper = PAPER_TABLE1.get(m, {}).get(k)
            if paper is not None:
                text += f" [paper {paper:.3f}]"
            row.append(text)
        rows.append(row)
    return rows


def _by_method(summaries: Sequence[SettingSummary]) -> dict[str, list[SettingSummary]]:
    groups: dict[str, list[SettingSummary]] = {}
    for s in summaries:
        groups.setdefault(str(s.setting["method"]), []).append(s)
    return groups


def summarize(
    summaries: Sequence[SettingSummary], config: ExperimentConfig, out_dir: Path
) -> list[Path]:
    """Write ``table1.md`` (mean runtime by M × K per method, with n_ok/n), the CSV
    (one row per setting) and the figure."""
    ms = sorted({int(s.setting["M"]) for s in summaries})
    ks = sorted({int(s.setting["K"]) for s in summaries})
    header = ["M"] + [f"K={k}" for k in ks]
    fixed = ", ".join(f"{k} = {v}" for k, v in config.fixed.items())
    parts = []
    for method, items in _by_method(summaries).items():
        parts.append(
            markdown_table(
                header,
                _grid_rows(items, ms, ks),
                title=f"Table 1: task allocation time (s), method {method!r}",
            )
        )
    notes = (
        f"Mean allocation time in seconds over the successful runs (n_ok/n_total), with "
        f"the paper's Table 1 value in brackets. Fixed: {fixed}. Runs per setting: "
        f"{config.runs}; time limit {config.time_limit:g} s.\n"
    )
    md = out_dir / "table1.md"
    atomic_write(md, "\n".join(parts) + "\n" + notes)
    long_header = [
        "method", "M", "K", "n_total", "n_ok", "n_failed", "n_timeout", "runtime_mean_s",
        "runtime_std_s", "runtime_max_s", "gap_mean", "gap_max", "paper_runtime_s",
    ]  # fmt: skip
    csv_rows: list[list[Any]] = []
    for s in summaries:
        m, k = int(s.setting["M"]), int(s.setting["K"])
        rt, gap = s.metrics.get("runtime_s"), s.metrics.get("gap")
        csv_rows.append(
            [
                s.setting["method"], m, k, s.n_total, s.n_ok, s.n_failed, s.n_timeout,
                rt.mean if rt else None, rt.std if rt else None, rt.max if rt else None,
                gap.mean if gap else None, gap.max if gap else None,
                PAPER_TABLE1.get(m, {}).get(k),
            ]
        )  # fmt: skip
    csv_path = out_dir / "table1.csv"
    write_table(long_header, csv_rows, csv_path=csv_path)
    fig = out_dir / "table1.png"
    _plot(_by_method(summaries), ms, ks, fig)
    return [md, csv_path, fig]


def _plot(
    groups: Mapping[str, Sequence[SettingSummary]], ms: list[int], ks: list[int], path: Path
) -> None:
    n = len(groups)
    with saved_figure(path, 1, n, figsize=(6.0 * n, 4.4), squeeze=False) as (_, axes):
        import matplotlib.pyplot as plt  # after saved_figure chose the Agg backend

        cmap = plt.get_cmap("viridis")
        for ax, (method, items) in zip(axes[0], groups.items(), strict=True):
            cell = {(int(s.setting["M"]), int(s.setting["K"])): s for s in items}
            for i, k in enumerate(ks):
                color = cmap(i / max(1, len(ks) - 1))
                ours = [cell[(m, k)].mean("runtime_s") if (m, k) in cell else np.nan for m in ms]
                ax.plot(ms, ours, "o-", color=color, label=f"K={k}")
                paper = [PAPER_TABLE1.get(m, {}).get(k, np.nan) for m in ms]
                ax.plot(ms, paper, "x--", color=color, alpha=0.5)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("packages M")
            ax.set_ylabel("allocation time (s)")
            ax.set_title(f"Table 1, {method} (solid: this run, dashed: paper)", fontsize=10)
            ax.legend(fontsize=7, ncol=2)
            ax.grid(True, which="both", alpha=0.3)


EXPERIMENT = Experiment(
    name="table1",
    runner="uavhitch.experiments.table1:run",
    parameters={
        "M": int,
        "K": int,
        "n_uavs": int,
        "method": str,
        "network": str,
        "times": str,
        "speed": (int, float),
        "side": (int, float),
    },
    summarize=summarize,
    description="Table 1: task allocation time against M packages and K depots",
)
