"""Small road graphs for the network tests."""

from __future__ import annotations

import networkx as nx


def grid_graph(n: int = 4, spacing: float = 100.0, speed_kph: float = 36.0) -> nx.MultiDiGraph:
    """A two-way n x n grid in metres (10 m/s), nodes numbered row-major."""
    graph = nx.MultiDiGraph(name="grid")
    for i in range(n):
        for j in range(n):
            graph.add_node(i * n + j, x=j * spacing, y=i * spacing)
    for i in range(n):
        for j in range(n):
            for di, dj in ((0, 1), (1, 0)):
                if i + di < n and j + dj < n:
                    a, b = i * n + j, (i + di) * n + j + dj
                    for u, v in ((a, b), (b, a)):
                        graph.add_edge(u, v, length=spacing, speed_kph=speed_kph, highway="primary")
    return graph
