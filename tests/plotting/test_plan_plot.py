"""The plan figure: written, non-empty, with and without a road graph."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib.image as mpimg
import networkx as nx
import numpy as np
import pytest

from uavhitch.errors import InvalidInputError
from uavhitch.plan import (
    Failure,
    FlyLeg,
    HoldLeg,
    Plan,
    PlanNode,
    PlanParams,
    PlanRoute,
    RideLeg,
    Subtask,
    UavSchedule,
)
from uavhitch.plotting.plan import plot_plan
from uavhitch.verify import verify_plan

DATA = Path(__file__).resolve().parents[1] / "data" / "plans"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def grid_road(n: int = 25, step: float = 400.0) -> nx.MultiDiGraph:
    """An n × n street grid in metres, both directions, one edge with a geometry."""
    g = nx.MultiDiGraph()
    for i in range(n):
        for j in range(n):
            g.add_node((i, j), x=i * step, y=j * step)
    for i in range(n):
        for j in range(n):
            for di, dj in ((1, 0), (0, 1)):
                if i + di < n and j + dj < n:
                    g.add_edge((i, j), (i + di, j + dj), length=step)
                    g.add_edge((i + di, j + dj), (i, j), length=step)

    class Line:  # what shapely's LineString offers: .coords
        coords = ((0.0, 0.0), (200.0, 150.0), (400.0, 0.0))

    g.add_edge((0, 0), (1, 0), length=500.0, geometry=Line())
    return g


def big_plan(seed: int = 0, n_packages: int = 100, n_uavs: int = 10) -> Plan:
    """A consistent plan over a 10 km square: direct flights and one-ride deliveries."""
    rng = np.random.default_rng(seed)
    speed = 15.0
    nodes: dict[str, PlanNode] = {}
    for k in range(4):
        nodes[f"d{k}"] = PlanNode("depot", *map(float, rng.uniform(0, 9600, 2)))
    for k in range(n_packages):
        nodes[f"g{k}"] = PlanNode("package", *map(float, rng.uniform(0, 9600, 2)))
    for k in range(30):
        nodes[f"i{k}"] = PlanNode(
            "interchange", *map(float, rng.uniform(0, 9600, 2)), wait=float(rng.uniform(5, 60))
        )
    routes = {}
    for r in range(8):
        stops = tuple(f"i{j}" for j in rng.permutation(30)[:5])
        times = tuple(float(t) for t in np.cumsum([0.0, *rng.uniform(60, 300, 4)]))
        routes[f"r{r}"] = PlanRoute(stops, times)

    def fly(a: str, b: str, t: float) -> FlyLeg:
        na, nb = nodes[a], nodes[b]
        return FlyLeg(a, b, t, t + math.hypot(nb.x - na.x, nb.y - na.y) / speed)

    schedules = []
    delivered = rng.permutation(n_packages)[: n_packages - 5]
    failed = sorted(set(range(n_packages)) - set(delivered.tolist()))
    for u in range(n_uavs):
        depot, t = f"d{u % 4}", 0.0
        subtasks = []
        for g in delivered[u::n_uavs]:
            pkg = f"g{g}"
            legs: list[Any] = []
            start = t
            if rng.random() < 0.5:
                route_id = f"r{int(rng.integers(8))}"
                route = routes[route_id]
                a = fly(depot, route.stops[0], t)
                wait = nodes[route.stops[0]].wait or 0.0
                hold = HoldLeg(route.stops[0], a.arrive, a.arrive + 5.0)
                depart = hold.end + wait
                ride = RideLeg(
                    route_id, route.stops[0], route.stops[3], hold.end, depart,
                    depart + route.times[3] - route.times[0],
                )  # fmt: skip
                legs += [a, hold, ride, fly(route.stops[3], pkg, ride.arrive)]
            else:
                legs.append(fly(depot, pkg, t))
            legs.append(fly(pkg, depot, legs[-1].arrive))
            t = legs[-1].arrive
            subtasks.append(Subtask(depot, pkg, depot, start, t, tuple(legs)))
        schedules.append(UavSchedule(f"u{u}", tuple(subtasks)))
    return Plan.build(
        planner="synthetic",
        params=PlanParams(speed, 1e6, "per_leg", n_uavs),
        nodes=nodes,
        routes=routes,
        uavs=schedules,
        failed=[Failure(f"g{g}", None, "no path within the flight budget") for g in failed],
    )


def read_png(path: Path) -> np.ndarray:
    assert path.stat().st_size > 1000
    assert path.read_bytes()[:8] == PNG_MAGIC
    return mpimg.imread(path)


def test_big_plan_is_valid() -> None:
    assert verify_plan(big_plan()) == []


@pytest.mark.parametrize("with_road", [False, True])
def test_plot_big_plan(tmp_path: Path, with_road: bool) -> None:
    out = tmp_path / "plan.png"
    result = plot_plan(big_plan(), out, road=grid_road() if with_road else None)
    assert result == out
    image = read_png(out)
    assert image.ndim == 3
    assert image.shape[0] > 500 and image.shape[1] > 500
    assert image[..., :3].std() > 0.05  # not a blank canvas


def test_road_layer_is_drawn(tmp_path: Path) -> None:
    plan = big_plan(n_packages=20, n_uavs=3)
    plain = read_png(plot_plan(plan, tmp_path / "a.png"))
    roads = read_png(plot_plan(plan, tmp_path / "b.png", road=grid_road()))
    assert plain.shape != roads.shape or not np.array_equal(plain, roads)


@pytest.mark.parametrize("name", ["format-example.json", "capacity-two.json"])
def test_plot_from_file_and_mapping(tmp_path: Path, name: str) -> None:
    read_png(plot_plan(DATA / name, tmp_path / "file.png"))
    read_png(plot_plan(str(DATA / name), tmp_path / "str.png", title="hand-made"))


def test_many_uavs_use_a_colour_map(tmp_path: Path) -> None:
    read_png(plot_plan(big_plan(n_packages=60, n_uavs=30), tmp_path / "many.png"))


def test_not_a_plan_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match="not a uavhitch plan"):
        plot_plan(DATA / "not-a-plan.json", tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()
