"""Read road graphs from GraphML (OSMnx's format) and OSM XML files, offline.

Both return an unvalidated :class:`networkx.MultiDiGraph`; pass it to
:func:`~uavhitch.network.roads.prepare_road_graph` (or straight to
:func:`~uavhitch.network.multimodal.build_multimodal_network`), which validates it.

OSM XML (:func:`read_osm_xml`): ways whose ``highway`` tag is a drivable class of
:data:`~uavhitch.network.roads.DEFAULT_SPEED_KPH` (and its ``_link``); one edge per
consecutive node pair, both ways unless ``oneway=yes/true/1`` (forward),
``oneway=-1/reverse`` (backward), or ``junction=roundabout`` / ``highway=motorway``
without ``oneway=no`` (forward). ``length`` is the great-circle distance (haversine,
R = 6 371 008.8 m); ``speed_kph`` is the numeric ``maxspeed`` (``mph`` converted) or
the class default. Coordinates are projected to the UTM zone of the data
(:mod:`uavhitch.network.projection`), kept as ``lon``/``lat`` too. The result is then
simplified like the bundled city (:func:`~uavhitch.network.roads.simplify_graph`)
unless ``simplify=False``.
"""

from __future__ import annotations

import bz2
import gzip
import io
import itertools
import logging
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import networkx as nx
import numpy as np

from uavhitch.errors import InvalidGraphError, InvalidInputError
from uavhitch.network.projection import utm_for
from uavhitch.network.roads import DEFAULT_SPEED_KPH, highway_class, simplify_graph

__all__ = ["read_graphml", "read_osm_xml", "sniff_graph_file", "write_road_graphml"]

logger = logging.getLogger(__name__)

_NUMERIC_NODE = ("x", "y", "lon", "lat", "street_count")
_NUMERIC_EDGE = ("length", "travel_time", "speed_kph")
_EARTH_RADIUS_M = 6371008.8
_INT = re.compile(r"-?\d+$")


def _coerce(value: object) -> object:
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def _open_maybe_compressed(path: Path) -> io.BufferedIOBase:
    """Open a file for reading bytes, decompressing bz2 or gzip (found by content)."""
    with open(path, "rb") as handle:
        head = handle.read(3)
    if head.startswith(b"BZh"):
        return bz2.open(path, "rb")
    if head.startswith(b"\x1f\x8b"):
        return gzip.open(path, "rb")
    return open(path, "rb")


def sniff_graph_file(path: str | Path) -> str | None:
    """``"osm"``, ``"graphml"`` or ``None``: what a (possibly compressed) XML file holds."""
    try:
        with _open_maybe_compressed(Path(path)) as handle:
            head = handle.read(4096)
    except (OSError, EOFError, ValueError):
        return None
    text = head.decode("utf-8", errors="replace")
    if re.search(r"<osm[\s>]", text):
        return "osm"
    if re.search(r"<graphml[\s>]", text):
        return "graphml"
    return None


def _duplicate_node_ids(path: Path) -> tuple[list[str], int]:
    """Node ids that a GraphML file defines more than once (first few, and the count)."""
    seen: set[str] = set()
    first: list[str] = []
    count = 0
    with _open_maybe_compressed(path) as handle:
        for _, element in ET.iterparse(handle, events=("end",)):
            tag = element.tag.rsplit("}", 1)[-1]
            if tag == "node":
                nid = element.get("id")
                if nid is not None:
                    if nid in seen:
                        count += 1
                        if len(first) < 3:
                            first.append(nid)
                    else:
                        seen.add(nid)
                element.clear()
    return first, count


def read_graphml(path: str | Path) -> nx.MultiDiGraph:
    """Read a GraphML road graph; numeric attributes stored as text become floats.

    Node ids that are all integers (OSMnx's OSM ids) become ``int``. The graph is
    returned as read (a MultiGraph stays undirected so that validation reports it).

    Raises
    ------
    InvalidGraphError
        If the file is not readable GraphML, or defines a node id more than once
        (the message names the first ones and the count).
    """
    path = Path(path)
    if not path.is_file():
        raise InvalidInputError(f"{path}: no such file")
    if sniff_graph_file(path) == "osm":
        raise InvalidGraphError(
            [
                f"{path}: is an OSM XML file, not GraphML; read it as OSM (--osm, or osm = ... "
                "in a scenario file)"
            ]
        )
    try:
        duplicates, n_dup = _duplicate_node_ids(path)
    except (ET.ParseError, OSError, EOFError, ValueError) as exc:
        raise InvalidGraphError([f"{path}: not a readable GraphML file ({exc})"]) from exc
    if duplicates:
        shown = ", ".join(repr(d) for d in duplicates[:3]) + (", ..." if n_dup > 3 else "")
        raise InvalidGraphError(
            [f"{path}: {n_dup} duplicate node id(s) (networkx would merge them silently): {shown}"]
        )
    try:
        with _open_maybe_compressed(path) as handle:
            graph = nx.read_graphml(handle, force_multigraph=True)
    except (
        ET.ParseError,
        nx.NetworkXError,
        ValueError,
        KeyError,
        TypeError,
        OSError,
        EOFError,
    ) as exc:
        raise InvalidGraphError([f"{path}: not a readable GraphML file ({exc})"]) from exc
    for _, data in graph.nodes(data=True):
        for key in _NUMERIC_NODE:
            if key in data:
                data[key] = _coerce(data[key])
    for *_, data in graph.edges(data=True):
        for key in _NUMERIC_EDGE:
            if key in data:
                data[key] = _coerce(data[key])
    if graph.number_of_nodes() and all(_INT.match(str(n)) for n in graph.nodes):
        graph = nx.relabel_nodes(graph, {n: int(n) for n in graph.nodes})
    graph.graph.setdefault("name", path.stem)
    return graph


def _haversine(lon1: float, lat1: float, lon2: float, lat2: float) -> float:
    p1, p2 = math.radians(lat1), math.radians(lat2)
    dp, dl = p2 - p1, math.radians(lon2 - lon1)
    h = math.sin(dp / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    return 2 * _EARTH_RADIUS_M * math.asin(math.sqrt(h))


def _maxspeed(text: str | None) -> float | None:
    if not text:
        return None
    match = re.match(r"\s*(\d+(?:\.\d+)?)\s*(mph)?", text)
    if not match:
        return None
    value = float(match.group(1)) * (1.609344 if match.group(2) else 1.0)
    return value if value > 0 else None


def read_osm_xml(path: str | Path, *, simplify: bool = True) -> nx.MultiDiGraph:
    """Build a drivable road graph from an OSM XML file (``.osm``, ``.osm.bz2``, ``.osm.gz``).

    See the module docstring for the rules. Ways naming nodes absent from the file
    are an error (the file was cut badly).

    Raises
    ------
    InvalidGraphError
        If the file is not OSM XML or has no drivable ways or misses way nodes.
    """
    path = Path(path)
    if not path.is_file():
        raise InvalidInputError(f"{path}: no such file")
    if sniff_graph_file(path) == "graphml":
        raise InvalidGraphError(
            [f"{path}: is a GraphML file, not OSM XML; read it as GraphML (--graphml)"]
        )
    try:
        with _open_maybe_compressed(path) as handle:
            root = ET.parse(handle).getroot()
    except ET.ParseError as exc:
        raise InvalidGraphError([f"{path}: not an OSM XML file ({exc})"]) from exc
    except (OSError, EOFError) as exc:
        raise InvalidGraphError([f"{path}: cannot read ({exc})"]) from exc
    if root.tag != "osm":
        raise InvalidGraphError([f"{path}: root element is <{root.tag}>, not <osm>"])
    coords: dict[int, tuple[float, float]] = {}
    problems: list[str] = []
    for node in root.iter("node"):
        try:
            coords[int(node.attrib["id"])] = (float(node.attrib["lon"]), float(node.attrib["lat"]))
        except (KeyError, ValueError):
            problems.append(f"node {node.attrib.get('id')!r} lacks a numeric id/lat/lon")
    segments: list[tuple[int, int, str, float]] = []
    missing: set[int] = set()
    for way in root.iter("way"):
        tags = {t.attrib.get("k"): t.attrib.get("v") for t in way.iter("tag")}
        klass = highway_class(tags.get("highway"))
        if klass is None:
            continue
        refs = [int(nd.attrib["ref"]) for nd in way.iter("nd")]
        missing.update(r for r in refs if r not in coords)
        oneway = (tags.get("oneway") or "").lower()
        directions: tuple[int, ...]
        if oneway in ("yes", "true", "1"):
            directions = (1,)
        elif oneway in ("-1", "reverse"):
            directions = (-1,)
        elif oneway != "no" and (tags.get("junction") == "roundabout" or klass == "motorway"):
            directions = (1,)
        else:
            directions = (1, -1)
        speed = _maxspeed(tags.get("maxspeed")) or DEFAULT_SPEED_KPH[klass]
        for a, b in itertools.pairwise(refs):
            if a == b:
                continue
            for direction in directions:
                u, v = (a, b) if direction == 1 else (b, a)
                segments.append((u, v, tags.get("highway") or klass, speed))
    if missing:
        problems.append(f"{len(missing)} way node(s) are not in the file: {sorted(missing)[:3]}")
    if not segments:
        problems.append(f"{path}: no drivable highway ways")
    if problems:
        raise InvalidGraphError(problems)
    used = sorted({n for u, v, *_ in segments for n in (u, v)})
    lon = np.array([coords[n][0] for n in used])
    lat = np.array([coords[n][1] for n in used])
    projection = utm_for(lon, lat)
    x, y = projection.forward(lon, lat)
    graph = nx.MultiDiGraph(crs=projection.epsg, name=path.stem)
    for i, n in enumerate(used):
        graph.add_node(n, x=float(x[i]), y=float(y[i]), lon=float(lon[i]), lat=float(lat[i]))
    for u, v, highway, speed in segments:
        length = _haversine(*coords[u], *coords[v])
        if length <= 0:
            continue  # two OSM nodes at the same place: no road segment
        graph.add_edge(
            u,
            v,
            length=length,
            highway=highway.removesuffix("_link") if highway_class(highway) else highway,
            speed_kph=speed,
            travel_time=length / (speed / 3.6),
        )
    logger.info("%s: %d nodes, %d edges before simplification", path, len(graph), graph.size())
    return simplify_graph(graph) if simplify else graph


def write_road_graphml(graph: nx.MultiDiGraph, path: str | Path) -> None:
    """Write a prepared road graph as GraphML that :func:`read_graphml` reads back the same.

    Only the attributes of the road-graph contract are written: node ``x``, ``y`` (and
    ``lon``, ``lat`` when every node has them), edge ``length``, ``travel_time`` and
    ``highway`` (its road class, or the text of the value), and the graph's ``crs``
    and ``name``. Written atomically.
    """
    from uavhitch._io import atomic_write

    out = nx.MultiDiGraph()
    for key in ("crs", "name"):
        if graph.graph.get(key) is not None:
            out.graph[key] = str(graph.graph[key])
    with_lonlat = all("lon" in d and "lat" in d for _, d in graph.nodes(data=True))
    for node, data in graph.nodes(data=True):
        position = {"x": float(data["x"]), "y": float(data["y"])}
        if with_lonlat:
            position.update(lon=float(data["lon"]), lat=float(data["lat"]))
        out.add_node(node, **position)
    for u, v, key, data in graph.edges(keys=True, data=True):
        attrs: dict[str, object] = {
            "length": float(data["length"]),
            "travel_time": float(data["travel_time"]),
        }
        if data.get("highway") is not None:
            value = data["highway"]
            attrs["highway"] = highway_class(value) or str(value)
        out.add_edge(u, v, key=key, **attrs)
    buffer = io.BytesIO()
    nx.write_graphml(out, buffer)
    atomic_write(path, buffer.getvalue())
