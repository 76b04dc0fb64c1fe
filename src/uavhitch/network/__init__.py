"""The multimodal traffic network: road graphs, interchanges, interchange routes.

Public API (see each module):

- :func:`load_city` — bundled real cities offline (``"coquimbo"``, ``"helsinki"``;
  ``"coquimbo-full"`` needs AequilibraE's data).
- :func:`read_graphml`, :func:`read_osm_xml` — users' own road graphs (any CRS:
  :func:`project_graph_to_metres`).
- :func:`read_gtfs` — users' own transit feeds; :mod:`~uavhitch.network.timetable`
  (:func:`expected_wait`, :func:`next_departure`) — waiting for scheduled vehicles.
- :func:`validate_road_graph`, :func:`prepare_road_graph` — the road-graph contract.
- :func:`select_interchanges` — interchange points spread over the city.
- :class:`Route` — an interchange route with the paper's ride-edge semantics.
- :class:`MultimodalNetwork`, :func:`build_multimodal_network` — the network G_T.
"""

from uavhitch.network.cities import CITIES, City, cache_dir, load_city
from uavhitch.network.gtfs import (
    BusPattern,
    GtfsFeed,
    GtfsReport,
    read_gtfs,
    read_gtfs_patterns,
)
from uavhitch.network.interchanges import FLOW_VEH_PER_HOUR, select_interchanges
from uavhitch.network.multimodal import (
    MultimodalNetwork,
    TransitReport,
    build_multimodal_network,
    road_csr,
)
from uavhitch.network.projection import (
    UtmProjection,
    parse_crs,
    project_graph_to_metres,
    utm_for,
)
from uavhitch.network.readers import read_graphml, read_osm_xml
from uavhitch.network.roads import (
    DEFAULT_SPEED_KPH,
    RoadGraphReport,
    prepare_road_graph,
    simplify_graph,
    validate_road_graph,
)
from uavhitch.network.routes import Route
from uavhitch.network.timetable import expected_wait, next_departure

__all__ = [
    "CITIES",
    "DEFAULT_SPEED_KPH",
    "FLOW_VEH_PER_HOUR",
    "BusPattern",
    "City",
    "GtfsFeed",
    "GtfsReport",
    "MultimodalNetwork",
    "RoadGraphReport",
    "Route",
    "TransitReport",
    "UtmProjection",
    "build_multimodal_network",
    "cache_dir",
    "expected_wait",
    "load_city",
    "next_departure",
    "parse_crs",
    "prepare_road_graph",
    "project_graph_to_metres",
    "read_graphml",
    "read_gtfs",
    "read_gtfs_patterns",
    "read_osm_xml",
    "road_csr",
    "select_interchanges",
    "simplify_graph",
    "utm_for",
    "validate_road_graph",
]
