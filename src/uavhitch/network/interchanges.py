"""Interchange points V_I (paper Sec. II): where a UAV may wait for a vehicle.

Chosen from road nodes, well spread over the city, deterministically per seed, or
given by the user. Each interchange gets a traffic probability alpha_i from the class
of its busiest road (a flow in vehicles per hour, :data:`FLOW_VEH_PER_HOUR`, times the
share of vehicles that would carry a UAV, turned into a per-slot probability by
:func:`uavhitch.pricing.alpha_from_flow`; ERRATA 4), unless alphas are given.

Assumed hourly flows per direction by road class (typical urban daytime values):

=============  ========
class          veh/h
=============  ========
motorway        900
trunk           700
primary         500
secondary       300
tertiary        150
unclassified     60
residential      30
living_street    10
service, road    10
=============  ========
"""

from __future__ import annotations

import logging
from collections.abc import Hashable, Sequence

import networkx as nx
import numpy as np

from uavhitch.errors import InvalidInputError
from uavhitch.network.roads import ROAD_CLASS_RANK, highway_class
from uavhitch.types import INTERCHANGE_METHODS, InterchangeMethod

__all__ = [
    "FLOW_VEH_PER_HOUR",
    "node_road_class",
    "node_road_classes",
    "node_xy",
    "select_interchanges",
]

logger = logging.getLogger(__name__)

FLOW_VEH_PER_HOUR: dict[str, float] = {
    "motorway": 900.0,
    "trunk": 700.0,
    "primary": 500.0,
    "secondary": 300.0,
    "tertiary": 150.0,
    "unclassified": 60.0,
    "residential": 30.0,
    "living_street": 10.0,
    "service": 10.0,
    "road": 10.0,
}


def node_xy(graph: nx.MultiDiGraph, nodes: Sequence[Hashable]) -> np.ndarray:
    """``(len(nodes), 2)`` float64 array of node x/y metres."""
    if not nodes:
        return np.zeros((0, 2), dtype=np.float64)
    return np.array([(graph.nodes[n]["x"], graph.nodes[n]["y"]) for n in nodes], dtype=np.float64)


def node_road_class(graph: nx.MultiDiGraph, node: Hashable) -> str:
    """The most major road class among a node's edges (``"road"`` if none is known)."""
    classes = [
        c
        for _, _, d in list(graph.in_edges(node, data=True))
        + list(graph.out_edges(node, data=True))
        if (c := highway_class(d.get("highway"))) is not None
    ]
    return min(classes, key=ROAD_CLASS_RANK.__getitem__) if classes else "road"


def node_road_classes(graph: nx.MultiDiGraph) -> dict[Hashable, str]:
    """:func:`node_road_class` of every node at once, in one pass over the edges.

    Each distinct ``highway`` value is classified once (OSMnx graphs hold a few dozen
    distinct values over tens of thousands of edges).
    """
    rank = ROAD_CLASS_RANK
    no_class = len(rank)  # "road" when a node has no edge of a known class
    best: dict[Hashable, int] = dict.fromkeys(graph.nodes, no_class)
    known: dict[Hashable, int] = {}
    for u, v, value in graph.edges(data="highway"):
        try:
            r = known[value]
        except KeyError:
            c = highway_class(value)
            r = known[value] = rank[c] if c is not None else no_class
        except TypeError:  # an unhashable value (a list, from OSMnx in memory)
            c = highway_class(value)
            r = rank[c] if c is not None else no_class
        if r < best[u]:
            best[u] = r
        if r < best[v]:
            best[v] = r
    names = [*rank, "road"]
    return {n: names[r] for n, r in best.items()}


def select_interchanges(
    graph: nx.MultiDiGraph,
    n: int,
    *,
    seed: int = 0,
    method: InterchangeMethod = "farthest",
    classes: Sequence[str] | None = None,
) -> tuple[Hashable, ...]:
    """Choose ``n`` road nodes spread over the city, deterministic per seed.

    ``"farthest"``: farthest-point sampling — a seeded random first node, then
    repeatedly the node farthest (straight line) from those chosen (ties: the least
    node in sorted order); a 2-approximation of the k-center cover.
    ``"kmeans++"``: the k-means++ seeding rule — each next node drawn with
    probability proportional to its squared distance to the chosen set.

    With ``classes``, only nodes whose most major road class
    (:func:`node_road_class`) is one of them are candidates — unless none is, then
    every node is (logged).

    Raises
    ------
    InvalidInputError
        If ``n`` is not in ``1..number of candidate nodes`` (the message names the
        maximum and the candidates) or the method is unknown.
    """
    nodes = sorted(graph.nodes)
    pool = "road nodes"
    if classes is not None:
        wanted = set(classes)
        of_node = node_road_classes(graph)
        candidates = [v for v in nodes if of_node[v] in wanted]
        if candidates:
            nodes = candidates
            pool = f"road nodes on classes {', '.join(sorted(wanted))}"
        else:
            logger.info("no node on road classes %s: interchanges from all nodes", sorted(wanted))
    if not 1 <= n <= len(nodes):
        raise InvalidInputError(
            f"n_interchanges must be in 1..{len(nodes)} (the {pool} of this graph), got {n}"
        )
    if method not in INTERCHANGE_METHODS:
        raise InvalidInputError(f"method must be 'farthest' or 'kmeans++', got {method!r}")
    xy = node_xy(graph, nodes)
    rng = np.random.default_rng(seed)
    chosen = [int(rng.integers(len(nodes)))]
    dist2 = np.sum((xy - xy[chosen[0]]) ** 2, axis=1)
    while len(chosen) < n:
        if method == "farthest":
            pick = int(np.argmax(dist2))
        else:
            total = float(dist2.sum())
            if total <= 0.0:
                remaining = np.setdiff1d(np.arange(len(nodes)), chosen)
                pick = int(rng.choice(remaining))
            else:
                pick = int(rng.choice(len(nodes), p=dist2 / total))
        if pick in chosen:  # only possible when every node coincides with a chosen one
            remaining = np.setdiff1d(np.arange(len(nodes)), chosen)
            pick = int(remaining[0])
        chosen.append(pick)
        dist2 = np.minimum(dist2, np.sum((xy - xy[pick]) ** 2, axis=1))
    return tuple(nodes[i] for i in chosen)
