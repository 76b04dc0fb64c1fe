"""Read AequilibraE's Coquimbo – La Serena reference project without AequilibraE.

The ``aequilibrae`` wheel ships ``aequilibrae/reference_files/coquimbo.zip``: a
SQLite/SpatiaLite project database (``project_database.sqlite``) with the road links
and nodes taken from OpenStreetMap, and a real GTFS bus feed (``gtfs_coquimbo.zip``).
This module reads both with the standard library only (``zipfile``, ``sqlite3``), so
that neither ``aequilibrae`` nor SpatiaLite is needed: node geometry is a SpatiaLite
point blob, decoded by hand in :func:`decode_spatialite_point`.

Data: © OpenStreetMap contributors (ODbL), packaged by AequilibraE (MIT).
"""

from __future__ import annotations

import hashlib
import importlib.util
import sqlite3
import struct
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uavhitch.errors import DataUnavailableError, InvalidInputError

__all__ = [
    "CoquimboRaw",
    "decode_spatialite_point",
    "file_sha256",
    "find_coquimbo_zip",
    "read_coquimbo",
]

_INSTALL_HINT = (
    "the full Coquimbo network is built from AequilibraE's reference data; install it "
    "with `pip install --no-deps aequilibrae` (only its data file "
    "aequilibrae/reference_files/coquimbo.zip is read; aequilibrae is never imported)"
)


def find_coquimbo_zip() -> Path:
    """Locate ``aequilibrae/reference_files/coquimbo.zip`` without importing aequilibrae.

    Raises
    ------
    DataUnavailableError
        When aequilibrae is not installed or the file is missing; the message says
        exactly what to install.
    """
    spec = importlib.util.find_spec("aequilibrae")
    if spec is None or not spec.submodule_search_locations:
        raise DataUnavailableError(_INSTALL_HINT)
    for location in spec.submodule_search_locations:
        path = Path(location) / "reference_files" / "coquimbo.zip"
        if path.is_file():
            return path
    raise DataUnavailableError(
        f"aequilibrae is installed but coquimbo.zip is missing; {_INSTALL_HINT}"
    )


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file (cache key of processed data)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def decode_spatialite_point(blob: bytes) -> tuple[float, float]:
    """Decode a SpatiaLite POINT geometry blob into ``(x, y)`` (lon, lat for SRID 4326).

    Layout (SpatiaLite "BLOB-Geometry"): byte 0 = 0x00 start; byte 1 = endianness
    (0x01 little, 0x00 big); int32 SRID; four float64 MBR values; byte 0x7C;
    int32 class (1 = POINT); float64 x, float64 y; byte 0xFE end.

    Raises
    ------
    InvalidInputError
        If the blob is not a SpatiaLite point.
    """
    if len(blob) < 60 or blob[0] != 0x00 or blob[38] != 0x7C or blob[-1] != 0xFE:
        raise InvalidInputError("not a SpatiaLite geometry blob")
    if blob[1] == 0x01:
        order = "<"
    elif blob[1] == 0x00:
        order = ">"
    else:
        raise InvalidInputError(f"SpatiaLite blob has an unknown byte order flag {blob[1]}")
    (geometry_class,) = struct.unpack_from(order + "i", blob, 39)
    if geometry_class != 1:
        raise InvalidInputError(
            f"SpatiaLite blob is geometry class {geometry_class}, not POINT (1)"
        )
    x, y = struct.unpack_from(order + "dd", blob, 43)
    return float(x), float(y)


@dataclass(frozen=True)
class CoquimboRaw:
    """The raw tables read from coquimbo.zip (arrays aligned by row)."""

    node_id: np.ndarray  # (n,) int64
    node_lon: np.ndarray  # (n,) float64
    node_lat: np.ndarray  # (n,) float64
    link_a: np.ndarray  # (m,) int64
    link_b: np.ndarray  # (m,) int64
    link_direction: np.ndarray  # (m,) int64: 0 both ways, 1 a->b, -1 b->a
    link_length: np.ndarray  # (m,) float64 metres
    link_type: tuple[str, ...]  # (m,) OSM highway class
    link_modes: tuple[str, ...]  # (m,) aequilibrae mode letters ("c" = car)
    link_speed_ab: np.ndarray  # (m,) float64 km/h, NaN where missing
    link_speed_ba: np.ndarray  # (m,) float64 km/h, NaN where missing
    gtfs_zip: bytes  # the embedded GTFS feed (a zip file's bytes)


def read_coquimbo(path: Path) -> CoquimboRaw:
    """Read nodes, links and the GTFS feed of coquimbo.zip with the standard library.

    Parameters
    ----------
    path
        The ``coquimbo.zip`` file (see :func:`find_coquimbo_zip`).
    """
    try:
        with zipfile.ZipFile(path) as archive:
            database = archive.read("project_database.sqlite")
            gtfs = archive.read("gtfs_coquimbo.zip")
    except (KeyError, zipfile.BadZipFile) as exc:
        raise InvalidInputError(f"{path} is not AequilibraE's coquimbo.zip: {exc}") from exc
    connection = sqlite3.connect(":memory:")
    try:
        connection.deserialize(database)
        nodes = connection.execute(
            "SELECT node_id, geometry FROM nodes ORDER BY node_id"
        ).fetchall()
        links = connection.execute(
            "SELECT a_node, b_node, direction, distance, link_type, modes, speed_ab, speed_ba "
            "FROM links ORDER BY link_id"
        ).fetchall()
    finally:
        connection.close()
    coordinates = np.array([decode_spatialite_point(blob) for _, blob in nodes], dtype=np.float64)

    def speeds(column: int) -> np.ndarray:
        return np.array(
            [np.nan if row[column] is None else float(row[column]) for row in links],
            dtype=np.float64,
        )

    return CoquimboRaw(
        node_id=np.array([row[0] for row in nodes], dtype=np.int64),
        node_lon=coordinates[:, 0].copy(),
        node_lat=coordinates[:, 1].copy(),
        link_a=np.array([row[0] for row in links], dtype=np.int64),
        link_b=np.array([row[1] for row in links], dtype=np.int64),
        link_direction=np.array([row[2] for row in links], dtype=np.int64),
        link_length=np.array([float(row[3]) for row in links], dtype=np.float64),
        link_type=tuple(str(row[4]) for row in links),
        link_modes=tuple(str(row[5]) for row in links),
        link_speed_ab=speeds(6),
        link_speed_ba=speeds(7),
        gtfs_zip=gtfs,
    )
