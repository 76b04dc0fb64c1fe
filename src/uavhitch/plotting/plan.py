"""Draw a plan: roads, routes, interchanges, depots, packages and every UAV's path."""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from uavhitch._io import atomic_savefig
from uavhitch.plan import FlyLeg, Plan, RideLeg

__all__ = ["plot_plan"]

logger = logging.getLogger(__name__)

_MAX_UAV_LEGEND = 12


def plot_plan(
    plan: Plan | Mapping[str, Any] | str | Path,
    path: str | Path,
    *,
    road: Any = None,
    title: str | None = None,
    dpi: int = 120,
) -> Path:
    """Draw ``plan`` and save it as a PNG at ``path``.

    Layers, bottom to top: the road network's edges (light grey, when ``road`` is
    given), the interchange routes (thin polylines through their stops), interchanges
    (small circles), depots (black squares), delivered packages (green triangles),
    failed packages (red crosses), and each UAV's legs in its own colour: flights
    dashed, rides solid along the route's stops from boarding to alighting. A ride
    drawn through its stops shows the order of the stops, not the road path that the
    vehicle takes between them. Coordinates are in km from the south-west corner.

    Parameters
    ----------
    plan
        A :class:`~uavhitch.plan.Plan`, its JSON object, JSON text or a plan file path.
    path
        Where to write the PNG.
    road
        Optional OSMnx-style ``networkx.MultiDiGraph`` with node ``x``/``y`` in the
        plan's projected metres; an edge's ``geometry`` (anything with ``coords``) is
        drawn when present, else the straight segment.
    title
        Figure title; by default the planner and the plan's metrics.
    dpi
        Resolution of the PNG.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InvalidInputError
        When ``plan`` is not a structurally valid plan.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D
    from matplotlib.transforms import offset_copy

    plan = _as_plan(plan)
    out = Path(path)
    xy = {nid: (n.x, n.y) for nid, n in plan.nodes.items()}
    road_lines: list[list[tuple[float, float]]] = []
    if road is not None:
        road_lines = _road_lines(road)
    all_x = [p[0] for p in xy.values()] + [p[0] for line in road_lines for p in line]
    all_y = [p[1] for p in xy.values()] + [p[1] for line in road_lines for p in line]
    x0 = min(all_x, default=0.0)
    y0 = min(all_y, default=0.0)

    def km(p: tuple[float, float]) -> tuple[float, float]:
        return ((p[0] - x0) / 1000.0, (p[1] - y0) / 1000.0)

    fig, ax = plt.subplots(figsize=(9, 8), dpi=dpi)
    handles: list[Any] = []
    if road_lines:
        ax.add_collection(
            LineCollection(
                [[km(p) for p in line] for line in road_lines],
                colors="0.82",
                linewidths=0.5,
                zorder=1,
            )
        )
        handles.append(Line2D([], [], color="0.82", lw=1.5, label="roads"))
    route_lines = [
        [km(xy[s]) for s in r.stops if s in xy] for r in plan.routes.values() if len(r.stops) >= 2
    ]
    if route_lines:
        ax.add_collection(
            LineCollection(route_lines, colors="0.45", linewidths=0.7, alpha=0.6, zorder=2)
        )
        handles.append(Line2D([], [], color="0.45", lw=0.7, alpha=0.6, label="routes"))

    # UAV paths, one colour per UAV
    cmap = plt.get_cmap("tab10" if len(plan.uavs) <= 10 else "turbo")
    n_uavs = max(len(plan.uavs), 1)
    for k, uav in enumerate(plan.uavs):
        colour = cmap(k if len(plan.uavs) <= 10 else k / max(n_uavs - 1, 1))
        flights: list[list[tuple[float, float]]] = []
        rides: list[list[tuple[float, float]]] = []
        # draw each segment once: an out-and-back flight drawn twice would have its
        # dashes fill each other's gaps and look solid
        seen: set[tuple[str, ...]] = set()
        for sub in uav.subtasks:
            for leg in sub.legs:
                if isinstance(leg, FlyLeg):
                    key = ("fly", *sorted((leg.from_, leg.to)))
                    if leg.from_ in xy and leg.to in xy and leg.from_ != leg.to and key not in seen:
                        seen.add(key)
                        flights.append([km(xy[leg.from_]), km(xy[leg.to])])
                elif isinstance(leg, RideLeg):
                    key = ("ride", leg.route, leg.from_, leg.to)
                    line = _ride_line(plan, leg, xy)
                    if len(line) >= 2 and key not in seen:
                        seen.add(key)
                        rides.append([km(p) for p in line])
        # a small per-UAV shift (in points) keeps shared legs apart on screen
        shift = ax.transData
        if 1 < len(plan.uavs) <= _MAX_UAV_LEGEND:
            angle = math.radians(60.0 * k + 15.0)
            r = 1.8 * (1 + k // 6)
            shift = offset_copy(
                ax.transData, fig=fig, x=r * math.cos(angle), y=r * math.sin(angle), units="points"
            )
        if flights:
            ax.add_collection(
                LineCollection(
                    flights,
                    colors=[colour],
                    linewidths=1.1,
                    linestyles="--",
                    alpha=0.9,
                    zorder=5,
                    transform=shift,
                )
            )
        if rides:
            ax.add_collection(
                LineCollection(
                    rides, colors=[colour], linewidths=2.2, alpha=0.8, zorder=4, transform=shift
                )
            )
        if len(plan.uavs) <= _MAX_UAV_LEGEND and (flights or rides):
            handles.append(Line2D([], [], color=colour, lw=2.0, label=uav.id))
    handles.append(Line2D([], [], color="0.3", lw=1.1, ls="--", label="flight"))
    handles.append(Line2D([], [], color="0.3", lw=2.2, label="ride"))
    if len(plan.uavs) > _MAX_UAV_LEGEND:
        handles.append(
            Line2D([], [], color="none", label=f"{len(plan.uavs)} UAVs, one colour each")
        )

    # points: a package that is not delivered is drawn as failed (listed or not)
    delivered = {s.package for u in plan.uavs for s in u.subtasks if s.package is not None}
    groups: list[tuple[str, list[str], dict[str, Any]]] = [
        (
            "interchanges",
            [n for n, node in plan.nodes.items() if node.kind == "interchange"],
            {"marker": "o", "s": 14, "c": "white", "edgecolors": "0.35", "linewidths": 0.7},
        ),
        (
            "depots",
            [n for n, node in plan.nodes.items() if node.kind == "depot"],
            {"marker": "s", "s": 55, "c": "black", "edgecolors": "black", "linewidths": 0.5},
        ),
        (
            "delivered",
            [n for n, node in plan.nodes.items() if node.kind == "package" and n in delivered],
            {"marker": "^", "s": 34, "c": "tab:green", "edgecolors": "k", "linewidths": 0.4},
        ),
        (
            "failed",
            [n for n, node in plan.nodes.items() if node.kind == "package" and n not in delivered],
            {"marker": "X", "s": 40, "c": "tab:red", "edgecolors": "k", "linewidths": 0.4},
        ),
    ]
    for label, ids, style in groups:
        if not ids:
            continue
        pts = [km(xy[n]) for n in ids]
        ax.scatter([p[0] for p in pts], [p[1] for p in pts], zorder=6, **style)
        handles.append(
            Line2D(
                [],
                [],
                ls="none",
                marker=style["marker"],
                markersize=7,
                markerfacecolor=style["c"],
                markeredgecolor=style["edgecolors"],
                label=f"{label} ({len(ids)})",
            )
        )

    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x (km)")
    ax.set_ylabel("y (km)")
    ax.set_title(title or _default_title(plan), fontsize=10)
    ax.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False
    )
    fig.tight_layout()
    atomic_savefig(fig, out, bbox_inches="tight")
    plt.close(fig)
    logger.info("plan drawn to %s", out)
    return out


def _as_plan(plan: Plan | Mapping[str, Any] | str | Path) -> Plan:
    if isinstance(plan, Plan):
        return plan
    from uavhitch.verify import load_plan_data

    return Plan.from_dict(load_plan_data(plan))


def _default_title(plan: Plan) -> str:
    makespan = float(plan.metrics.get("makespan", 0.0))
    return (
        f"{plan.planner}: {plan.metrics.get('delivered', 0)} delivered, "
        f"{plan.metrics.get('failed', 0)} failed, {len(plan.uavs)} UAVs, "
        f"makespan {makespan:.0f} s"
    )


def _ride_line(
    plan: Plan, leg: RideLeg, xy: Mapping[str, tuple[float, float]]
) -> list[tuple[float, float]]:
    """The ride's polyline through the route's stops; the straight segment as a fallback."""
    route = plan.routes.get(leg.route)
    if route is not None:
        stops = list(route.stops)
        for i, s in enumerate(stops):
            if s == leg.from_ and leg.to in stops[i + 1 :]:
                k = stops.index(leg.to, i + 1)
                return [xy[t] for t in stops[i : k + 1] if t in xy]
    return [xy[n] for n in (leg.from_, leg.to) if n in xy]


def _road_lines(road: Any) -> list[list[tuple[float, float]]]:
    """Every edge of an OSMnx-style graph as a polyline of (x, y) metres."""
    lines: list[list[tuple[float, float]]] = []
    pos = {}
    for n, data in road.nodes(data=True):
        x, y = data.get("x"), data.get("y")
        if x is not None and y is not None and math.isfinite(x) and math.isfinite(y):
            pos[n] = (float(x), float(y))
    for u, v, data in road.edges(data=True):
        geometry = data.get("geometry")
        coords = getattr(geometry, "coords", None)
        if coords is not None:
            lines.append([(float(p[0]), float(p[1])) for p in coords])
        elif u in pos and v in pos:
            lines.append([pos[u], pos[v]])
    return lines
