"""Draw a multimodal network: roads, interchanges (coloured by W_i) and routes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from scipy.sparse.csgraph import dijkstra

from uavhitch._io import atomic_savefig
from uavhitch.network.multimodal import MultimodalNetwork
from uavhitch.network.routes import Route, path_from_predecessors

__all__ = ["plot_network"]

_ROAD_WIDTH = {"motorway": 1.6, "trunk": 1.4, "primary": 1.1, "secondary": 0.9, "tertiary": 0.7}


def plot_network(
    network: MultimodalNetwork,
    path: str | Path | None = None,
    *,
    depots_xy: np.ndarray | None = None,
    packages_xy: np.ndarray | None = None,
    max_routes: int | None = None,
    title: str | None = None,
) -> Any:
    """Plot roads (grey), road routes (thin colours), bus routes (thick red), interchanges.

    Coordinates are shown in km relative to the south-west corner of the road graph.
    Saves a PNG when ``path`` is given; returns the matplotlib figure.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    road = network.road
    nodes = network.node_order
    xy = network.node_xy(list(nodes))
    origin = xy.min(axis=0)
    km = (xy - origin) / 1000.0
    index = {n: i for i, n in enumerate(nodes)}
    segments, widths = [], []
    for u, v, data in road.edges(data=True):
        segments.append([km[index[u]], km[index[v]]])
        widths.append(_ROAD_WIDTH.get(str(data.get("highway")), 0.4))
    fig, ax = plt.subplots(figsize=(8, 9), dpi=110)
    ax.add_collection(LineCollection(segments, colors="0.75", linewidths=widths, zorder=1))
    ixy = (network.interchange_xy - origin) / 1000.0
    cmap = plt.get_cmap("tab20")
    road_routes = [r for r in network.routes if r.kind == "road"]
    if max_routes is not None:
        road_routes = road_routes[:max_routes]
    bus_routes = [r for r in network.routes if r.kind == "bus"]
    used = sorted({s for r in road_routes + bus_routes for s in r.stops})
    sources = network.node_index([network.interchange_nodes[s] for s in used])
    predecessors = np.zeros((0, len(nodes)), dtype=np.int64)
    if used:
        _, predecessors = dijkstra(
            network.csr, directed=True, indices=sources, return_predecessors=True
        )
    row = {s: i for i, s in enumerate(used)}

    def road_line(route: Route) -> np.ndarray:
        line = [int(sources[row[route.stops[0]]])]
        for a, b in zip(route.stops, route.stops[1:], strict=False):
            target = int(sources[row[b]])
            line.extend(path_from_predecessors(predecessors[row[a]], line[-1], target)[1:])
        return km[line]

    for k, route in enumerate(road_routes):
        pts = road_line(route)
        ax.plot(pts[:, 0], pts[:, 1], "-", color=cmap(k % 20), lw=0.9, alpha=0.7, zorder=2)
    for route in bus_routes:
        pts = road_line(route)
        ax.plot(
            pts[:, 0], pts[:, 1], "-", color="crimson", lw=2.2, alpha=0.6, zorder=3, label=route.id
        )
    points = ax.scatter(
        ixy[:, 0],
        ixy[:, 1],
        c=network.wait,
        cmap="viridis",
        s=22,
        zorder=4,
        edgecolors="k",
        linewidths=0.3,
    )
    fig.colorbar(points, ax=ax, shrink=0.6, label="expected wait W_i (s)")
    if depots_xy is not None and len(depots_xy):
        d = (np.asarray(depots_xy) - origin) / 1000.0
        ax.scatter(d[:, 0], d[:, 1], marker="s", s=60, c="black", zorder=5, label="depots")
    if packages_xy is not None and len(packages_xy):
        g = (np.asarray(packages_xy) - origin) / 1000.0
        ax.scatter(g[:, 0], g[:, 1], marker="^", s=30, c="orange", zorder=5, label="packages")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x (km)")
    ax.set_ylabel("y (km)")
    summary = network.to_dict()
    ax.set_title(
        title
        or f"{network.city}: {summary['nodes']} nodes, {summary['interchanges']} interchanges, "
        f"{summary['routes']} routes",
        fontsize=10,
    )
    ax.legend(loc="lower right", fontsize=7)
    fig.tight_layout()
    if path is not None:
        atomic_savefig(fig, path)
        plt.close(fig)
    return fig
