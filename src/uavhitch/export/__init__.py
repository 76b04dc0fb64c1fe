"""Plans out to GIS tools: GeoJSON, kepler.gl trips, CSV, GeoPackage, GeoParquet.

Every export reads the plan's own geometry (its ``crs``, the nodes' lon/lat, the
``road`` network and the rides' road paths, :mod:`uavhitch.geometry`), so it needs
nothing else; times are the plan's seconds and ISO 8601 times from a calendar start
(``start``, default :data:`DEFAULT_START`: a plan has no date of its own).

==========  ==================================================================  =========
format      what                                                                needs
==========  ==================================================================  =========
geojson     RFC 7946 FeatureCollection in WGS 84: one Feature per leg (fly,      nothing
            ride, hold) with uav, subtask, package, kind, route, depart/arrive
            (s and ISO), then depots, packages (status, reason), interchanges
            and routes; rides follow the road
kepler      kepler.gl Trip layer: one LineString per UAV whose coordinates are   nothing
            ``[lon, lat, 0, unix_time]`` (the documented Trip-layer GeoJSON)
csv         one row per leg: the GeoJSON properties, the endpoints' lon/lat and   nothing
            the leg's geometry as WKT
gpkg        GeoPackage with layers ``legs`` (lines), ``holds`` (points),          ``[gis]``
            ``depots``, ``packages``, ``interchanges``, ``routes`` (EPSG:4326)
parquet     GeoParquet 1.1 (WKB geometry, lon/lat), every feature in one table    ``[gis]``
==========  ==================================================================  =========

``[gis]`` is the optional extra ``pip install 'uavhitch[gis]'`` (pyogrio, pyarrow,
shapely).
"""

from __future__ import annotations

import csv
import datetime as dt
import io
import json
import logging
import math
from pathlib import Path
from typing import Any

from uavhitch._io import atomic_write
from uavhitch.errors import DataUnavailableError, InvalidInputError
from uavhitch.export._features import (
    DEFAULT_START,
    STATES,
    Located,
    Track,
    leg_rows,
    locate,
    parse_start,
    plan_features,
    uav_tracks,
)
from uavhitch.plan import Plan

__all__ = [
    "DEFAULT_START",
    "FORMATS",
    "STATES",
    "Track",
    "export_plan",
    "geojson",
    "kepler_trips",
    "leg_csv",
    "parse_start",
    "uav_tracks",
]

logger = logging.getLogger(__name__)

#: Export formats and the file suffix each writes by default.
FORMATS = {
    "geojson": ".geojson",
    "kepler": ".kepler.geojson",
    "csv": ".csv",
    "gpkg": ".gpkg",
    "parquet": ".parquet",
}

_GIS_HINT = "install the optional GIS extra: pip install 'uavhitch[gis]'"


def _dumps(obj: Any) -> str:
    return json.dumps(obj, allow_nan=False, separators=(",", ":")) + "\n"


def _bbox(features: list[dict[str, Any]]) -> list[float]:
    lon: list[float] = []
    lat: list[float] = []
    for f in features:
        g = f["geometry"]
        coords = [g["coordinates"]] if g["type"] == "Point" else g["coordinates"]
        lon.extend(c[0] for c in coords)
        lat.extend(c[1] for c in coords)
    return [min(lon), min(lat), max(lon), max(lat)] if lon else []


def geojson(
    plan: Plan, *, start: str | dt.datetime | None = None, crs: str | None = None
) -> dict[str, Any]:
    """The plan as an RFC 7946 FeatureCollection (WGS 84 lon/lat; see the module table)."""
    t0 = parse_start(start)
    features = plan_features(plan, locate(plan, crs=crs), t0)
    out: dict[str, Any] = {"type": "FeatureCollection"}
    box = _bbox(features)
    if box:
        out["bbox"] = box
    out["properties"] = {
        "planner": plan.planner,
        "start": t0.isoformat(),
        "source_crs": plan.crs or crs,
        "makespan": plan.makespan,
    }
    out["features"] = features
    return out


def kepler_trips(
    plan: Plan, *, start: str | dt.datetime | None = None, crs: str | None = None
) -> dict[str, Any]:
    """kepler.gl Trip-layer GeoJSON: one LineString per UAV, ``[lon, lat, 0, unix_s]``.

    Timestamps are unix seconds with at most three decimals (kepler.gl recognises
    10-digit unix seconds with up to 3 decimals as a time). Rides follow their road
    path, each road node reached at the time its share of the ride's road travel time
    says; waits and holds are a vertex repeated at a later time.
    """
    t0 = parse_start(start)
    loc = locate(plan, crs=crs)
    base = t0.timestamp()
    features = []
    for track in uav_tracks(plan, loc):
        if track.t.size < 2 or track.lon is None or track.lat is None:
            continue
        coords = [
            [lon, lat, 0, round(base + t, 3)]
            for lon, lat, t in zip(
                track.lon.tolist(), track.lat.tolist(), track.t.tolist(), strict=True
            )
        ]
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "LineString", "coordinates": coords},
                "properties": {
                    "uav": track.uav,
                    "start_time": t0.isoformat(),
                    "end_s": float(track.t[-1]),
                },
            }
        )
    return {"type": "FeatureCollection", "features": features}


def _wkt(geometry: dict[str, Any]) -> str:
    if geometry["type"] == "Point":
        lon, lat = geometry["coordinates"]
        return f"POINT ({lon!r} {lat!r})"
    return "LINESTRING (" + ", ".join(f"{c[0]!r} {c[1]!r}" for c in geometry["coordinates"]) + ")"


def leg_csv(plan: Plan, *, start: str | dt.datetime | None = None, crs: str | None = None) -> str:
    """One CSV row per leg: the leg's properties, endpoints' lon/lat and WKT geometry."""
    t0 = parse_start(start)
    loc = locate(plan, crs=crs)
    legs = [f for f in plan_features(plan, loc, t0) if f["properties"]["feature"] == "leg"]
    rows = leg_rows(plan, t0)
    columns = [*rows[0].keys()] if rows else list(_EMPTY_COLUMNS)
    columns += ["from_lon", "from_lat", "to_lon", "to_lat", "wkt"]
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row, feat in zip(rows, legs, strict=True):
        a, b = loc.node[row["from"]], loc.node[row["to"]]
        values = [*row.values(), a[0], a[1], b[0], b[1], _wkt(feat["geometry"])]
        writer.writerow(
            ["" if v is None else (repr(v) if isinstance(v, float) else v) for v in values]
        )
    return buf.getvalue()


_EMPTY_COLUMNS = (
    "uav",
    "subtask",
    "leg",
    "package",
    "kind",
    "route",
    "from",
    "to",
    "board",
    "depart",
    "arrive",
    "board_time",
    "depart_time",
    "arrive_time",
)


def _gis_modules() -> tuple[Any, Any, Any]:
    try:
        import pyarrow
        import pyogrio
        import shapely
    except ImportError as exc:
        raise DataUnavailableError(f"this export needs {exc.name}; {_GIS_HINT}") from None
    return pyogrio, pyarrow, shapely


def _to_shapes(shapely: Any, features: list[dict[str, Any]]) -> Any:
    import numpy as np

    shapes = []
    for f in features:
        g = f["geometry"]
        if g["type"] == "Point":
            shapes.append(shapely.points(g["coordinates"]))
        else:
            shapes.append(shapely.linestrings(g["coordinates"]))
    return np.array(shapes, dtype=object)


#: Layers of the GeoPackage: name -> (feature kinds, geometry type).
_LAYERS = {
    "legs": (("leg",), "LineString", ("fly", "ride")),
    "holds": (("leg",), "Point", ("hold",)),
    "depots": (("depot",), "Point", None),
    "packages": (("package",), "Point", None),
    "interchanges": (("interchange",), "Point", None),
    "routes": (("route",), "LineString", None),
}


def _columns(features: list[dict[str, Any]]) -> tuple[list[str], list[Any]]:
    """Field names and numpy arrays of the union of the features' properties."""
    import numpy as np

    names: list[str] = []
    for f in features:
        for key in f["properties"]:
            if key not in names:
                names.append(key)
    arrays = []
    for key in names:
        values = [f["properties"].get(key) for f in features]
        present = [v for v in values if v is not None]
        if present and all(isinstance(v, bool) for v in present):
            arrays.append(np.array([bool(v) if v is not None else False for v in values]))
        elif present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
            if len(present) == len(values):
                arrays.append(np.array(values, dtype=np.int64))
            else:
                arrays.append(np.array([math.nan if v is None else v for v in values], dtype=float))
        elif present and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in present
        ):
            arrays.append(
                np.array([math.nan if v is None else float(v) for v in values], dtype=float)
            )
        else:
            arrays.append(np.array([None if v is None else str(v) for v in values], dtype=object))
    return names, arrays


def write_gpkg(
    plan: Plan, path: str | Path, *, start: str | dt.datetime | None = None, crs: str | None = None
) -> None:
    """Write a GeoPackage (layers in :data:`_LAYERS`, EPSG:4326) through pyogrio."""
    pyogrio, _, shapely = _gis_modules()
    from pyogrio import raw

    features = geojson(plan, start=start, crs=crs)["features"]
    target = Path(path)
    tmp = target.with_name(f".{target.name}.{id(features)}.tmp.gpkg")
    try:
        first = True
        for layer, (kinds, gtype, leg_kinds) in _LAYERS.items():
            chosen = [
                f
                for f in features
                if f["properties"]["feature"] in kinds
                and (leg_kinds is None or f["properties"]["kind"] in leg_kinds)
            ]
            if not chosen:
                continue
            names, arrays = _columns(chosen)
            raw.write(
                str(tmp),
                geometry=shapely.to_wkb(_to_shapes(shapely, chosen)),
                field_data=arrays,
                fields=names,
                layer=layer,
                driver="GPKG",
                geometry_type=gtype,
                crs="EPSG:4326",
                append=not first,
            )
            first = False
        if first:
            raise InvalidInputError("the plan has no features to write")
        tmp.replace(target)
    finally:
        tmp.unlink(missing_ok=True)
    del pyogrio


def write_parquet(
    plan: Plan, path: str | Path, *, start: str | dt.datetime | None = None, crs: str | None = None
) -> None:
    """Write GeoParquet 1.1 (one table of every feature, WKB in lon/lat) with pyarrow."""
    _, pa, shapely = _gis_modules()
    import pyarrow.parquet as pq

    features = geojson(plan, start=start, crs=crs)["features"]
    names, arrays = _columns(features)
    shapes = _to_shapes(shapely, features)
    columns = {
        name: pa.array(list(arr)) if arr.dtype == object else pa.array(arr)
        for name, arr in zip(names, arrays, strict=True)
    }
    columns["geometry"] = pa.array(shapely.to_wkb(shapes).tolist(), type=pa.binary())
    table = pa.table(columns)
    kinds = sorted({f["geometry"]["type"] for f in features})
    geo = {
        "version": "1.1.0",
        "primary_column": "geometry",
        "columns": {
            "geometry": {
                "encoding": "WKB",
                "geometry_types": kinds,
                "bbox": _bbox(features),
                # no "crs": GeoParquet's default, OGC:CRS84 (WGS 84 lon/lat)
            }
        },
    }
    metadata = dict(table.schema.metadata or {})
    metadata[b"geo"] = json.dumps(geo).encode()
    table = table.replace_schema_metadata(metadata)
    buf = pa.BufferOutputStream()
    pq.write_table(table, buf)
    atomic_write(path, buf.getvalue().to_pybytes())


def export_plan(
    plan: Plan,
    fmt: str,
    path: str | Path,
    *,
    start: str | dt.datetime | None = None,
    crs: str | None = None,
) -> Path:
    """Write ``plan`` in format ``fmt`` (a key of :data:`FORMATS`) to ``path``, atomically.

    Raises
    ------
    InvalidInputError
        An unknown format, a bad ``start``, or a plan without lon/lat and no ``crs``.
    DataUnavailableError
        ``gpkg`` or ``parquet`` without the ``[gis]`` extra.
    """
    if fmt not in FORMATS:
        raise InvalidInputError(
            f"unknown export format {fmt!r}; choose one of {', '.join(FORMATS)}"
        )
    target = Path(path)
    if fmt == "geojson":
        atomic_write(target, _dumps(geojson(plan, start=start, crs=crs)))
    elif fmt == "kepler":
        atomic_write(target, _dumps(kepler_trips(plan, start=start, crs=crs)))
    elif fmt == "csv":
        atomic_write(target, leg_csv(plan, start=start, crs=crs))
    elif fmt == "gpkg":
        write_gpkg(plan, target, start=start, crs=crs)
    else:
        write_parquet(plan, target, start=start, crs=crs)
    logger.info("exported %s to %s", fmt, target)
    return target


__all__ += ["Located", "write_gpkg", "write_parquet"]
