"""Exact RCSP search: OR-Library optima, brute force on random graphs, bad input."""

from __future__ import annotations

import csv
import itertools
import math
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.errors import InvalidInputError, NoPathError
from uavhitch.planning import constrained_shortest_path, read_orlib_rcsp

RCSP = Path(__file__).resolve().parents[3] / "shared" / "data" / "rcsp"


def _answers() -> dict[str, str]:
    path = RCSP / "known_answers.csv"
    if not path.exists():
        return {}
    with path.open() as fh:
        return {row["file"]: row["optimal_cost"] for row in csv.DictReader(fh)}


@pytest.mark.parametrize("i", range(1, 25))
def test_orlib_rcsp_known_optima(i: int) -> None:
    answers = _answers()
    if not answers:
        pytest.skip("shared/data/rcsp is not available")
    name = f"rcsp{i}.txt"
    G, s, t, lower, upper = read_orlib_rcsp(RCSP / name)
    k = upper.size
    # every instance has zero lower limits and zero vertex consumption, so the
    # vertex convention and the lower limits cannot change the optimum
    assert (lower == 0).all()
    assert all(G.nodes[v][f"v{r}"] == 0 for v in G for r in range(k))
    resources = [f"r{r}" for r in range(k)]
    nres = [f"v{r}" for r in range(k)]
    if answers[name] == "INFEASIBLE":
        with pytest.raises(NoPathError):
            constrained_shortest_path(
                G, s, t, resources=resources, budgets=upper, node_resources=nres
            )
        return
    cost, path = constrained_shortest_path(
        G, s, t, resources=resources, budgets=upper, node_resources=nres
    )
    assert cost == float(answers[name])
    assert path[0] == s and path[-1] == t
    # the returned path is real and within every budget
    edges = list(itertools.pairwise(path))
    assert sum(G.edges[e]["weight"] for e in edges) == cost
    for r in range(k):
        assert sum(G.edges[e][f"r{r}"] for e in edges) <= upper[r]


@st.composite
def _graphs(draw: st.DrawFn) -> tuple[nx.DiGraph, int, list[float], int]:
    n = draw(st.integers(2, 7))
    k = draw(st.integers(0, 2))
    seed = draw(st.integers(0, 10**6))
    rng = np.random.default_rng(seed)
    G = nx.DiGraph()
    G.add_nodes_from(range(n))
    for u in range(n):
        for v in range(n):
            if u != v and rng.random() < 0.45:
                attrs = {"weight": float(rng.integers(0, 10))}
                attrs |= {f"r{r}": float(rng.integers(0, 6)) for r in range(k)}
                G.add_edge(u, v, **attrs)
    budgets = [float(draw(st.integers(0, 15))) for _ in range(k)]
    return G, k, budgets, n - 1


@settings(max_examples=150, deadline=None)
@given(_graphs())
def test_matches_brute_force_on_simple_paths(
    case: tuple[nx.DiGraph, int, list[float], int],
) -> None:
    G, k, budgets, t = case
    resources = [f"r{r}" for r in range(k)]
    best = math.inf
    for p in nx.all_simple_paths(G, 0, t):
        e = list(itertools.pairwise(p))
        if all(sum(G.edges[x][f"r{r}"] for x in e) <= budgets[r] for r in range(k)):
            best = min(best, sum(G.edges[x]["weight"] for x in e))
    if math.isinf(best):
        with pytest.raises(NoPathError):
            constrained_shortest_path(G, 0, t, resources=resources, budgets=budgets)
    else:
        cost, path = constrained_shortest_path(G, 0, t, resources=resources, budgets=budgets)
        assert cost == best
        e = list(itertools.pairwise(path))
        assert sum(G.edges[x]["weight"] for x in e) == cost


def _small() -> nx.DiGraph:
    G = nx.DiGraph()
    G.add_edge("s", "t", weight=1.0, flight=5.0)
    G.add_edge("s", "a", weight=2.0, flight=1.0)
    G.add_edge("a", "t", weight=2.0, flight=1.0)
    return G


def test_budget_trades_time_for_resource() -> None:
    G = _small()
    assert constrained_shortest_path(G, "s", "t", budgets=(10.0,)) == (1.0, ["s", "t"])
    assert constrained_shortest_path(G, "s", "t", budgets=(2.0,)) == (4.0, ["s", "a", "t"])
    with pytest.raises(NoPathError, match="flight <= 1"):
        constrained_shortest_path(G, "s", "t", budgets=(1.0,))


@pytest.mark.parametrize(
    ("mutate", "kwargs", "match"),
    [
        (None, {"source": "x"}, "source 'x' is not a node"),
        (None, {"target": "x"}, "target 'x' is not a node"),
        (None, {"budgets": (1.0, 2.0)}, "1 resources but 2 budgets"),
        (None, {"budgets": (float("nan"),)}, "budgets"),
        (("s", "t", "weight", -1.0), {}, "must be finite and >= 0"),
        (("s", "t", "weight", float("nan")), {}, "must be finite and >= 0"),
        (("s", "a", "flight", float("inf")), {}, "must be finite and >= 0"),
        (("s", "a", "flight", "abc"), {}, "not a number"),
    ],
)
def test_bad_input(mutate: tuple | None, kwargs: dict, match: str) -> None:
    G = _small()
    if mutate:
        u, v, key, value = mutate
        G.edges[u, v][key] = value
    args = {"source": "s", "target": "t", "budgets": (3.0,)} | kwargs
    with pytest.raises(InvalidInputError, match=match):
        constrained_shortest_path(G, args.pop("source"), args.pop("target"), **args)


def test_missing_attribute_is_named() -> None:
    G = _small()
    del G.edges["s", "a"]["flight"]
    with pytest.raises(InvalidInputError, match="no attribute 'flight'"):
        constrained_shortest_path(G, "s", "t", budgets=(3.0,))


def test_read_orlib_rejects_bad_files(tmp_path: Path) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text("3 1 1\n0\n5\n0\n0\n")
    with pytest.raises(InvalidInputError, match="expected"):
        read_orlib_rcsp(bad)
    bad.write_text("x y z")
    with pytest.raises(InvalidInputError, match="not an OR-Library"):
        read_orlib_rcsp(bad)


def test_space_refuses_point_to_interchange_matrices_beyond_memory() -> None:
    """Flights between points are on demand; the dense (points x interchanges) block is
    bounded with a clear error naming the sizes."""
    from uavhitch.planning import SearchSpace

    with pytest.raises(InvalidInputError, match="GiB of point-to-interchange flight times"):
        SearchSpace(
            depot_xy=np.zeros((1, 2)),
            package_xy=np.zeros((3_000_000, 2)),
            interchange_xy=np.zeros((200, 2)),
            wait=np.zeros(200),
            routes=(),
            uav_speed=10.0,
            flight_budget=100.0,
        )
