"""Write tests/data/graphml/coquimbo_lonlat.graphml: the bundled Coquimbo main roads
as an *unprojected* OSMnx-style GraphML file (x = lon, y = lat; every attribute is
text, as OSMnx writes it), with the crs in the old OSMnx form ``{'init': 'epsg:4326'}``,
edge ``length`` in metres, ``highway`` and ``maxspeed`` (km/h) as OSMnx keeps them,
and no travel times: the form a user of an old OSMnx has. Run from the repository root::

    PYTHONPATH=src python scripts/build_test_graphml.py
"""

from __future__ import annotations

from pathlib import Path

import networkx as nx

from uavhitch.network import load_city

OUT = Path("tests/data/graphml/coquimbo_lonlat.graphml")


def main() -> None:
    city = load_city("coquimbo", use_cache=False)
    graph = nx.MultiDiGraph(crs="{'init': 'epsg:4326'}", created_with="uavhitch test data")
    for node, data in sorted(city.road.nodes(data=True)):
        graph.add_node(node, x=str(round(data["lon"], 7)), y=str(round(data["lat"], 7)))
    for u, v, data in sorted(city.road.edges(data=True), key=lambda e: (e[0], e[1])):
        graph.add_edge(
            u,
            v,
            length=str(round(data["length"], 3)),
            highway=data["highway"],
            maxspeed=str(round(data["speed_kph"])),
        )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    nx.write_graphml(graph, OUT)
    print(f"{OUT}: {graph.number_of_nodes()} nodes, {graph.number_of_edges()} edges")


if __name__ == "__main__":
    main()
