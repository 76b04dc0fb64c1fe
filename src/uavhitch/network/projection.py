"""Project lon/lat (WGS 84) to metres with numpy: Universal Transverse Mercator.

pyproj is not a dependency, so the forward and inverse transverse Mercator maps are
implemented here with the series of Snyder, *Map Projections — A Working Manual*
(USGS PP 1395, 1987), eqs. 8-9 to 8-25 (forward) and 8-17 to 8-25 inverse, on the
WGS 84 ellipsoid with the UTM conventions: scale k0 = 0.9996, false easting
500 000 m, false northing 10 000 000 m south of the equator. Within a zone (and a few
degrees beyond) the error is far below a metre, which is plenty for city networks.

The zone of a data set is taken from the mean longitude of its points, so a city is
projected into the zone a GIS would use (Coquimbo: zone 19 south, EPSG:32719).
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    import networkx as nx

from uavhitch import _libm
from uavhitch.errors import InvalidInputError

logger = logging.getLogger(__name__)

__all__ = [
    "CrsConversion",
    "UtmProjection",
    "normalize_crs",
    "parse_crs",
    "project_graph_to_metres",
    "projected_node_graph",
    "utm_for",
]

_A = 6378137.0  # WGS 84 semi-major axis (m)
_F = 1.0 / 298.257223563
_E2 = _F * (2.0 - _F)  # first eccentricity squared
_EP2 = _E2 / (1.0 - _E2)  # second eccentricity squared
_K0 = 0.9996


def _meridian_arc(phi: np.ndarray) -> np.ndarray:
    e2, e4, e6 = _E2, _E2**2, _E2**3
    return _A * (
        (1 - e2 / 4 - 3 * e4 / 64 - 5 * e6 / 256) * phi
        - (3 * e2 / 8 + 3 * e4 / 32 + 45 * e6 / 1024) * _libm.sin(2 * phi)
        + (15 * e4 / 256 + 45 * e6 / 1024) * _libm.sin(4 * phi)
        - (35 * e6 / 3072) * _libm.sin(6 * phi)
    )


@dataclass(frozen=True)
class UtmProjection:
    """One UTM zone: ``forward(lon, lat) -> (x, y)`` metres and ``inverse``.

    Examples
    --------
    >>> proj = UtmProjection(zone=19, south=True)
    >>> proj.epsg
    'EPSG:32719'
    >>> x, y = proj.forward([-69.0], [0.0])  # central meridian on the equator
    >>> round(float(x[0]), 3), round(float(y[0]), 3)
    (500000.0, 10000000.0)
    """

    zone: int
    south: bool

    def __post_init__(self) -> None:
        if not 1 <= self.zone <= 60:
            raise InvalidInputError(f"zone: UTM zone must be 1..60, got {self.zone}")

    @property
    def epsg(self) -> str:
        """The EPSG code of this zone, e.g. ``"EPSG:32719"``."""
        return f"EPSG:{(32700 if self.south else 32600) + self.zone}"

    @property
    def central_meridian(self) -> float:
        """Longitude of the zone's central meridian (degrees)."""
        return -183.0 + 6.0 * self.zone

    def forward(self, lon: ArrayLike, lat: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Project degrees to UTM metres (Snyder eqs. 8-9 to 8-15)."""
        lam = np.radians(np.asarray(lon, dtype=np.float64) - self.central_meridian)
        phi = np.radians(np.asarray(lat, dtype=np.float64))
        sin, cos, tan = _libm.sin(phi), _libm.cos(phi), _libm.tan(phi)
        n = _A / np.sqrt(1 - _E2 * sin * sin)
        t = tan * tan
        c = _EP2 * cos * cos
        a = cos * lam
        a2 = a * a
        a3, a4 = a2 * a, a2 * a2
        a5, a6 = a4 * a, a4 * a2
        m = _meridian_arc(phi)
        x = (
            _K0
            * n
            * (a + (1 - t + c) * a3 / 6 + (5 - 18 * t + t * t + 72 * c - 58 * _EP2) * a5 / 120)
        )
        y = _K0 * (
            m
            + n
            * tan
            * (
                a2 / 2
                + (5 - t + 9 * c + 4 * c * c) * a4 / 24
                + (61 - 58 * t + t * t + 600 * c - 330 * _EP2) * a6 / 720
            )
        )
        return x + 500000.0, y + (10000000.0 if self.south else 0.0)

    def inverse(self, x: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """UTM metres back to degrees (Snyder eqs. 8-17 to 8-25, 3-26)."""
        xx = np.asarray(x, dtype=np.float64) - 500000.0
        yy = np.asarray(y, dtype=np.float64) - (10000000.0 if self.south else 0.0)
        m = yy / _K0
        mu = m / (_A * (1 - _E2 / 4 - 3 * _E2**2 / 64 - 5 * _E2**3 / 256))
        e1 = (1 - math.sqrt(1 - _E2)) / (1 + math.sqrt(1 - _E2))
        phi1 = (
            mu
            + (3 * e1 / 2 - 27 * e1**3 / 32) * _libm.sin(2 * mu)
            + (21 * e1**2 / 16 - 55 * e1**4 / 32) * _libm.sin(4 * mu)
            + (151 * e1**3 / 96) * _libm.sin(6 * mu)
            + (1097 * e1**4 / 512) * _libm.sin(8 * mu)
        )
        sin, cos, tan = _libm.sin(phi1), _libm.cos(phi1), _libm.tan(phi1)
        c1 = _EP2 * cos * cos
        t1 = tan * tan
        n1 = _A / np.sqrt(1 - _E2 * sin * sin)
        r1 = _A * (1 - _E2) / _libm.pow15(1 - _E2 * sin * sin)
        d = xx / (n1 * _K0)
        d2 = d * d
        d3, d4 = d2 * d, d2 * d2
        d5, d6 = d4 * d, d4 * d2
        phi = phi1 - (n1 * tan / r1) * (
            d2 / 2
            - (5 + 3 * t1 + 10 * c1 - 4 * c1 * c1 - 9 * _EP2) * d4 / 24
            + (61 + 90 * t1 + 298 * c1 + 45 * t1 * t1 - 252 * _EP2 - 3 * c1 * c1) * d6 / 720
        )
        lam = (
            d
            - (1 + 2 * t1 + c1) * d3 / 6
            + (5 - 2 * c1 + 28 * t1 - 3 * c1 * c1 + 8 * _EP2 + 24 * t1 * t1) * d5 / 120
        ) / cos
        return np.degrees(lam) + self.central_meridian, np.degrees(phi)


def utm_for(lon: ArrayLike, lat: ArrayLike) -> UtmProjection:
    """The UTM zone of a set of points (from their mean longitude and latitude)."""
    lon_a = np.asarray(lon, dtype=np.float64)
    lat_a = np.asarray(lat, dtype=np.float64)
    if lon_a.size == 0:
        raise InvalidInputError("cannot choose a projection for zero points")
    mean_lon = float(np.mean(lon_a))
    zone = min(60, max(1, math.floor((mean_lon + 180.0) / 6.0) + 1))
    return UtmProjection(zone=zone, south=bool(np.mean(lat_a) < 0))


_EPSG_UTM = re.compile(r"epsg:(32[67])(\d\d)$")
_PROJ_UTM = re.compile(r"\+proj=utm\b")
_PROJ_ZONE = re.compile(r"\+zone=(\d+)")


def parse_crs(crs: object) -> UtmProjection | None:
    """Recognise a UTM CRS in metres (``"EPSG:327zz"``, ``"epsg:326zz"`` or a proj string).

    Returns ``None`` when the CRS is not a WGS 84 UTM zone in metres (then lon/lat
    input cannot be projected into the graph's frame).
    """
    if not isinstance(crs, str):
        return None
    text = normalize_crs(crs) or ""
    if _unit_factor(text) not in (None, 1.0):
        return None
    match = _EPSG_UTM.match(text)
    if match:
        return UtmProjection(zone=int(match.group(2)), south=match.group(1) == "327")
    if _PROJ_UTM.search(text):
        zone = _PROJ_ZONE.search(text)
        if zone:
            return UtmProjection(zone=int(zone.group(1)), south="+south" in text)
    return None


def projected_node_graph(node_id: np.ndarray, lon: np.ndarray, lat: np.ndarray) -> nx.MultiDiGraph:
    """An edgeless road graph of the given nodes, projected to their UTM zone.

    Each node gets ``x``, ``y`` (metres in the zone chosen by :func:`utm_for`) and keeps
    ``lon``, ``lat``; the graph's ``crs`` is the zone's EPSG code.
    """
    import networkx as nx

    projection = utm_for(lon, lat)
    x, y = projection.forward(lon, lat)
    graph = nx.MultiDiGraph(crs=projection.epsg)
    for i, node in enumerate(node_id.tolist()):
        graph.add_node(
            int(node), x=float(x[i]), y=float(y[i]), lon=float(lon[i]), lat=float(lat[i])
        )
    return graph


# ------------------------------------------------------------------ graphs in any CRS

_INIT = re.compile(r"""[{]\s*['"]init['"]\s*:\s*['"]([^'"]+)['"]""")
_GEOGRAPHIC = {
    "epsg:4326",
    "epsg:4269",  # NAD83: within a metre of WGS 84 for city graphs
    "epsg:4258",  # ETRS89: likewise
    "wgs84",
    "crs84",
    "ogc:crs84",
    "urn:ogc:def:crs:ogc:1.3:crs84",
    "urn:ogc:def:crs:epsg::4326",
}
_WEB_MERCATOR = {"epsg:3857", "epsg:900913", "epsg:3785", "epsg:102100", "esri:102100"}
_UNITS = {"m": 1.0, "km": 1000.0, "ft": 0.3048, "us-ft": 1200.0 / 3937.0, "yd": 0.9144}


def normalize_crs(crs: object) -> str | None:
    """A graph ``crs`` attribute as lower-case text, old OSMnx forms unwrapped.

    ``{'init': 'epsg:4326'}`` (OSMnx before 1.0, pyproj 1) and ``+init=epsg:4326``
    become ``epsg:4326``; ``None`` or an empty value gives ``None``.

    Examples
    --------
    >>> normalize_crs("{'init': 'epsg:4326'}")
    'epsg:4326'
    >>> normalize_crs({"init": "EPSG:32652"})
    'epsg:32652'
    """
    if crs is None:
        return None
    if isinstance(crs, dict):
        crs = crs.get("init", " ".join(f"+{k}={v}" for k, v in crs.items()))
    text = str(crs).strip()
    match = _INIT.match(text)
    if match:
        text = match.group(1)
    text = text.strip().lower()
    if text.startswith("+init="):
        text = text.split()[0].removeprefix("+init=")
    return text or None


def _unit_factor(text: str) -> float | None:
    """Metres per unit named in a proj string (``None`` if it names none)."""
    to_meter = re.search(r"\+to_meter=([0-9.eE+-]+)", text)
    if to_meter:
        return float(to_meter.group(1))
    units = re.search(r"\+units=([a-z-]+)", text)
    if units:
        return _UNITS.get(units.group(1), math.nan)
    return None


def _is_geographic(text: str) -> bool:
    return text in _GEOGRAPHIC or "+proj=longlat" in text or "+proj=latlong" in text


def _is_web_mercator(text: str) -> bool:
    if text in _WEB_MERCATOR or "pseudo-mercator" in text or "pseudo_mercator" in text:
        return True
    return "+proj=merc" in text and "+a=6378137" in text and "+b=6378137" in text


@dataclass(frozen=True)
class CrsConversion:
    """How :func:`project_graph_to_metres` converted a graph's coordinates."""

    source: str | None  # the graph's crs as given (None: no crs attribute)
    target: str  # EPSG code of the UTM zone now used
    method: str  # "lon/lat", "utm units", "web mercator", "pyproj"

    def describe(self) -> str:
        """One sentence for logs and summaries."""
        source = self.source or "no crs (coordinates look like lon/lat)"
        return f"coordinates in {source} converted to {self.target} metres ({self.method})"


def _degree_like(graph: nx.MultiDiGraph) -> bool:
    """No crs, x/y within degree ranges, and edge lengths >1000 times the x/y distances."""
    xs, ys, ratios = [], [], []
    for _, data in graph.nodes(data=True):
        x, y = data.get("x"), data.get("y")
        if not isinstance(x, int | float) or not isinstance(y, int | float):
            return False
        xs.append(float(x))
        ys.append(float(y))
    if not xs or max(map(abs, xs)) > 180 or max(map(abs, ys)) > 90:
        return False
    for u, v, data in graph.edges(data=True):
        length = data.get("length")
        if not isinstance(length, int | float) or length <= 0:
            continue
        a, b = graph.nodes[u], graph.nodes[v]
        d = math.hypot(float(a["x"]) - float(b["x"]), float(a["y"]) - float(b["y"]))
        if d > 0:
            ratios.append(float(length) / d)
    return bool(ratios) and float(np.median(ratios)) > 1000.0


#: Median edge length / straight x-y distance of a graph in metres: >= 1 (roads bend),
#: rarely above 1.25 for city graphs; a graph in feet gives about 0.3.
_METRIC_RATIO = (0.97, 1.25)


def _length_ratio(graph: nx.MultiDiGraph) -> float | None:
    """Median of edge ``length`` over the straight x/y distance of its ends."""
    ratios = []
    for u, v, data in graph.edges(data=True):
        length = data.get("length")
        try:
            length = float(length)
            a, b = graph.nodes[u], graph.nodes[v]
            d = math.hypot(float(a["x"]) - float(b["x"]), float(a["y"]) - float(b["y"]))
        except (TypeError, ValueError, KeyError):
            continue
        if d > 0 and math.isfinite(length) and length > 0:
            ratios.append(length / d)
    return float(np.median(ratios)) if ratios else None


def _node_arrays(graph: nx.MultiDiGraph) -> tuple[list, np.ndarray, np.ndarray] | None:
    nodes = list(graph.nodes)
    try:
        x = np.array([float(graph.nodes[n]["x"]) for n in nodes], dtype=np.float64)
        y = np.array([float(graph.nodes[n]["y"]) for n in nodes], dtype=np.float64)
    except (KeyError, TypeError, ValueError):
        return None  # validation reports missing or non-numeric coordinates
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        return None
    return nodes, x, y


def _pyproj_to_lonlat(text: str, crs: object, x: np.ndarray, y: np.ndarray) -> tuple:
    from uavhitch.errors import InvalidGraphError

    try:
        import pyproj
    except ImportError:
        raise InvalidGraphError(
            [
                f"graph crs {crs!r} is not lon/lat, UTM or Web Mercator, which uavhitch "
                "converts itself, and its x/y distances do not match the edge lengths in "
                "metres; install pyproj (pip install 'uavhitch[crs]') to convert it, or "
                "project the graph to UTM first (osmnx.project_graph(G))"
            ]
        ) from None
    try:
        source = pyproj.CRS.from_user_input(text if text.startswith(("epsg:", "esri:")) else crs)
    except pyproj.exceptions.CRSError as exc:
        raise InvalidGraphError([f"graph crs {crs!r} is not a known CRS ({exc})"]) from exc
    transformer = pyproj.Transformer.from_crs(source, "EPSG:4326", always_xy=True)
    lon, lat = transformer.transform(x, y)
    return source, np.asarray(lon, dtype=np.float64), np.asarray(lat, dtype=np.float64)


def project_graph_to_metres(graph: nx.MultiDiGraph) -> tuple[nx.MultiDiGraph, CrsConversion | None]:
    """Put a road graph's node ``x``/``y`` in UTM metres, whatever CRS it came in.

    * lon/lat (``crs`` EPSG:4326 in any spelling, including OSMnx's old
      ``{'init': 'epsg:4326'}``; or no ``crs`` and degree-like coordinates whose edge
      lengths are >1000 times the coordinate distances): projected to the local UTM
      zone (:func:`utm_for`) by uavhitch itself;
    * UTM in feet or another unit (``+units=us-ft``): scaled to metres;
    * Web Mercator (EPSG:3857; not true to scale: its distances are 1/cos(latitude)
      too long): inverted (spherical Mercator) and projected to UTM;
    * any other CRS: with pyproj installed, transformed to lon/lat and then to UTM;
      without it, :class:`~uavhitch.errors.InvalidGraphError` names the CRS and the fix.

    UTM in metres and graphs without ``crs`` with metre-like coordinates are
    returned as they are. Node ``lon``/``lat`` are set (kept when already given).
    Edge ``length`` is not touched: OSMnx stores it in metres in every CRS.

    Returns
    -------
    graph, conversion
        The graph (a copy when converted) and what was done (``None``: nothing).
    """
    raw = graph.graph.get("crs")
    text = normalize_crs(raw)
    if text is not None and parse_crs(text) is not None:
        return graph, None
    arrays = _node_arrays(graph)
    if arrays is None:
        return graph, None
    nodes, x, y = arrays
    if text is None:
        if not _degree_like(graph):
            return graph, None
        method, lon, lat = "lon/lat", x, y
    elif _is_geographic(text):
        method, lon, lat = "lon/lat", x, y
    elif "+proj=utm" in text or re.match(r"epsg:32[67]\d\d$", text):
        factor = _unit_factor(text)
        zone = parse_crs(re.sub(r"\+(units|to_meter)=\S+", "+units=m", text))
        if zone is None or factor is None or not math.isfinite(factor):
            from uavhitch.errors import InvalidGraphError

            raise InvalidGraphError(
                [f"graph crs {raw!r}: a UTM zone in unknown units; give it in metres"]
            )
        xm, ym = x * factor, y * factor  # false easting/northing scale with the unit
        lon, lat = zone.inverse(xm, ym)
        method = "utm units"
    elif _is_web_mercator(text):
        lon = np.degrees(x / _A)
        lat = np.degrees(_libm.arctan(_libm.sinh(y / _A)))
        method = "web mercator"
    else:
        try:
            import pyproj  # noqa: F401
        except ImportError:
            ratio = _length_ratio(graph)
            if ratio is not None and _METRIC_RATIO[0] <= ratio <= _METRIC_RATIO[1]:
                logger.warning(
                    "graph crs %r is not converted (pyproj is not installed); its x/y "
                    "distances match the edge lengths (median length/distance %.2f), so "
                    "they are used as metres; lon/lat inputs (GTFS stops, addresses) "
                    "cannot be placed on it",
                    raw,
                    ratio,
                )
                return graph, None
        _, lon, lat = _pyproj_to_lonlat(text, raw, x, y)
        method = "pyproj"
    if np.any(np.abs(lon) > 180) or np.any(np.abs(lat) > 90):
        from uavhitch.errors import InvalidGraphError

        raise InvalidGraphError(
            [f"graph crs {raw!r}: node coordinates are not lon/lat degrees in that CRS"]
        )
    projection = utm_for(lon, lat)
    ux, uy = projection.forward(lon, lat)
    result = graph.copy()
    for i, node in enumerate(nodes):
        data = result.nodes[node]
        data["x"], data["y"] = float(ux[i]), float(uy[i])
        data.setdefault("lon", float(lon[i]))
        data.setdefault("lat", float(lat[i]))
    result.graph["crs"] = projection.epsg
    result.graph["crs_input"] = str(raw) if raw is not None else None
    conversion = CrsConversion(
        source=None if raw is None else str(raw), target=projection.epsg, method=method
    )
    return result, conversion
