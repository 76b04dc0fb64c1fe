"""Bus routes from a GTFS feed (standard library ``csv`` + ``zipfile``).

A GTFS route runs many trips; trips that visit the same stops in the same order form
a *pattern*. For every (route, direction) the most frequent pattern is kept (ties: the
one with more stops, then the lexicographically least stop sequence), with the median
over its trips of each stop's scheduled time after the first stop.
"""

from __future__ import annotations

import csv
import io
import zipfile
from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uavhitch.errors import InvalidInputError

__all__ = ["BusPattern", "read_gtfs_patterns"]


@dataclass(frozen=True)
class BusPattern:
    """The main stop pattern of one GTFS route in one direction."""

    route_id: str
    short_name: str
    direction: int
    stop_ids: tuple[str, ...]
    stop_names: tuple[str, ...]
    lon: tuple[float, ...]
    lat: tuple[float, ...]
    scheduled_s: tuple[float, ...]  # median scheduled time after the first stop (s)
    n_trips: int

    def __post_init__(self) -> None:
        n = len(self.stop_ids)
        if n < 2:
            raise InvalidInputError(f"bus pattern {self.route_id}/{self.direction} has < 2 stops")
        for name in ("stop_names", "lon", "lat", "scheduled_s"):
            if len(getattr(self, name)) != n:
                raise InvalidInputError(f"bus pattern {name} has length != {n} stops")

    @property
    def id(self) -> str:
        """Route id used in networks: ``"bus-<short name>-<direction>"``."""
        return f"bus-{self.short_name or self.route_id}-{self.direction}"

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready dict (see :meth:`from_dict`)."""
        return {
            "route_id": self.route_id,
            "short_name": self.short_name,
            "direction": self.direction,
            "stop_ids": list(self.stop_ids),
            "stop_names": list(self.stop_names),
            "lon": list(self.lon),
            "lat": list(self.lat),
            "scheduled_s": list(self.scheduled_s),
            "n_trips": self.n_trips,
        }

    @classmethod
    def from_dict(cls, data: dict) -> BusPattern:
        """Inverse of :meth:`to_dict`."""
        return cls(
            route_id=str(data["route_id"]),
            short_name=str(data["short_name"]),
            direction=int(data["direction"]),
            stop_ids=tuple(str(s) for s in data["stop_ids"]),
            stop_names=tuple(str(s) for s in data["stop_names"]),
            lon=tuple(float(v) for v in data["lon"]),
            lat=tuple(float(v) for v in data["lat"]),
            scheduled_s=tuple(float(v) for v in data["scheduled_s"]),
            n_trips=int(data["n_trips"]),
        )


def _seconds(text: str) -> float:
    hours, minutes, seconds = (int(part) for part in text.strip().split(":"))
    return float(hours * 3600 + minutes * 60 + seconds)


def _table(archive: zipfile.ZipFile, name: str) -> list[dict[str, str]]:
    try:
        raw = archive.read(name).decode("utf-8-sig")
    except KeyError as exc:
        raise InvalidInputError(f"GTFS feed lacks {name}") from exc
    return list(csv.DictReader(io.StringIO(raw)))


def read_gtfs_patterns(feed: bytes | Path) -> tuple[BusPattern, ...]:
    """Read the main pattern of every (route, direction) of a GTFS zip feed.

    Parameters
    ----------
    feed
        The feed's zip file, as a path or as bytes.

    Returns
    -------
    tuple of BusPattern
        Sorted by route id, then direction.
    """
    source = io.BytesIO(feed) if isinstance(feed, bytes) else feed
    try:
        with zipfile.ZipFile(source) as archive:
            stops = {row["stop_id"]: row for row in _table(archive, "stops.txt")}
            routes = {row["route_id"]: row for row in _table(archive, "routes.txt")}
            trips = {row["trip_id"]: row for row in _table(archive, "trips.txt")}
            stop_times = _table(archive, "stop_times.txt")
    except zipfile.BadZipFile as exc:
        raise InvalidInputError(f"GTFS feed is not a zip file: {exc}") from exc
    visits: dict[str, list[tuple[int, str, float]]] = defaultdict(list)
    for row in stop_times:
        visits[row["trip_id"]].append(
            (int(row["stop_sequence"]), row["stop_id"], _seconds(row["arrival_time"]))
        )
    by_pattern: dict[tuple[str, int, tuple[str, ...]], list[np.ndarray]] = defaultdict(list)
    for trip_id, rows in visits.items():
        if trip_id not in trips:
            raise InvalidInputError(f"GTFS stop_times names unknown trip {trip_id!r}")
        rows.sort()
        sequence = tuple(stop for _, stop, _ in rows)
        times = np.array([t for _, _, t in rows])
        trip = trips[trip_id]
        key = (trip["route_id"], int(trip.get("direction_id") or 0), sequence)
        by_pattern[key].append(times - times[0])
    counts = Counter({key: len(v) for key, v in by_pattern.items()})
    best: dict[tuple[str, int], tuple[str, int, tuple[str, ...]]] = {}
    for key in sorted(counts, key=lambda k: (-counts[k], -len(k[2]), k)):
        best.setdefault((key[0], key[1]), key)
    patterns = []
    for route_dir in sorted(best):
        key = best[route_dir]
        sequence = key[2]
        missing = [s for s in sequence if s not in stops]
        if missing:
            raise InvalidInputError(f"GTFS stop_times name unknown stops {missing[:3]}")
        offsets = np.median(np.vstack(by_pattern[key]), axis=0)
        patterns.append(
            BusPattern(
                route_id=key[0],
                short_name=routes.get(key[0], {}).get("route_short_name", ""),
                direction=key[1],
                stop_ids=sequence,
                stop_names=tuple(stops[s]["stop_name"] for s in sequence),
                lon=tuple(float(stops[s]["stop_lon"]) for s in sequence),
                lat=tuple(float(stops[s]["stop_lat"]) for s in sequence),
                scheduled_s=tuple(float(v) for v in offsets),
                n_trips=counts[key],
            )
        )
    return tuple(patterns)
