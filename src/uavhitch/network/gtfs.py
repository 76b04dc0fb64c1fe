"""Transit routes from any GTFS feed (standard library ``csv`` + ``zipfile``).

:func:`read_gtfs` reads a feed as users have it — a zip file or a folder of ``.txt``
files — and keeps the trips that run on one service day within one time window:

* **Tolerant of real feeds.** BOMs, quoted fields, extra columns, spaces around
  values and non-UTF-8 bytes (decoded with replacement, logged) are accepted. An
  empty ``arrival_time``/``departure_time`` on a stop that is not a timepoint is
  interpolated along the trip, by ``shape_dist_traveled`` when the trip gives it
  for every stop, else by the stop's position between the surrounding timed stops
  (the GTFS reference's rule). Trips that cannot be used — one stop only, no time
  at the first or last stop, times running backwards, unknown stops, a broken
  ``stop_sequence`` — are skipped and counted in :class:`GtfsReport`, never a crash.
  A feed with nothing usable is one :class:`~uavhitch.errors.InvalidInputError`.
* **frequencies.txt.** A trip with frequency rows is a template: it runs every
  ``headway_secs`` from each ``start_time`` up to (excluding) ``end_time``, with the
  template's stop-time offsets.
* **Route types.** Only the ``route_types`` asked for (default bus 3 and trolleybus
  11; extended types 700–799 count as bus, 800 as trolleybus, 900–999 as tram,
  400–499 as metro, 100–199 as rail, 1000–1299 as ferry, 200–299 coach as bus).
* **Service day.** ``calendar.txt`` (weekday flags within start/end dates) and
  ``calendar_dates.txt`` (1 = added, 2 = removed) give the services of a date. The
  default date is the feed's *busiest weekday*: the Monday–Friday date with the most
  trips (the earliest on ties). A feed without either file runs every trip daily.
* **Time window.** A trip runs in the window when its span from first departure to
  last arrival overlaps it; default ``07:00-10:00`` (times may pass 24:00 as in
  GTFS).
* **Area.** With ``bbox`` (lon/lat), stops outside it are dropped from every trip
  (a regional feed clipped to a city); trips left with < 2 stops are skipped.

Trips that visit the same stops in the same order form a *pattern*. For every
(route, direction) the most frequent pattern is kept (ties: the one with more stops,
then the lexicographically least stop sequence), with the median over its trips of
each stop's time after the first stop and the first-stop departure time of each
trip (:attr:`BusPattern.departures_s`); trips on the other patterns are counted.
"""

from __future__ import annotations

import csv
import dataclasses
import datetime as dt
import functools
import io
import itertools
import logging
import math
import re
import zipfile
from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uavhitch.errors import InvalidInputError

__all__ = [
    "DEFAULT_ROUTE_TYPES",
    "DEFAULT_WINDOW",
    "ROUTE_TYPES",
    "BusPattern",
    "GtfsFeed",
    "GtfsReport",
    "parse_route_types",
    "parse_window",
    "read_gtfs",
    "read_gtfs_patterns",
]

logger = logging.getLogger(__name__)

#: Basic GTFS route types and their names (``--gtfs-route-types`` accepts either).
ROUTE_TYPES: dict[int, str] = {
    0: "tram",
    1: "metro",
    2: "rail",
    3: "bus",
    4: "ferry",
    5: "cable_tram",
    6: "aerial_lift",
    7: "funicular",
    11: "trolleybus",
    12: "monorail",
}
#: Road vehicles a UAV can ride on the road graph: bus and trolleybus.
DEFAULT_ROUTE_TYPES: tuple[int, ...] = (3, 11)
#: The default service window (a weekday morning).
DEFAULT_WINDOW = "07:00-10:00"
_ANY = "any"


def _basic_route_type(value: int) -> int:
    """Map an extended (Google HVT) route type to the basic one."""
    if value < 100:
        return value
    for lo, hi, basic in (
        (100, 199, 2),
        (200, 299, 3),
        (400, 499, 1),
        (700, 799, 3),
        (800, 899, 11),
        (900, 999, 0),
        (1000, 1299, 4),
        (1300, 1399, 6),
        (1400, 1499, 7),
    ):
        if lo <= value <= hi:
            return basic
    return value


def parse_route_types(text: str | Sequence[int | str] | None) -> tuple[int, ...] | None:
    """Route types from ``"bus,tram"``, ``"3,0"`` or a sequence; ``"all"``/``None`` -> all.

    Raises
    ------
    InvalidInputError
        For an unknown name or a value that is not an integer.
    """
    if text is None:
        return None
    items = [s.strip() for s in text.split(",")] if isinstance(text, str) else list(text)
    if any(str(i).lower() == "all" for i in items):
        return None
    names = {name: code for code, name in ROUTE_TYPES.items()}
    result = []
    for item in items:
        if isinstance(item, int) and not isinstance(item, bool):
            result.append(item)
            continue
        token = str(item).strip().lower()
        if token in names:
            result.append(names[token])
        elif re.fullmatch(r"\d+", token):
            result.append(int(token))
        else:
            raise InvalidInputError(
                f"GTFS route type {item!r} is not a number or one of "
                f"{', '.join(sorted(names))} (or 'all')"
            )
    if not result:
        raise InvalidInputError("GTFS route types: give at least one (or 'all')")
    return tuple(sorted(set(_basic_route_type(v) for v in result)))


_CLOCK = re.compile(r"\s*(\d{1,3}):(\d{2})(?::(\d{2}))?\s*$")


def _clock(text: str, what: str) -> float:
    match = _CLOCK.match(text)
    if not match or int(match.group(2)) >= 60 or int(match.group(3) or 0) >= 60:
        raise InvalidInputError(f"{what}: {text!r} is not a time HH:MM[:SS]")
    return float(int(match.group(1)) * 3600 + int(match.group(2)) * 60 + int(match.group(3) or 0))


def parse_window(text: str | tuple[float, float] | None) -> tuple[float, float] | None:
    """A service window ``"07:00-10:00"`` as seconds after midnight; ``"any"`` -> ``None``.

    Examples
    --------
    >>> parse_window("07:00-10:30")
    (25200.0, 37800.0)
    """
    if text is None:
        text = DEFAULT_WINDOW
    if isinstance(text, tuple):
        start, end = (float(v) for v in text)
    else:
        if text.strip().lower() == _ANY:
            return None
        parts = text.split("-")
        if len(parts) != 2:
            raise InvalidInputError(f"GTFS window {text!r}: give START-END, e.g. 07:00-10:00")
        start = _clock(parts[0], "GTFS window start")
        end = _clock(parts[1], "GTFS window end")
    if not (math.isfinite(start) and math.isfinite(end)) or end <= start:
        raise InvalidInputError(f"GTFS window {text!r}: the end must be after the start")
    return start, end


def _format_clock(seconds: float) -> str:
    s = round(seconds)
    return f"{s // 3600:02d}:{s % 3600 // 60:02d}"


@dataclass(frozen=True)
class BusPattern:
    """The main stop pattern of one GTFS route in one direction.

    Attributes
    ----------
    route_id, short_name, direction
        The GTFS route and ``direction_id``.
    stop_ids, stop_names, lon, lat
        The stops in driving order.
    scheduled_s
        Median scheduled time after the first stop (s), per stop.
    n_trips
        Trips of this pattern kept (on the service day, in the window).
    route_type
        Basic GTFS route type (3 bus).
    departures_s
        First-stop departure time of each kept trip, seconds after midnight of the
        service day, sorted (empty for patterns read without a timetable).
    """

    route_id: str
    short_name: str
    direction: int
    stop_ids: tuple[str, ...]
    stop_names: tuple[str, ...]
    lon: tuple[float, ...]
    lat: tuple[float, ...]
    scheduled_s: tuple[float, ...]
    n_trips: int
    route_type: int = 3
    departures_s: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.stop_ids)
        if n < 2:
            raise InvalidInputError(f"bus pattern {self.route_id}/{self.direction} has < 2 stops")
        for name in ("stop_names", "lon", "lat", "scheduled_s"):
            if len(getattr(self, name)) != n:
                raise InvalidInputError(f"bus pattern {name} has length != {n} stops")
        if list(self.departures_s) != sorted(self.departures_s):
            raise InvalidInputError(f"bus pattern {self.route_id}: departures_s must be sorted")

    @property
    def id(self) -> str:
        """Route id used in networks: ``"bus-<short name>-<direction>"`` (``tram-..``)."""
        kind = ROUTE_TYPES.get(self.route_type, "transit") if self.route_type != 3 else "bus"
        return f"{kind}-{self.short_name or self.route_id}-{self.direction}"

    def subset(self, keep: Sequence[int]) -> BusPattern:
        """The pattern restricted to the stops at positions ``keep`` (in order)."""
        return BusPattern(
            route_id=self.route_id,
            short_name=self.short_name,
            direction=self.direction,
            stop_ids=tuple(self.stop_ids[i] for i in keep),
            stop_names=tuple(self.stop_names[i] for i in keep),
            lon=tuple(self.lon[i] for i in keep),
            lat=tuple(self.lat[i] for i in keep),
            scheduled_s=tuple(self.scheduled_s[i] for i in keep),
            n_trips=self.n_trips,
            route_type=self.route_type,
            departures_s=tuple(d + self.scheduled_s[keep[0]] for d in self.departures_s),
        )

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready dict (see :meth:`from_dict`)."""
        data: dict[str, object] = {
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
        if self.route_type != 3:
            data["route_type"] = self.route_type
        if self.departures_s:
            data["departures_s"] = list(self.departures_s)
        return data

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
            route_type=int(data.get("route_type", 3)),
            departures_s=tuple(float(v) for v in data.get("departures_s", ())),
        )


@dataclass(frozen=True)
class GtfsReport:
    """What :func:`read_gtfs` kept and skipped, and why (counts of trips unless named)."""

    feed: str
    service_date: str | None  # ISO date, None when the calendar was not used
    window: tuple[float, float] | None  # seconds after midnight, None = whole day
    route_types: tuple[int, ...] | None  # None = every type
    routes_in_feed: int = 0
    patterns_kept: int = 0
    trips_in_feed: int = 0
    trips_kept: int = 0
    frequency_trips: int = 0  # trips generated from frequencies.txt (kept or not)
    skipped: dict[str, int] = field(default_factory=dict)
    stops_outside_area: int = 0
    times_interpolated: int = 0

    @property
    def window_text(self) -> str:
        """``"07:00-10:00"`` or ``"whole day"``."""
        if self.window is None:
            return "whole day"
        return f"{_format_clock(self.window[0])}-{_format_clock(self.window[1])}"

    @property
    def window_text_exact(self) -> str:
        """The window as ``HH:MM:SS-HH:MM:SS`` (round-trips through :func:`parse_window`)."""
        if self.window is None:
            return _ANY

        def clock(seconds: float) -> str:
            s = round(seconds)
            return f"{s // 3600:02d}:{s % 3600 // 60:02d}:{s % 60:02d}"

        return f"{clock(self.window[0])}-{clock(self.window[1])}"

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready dict."""
        return {
            "feed": self.feed,
            "service_date": self.service_date,
            "window": self.window_text,
            "route_types": list(self.route_types) if self.route_types is not None else "all",
            "routes_in_feed": self.routes_in_feed,
            "patterns_kept": self.patterns_kept,
            "trips_in_feed": self.trips_in_feed,
            "trips_kept": self.trips_kept,
            "frequency_trips": self.frequency_trips,
            "trips_skipped": dict(sorted(self.skipped.items())),
            "stops_outside_area": self.stops_outside_area,
            "times_interpolated": self.times_interpolated,
        }

    def summary(self) -> str:
        """One line: what was kept, on which day and window, and what was skipped."""
        day = self.service_date or "every day"
        skipped = ", ".join(f"{n} {why}" for why, n in sorted(self.skipped.items()) if n)
        text = (
            f"{self.patterns_kept} patterns, {self.trips_kept} of {self.trips_in_feed} trips "
            f"({day}, {self.window_text})"
        )
        return text + (f"; skipped {skipped}" if skipped else "")


@dataclass(frozen=True)
class GtfsFeed:
    """The patterns of a feed on one service day and window, and the report."""

    patterns: tuple[BusPattern, ...]
    report: GtfsReport


# ------------------------------------------------------------------ reading tables

_REQUIRED: dict[str, tuple[str, ...]] = {
    "stops.txt": ("stop_id", "stop_lat", "stop_lon"),
    "routes.txt": ("route_id",),
    "trips.txt": ("route_id", "service_id", "trip_id"),
    "stop_times.txt": ("trip_id", "stop_id", "stop_sequence"),
}


class _Source:
    """A feed as a zip archive or a folder; reads tables as lists of dicts."""

    def __init__(self, feed: bytes | str | Path) -> None:
        self.name = "GTFS feed" if isinstance(feed, bytes) else str(feed)
        self.folder: Path | None = None
        self.archive: zipfile.ZipFile | None = None
        self.members: dict[str, str] = {}
        if isinstance(feed, bytes):
            data: bytes | Path = feed
        else:
            path = Path(feed)
            if path.is_dir():
                self.folder = path
                self.members = {p.name.lower(): p.name for p in path.iterdir() if p.is_file()}
                return
            if not path.is_file():
                raise InvalidInputError(f"GTFS feed {path}: no such file or folder")
            data = path
        try:
            self.archive = zipfile.ZipFile(io.BytesIO(data) if isinstance(data, bytes) else data)
        except (zipfile.BadZipFile, OSError) as exc:
            raise InvalidInputError(
                f"{self.name}: not a GTFS feed (neither a zip file nor a folder of .txt files)"
            ) from exc
        # members may sit in one sub-folder of the zip (a common packaging)
        for info in self.archive.infolist():
            if not info.is_dir():
                self.members.setdefault(info.filename.rsplit("/", 1)[-1].lower(), info.filename)

    def close(self) -> None:
        if self.archive is not None:
            self.archive.close()

    def has(self, name: str) -> bool:
        return name in self.members

    def table(
        self,
        name: str,
        *,
        required: bool = True,
        columns: Sequence[str] | None = None,
        where: tuple[str, set[str]] | None = None,
    ) -> list[dict[str, str]]:
        """Rows as dicts of stripped text (only ``columns`` when given).

        ``where=(column, values)`` keeps only the rows whose column is one of the
        values; the distinct other values are left in :attr:`filtered_out`.
        """
        self.filtered_out: set[str] = set()
        if name not in self.members:
            if required:
                what = "an empty zip file" if self.archive is not None and not self.members else ""
                raise InvalidInputError(
                    f"{self.name}: lacks {name}"
                    + (f" ({what})" if what else "")
                    + "; a GTFS feed needs stops.txt, routes.txt, trips.txt and stop_times.txt"
                )
            return []
        try:
            if self.archive is not None:
                raw = self.archive.read(self.members[name])
            else:
                assert self.folder is not None
                raw = (self.folder / self.members[name]).read_bytes()
        except (OSError, zipfile.BadZipFile, EOFError) as exc:
            raise InvalidInputError(f"{self.name}: cannot read {name}: {exc}") from exc
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError:
            logger.warning("%s: %s is not UTF-8; undecodable bytes replaced", self.name, name)
            text = raw.decode("utf-8-sig", errors="replace")
        if "\x00" in text[:4096]:
            raise InvalidInputError(f"{self.name}: {name} is not a text (CSV) file")
        reader = csv.reader(io.StringIO(text, newline=""))
        try:
            header = next(reader)
        except StopIteration:
            header = []
        except csv.Error as exc:
            raise InvalidInputError(f"{self.name}: {name} is not CSV ({exc})") from exc
        names = [h.strip().lstrip("\ufeff").lower() for h in header]
        missing = [c for c in _REQUIRED.get(name, ()) if c not in names]
        if missing:
            raise InvalidInputError(
                f"{self.name}: {name} lacks column(s) {', '.join(missing)}"
                + (" (the file is empty)" if not names else "")
            )
        wanted = [(k, c) for k, c in enumerate(names) if columns is None or c in columns]
        key = names.index(where[0]) if where is not None else -1
        allowed = where[1] if where is not None else set()
        rows = []
        try:
            for values in reader:
                if not any(values):
                    continue
                if key >= 0:
                    value = values[key].strip() if key < len(values) else ""
                    if value not in allowed:
                        self.filtered_out.add(value)
                        continue
                n = len(values)
                rows.append({c: values[k].strip() if k < n else "" for k, c in wanted})
        except csv.Error as exc:
            raise InvalidInputError(f"{self.name}: {name} is not valid CSV ({exc})") from exc
        return rows


def _seconds(text: str | None) -> float | None:
    """GTFS time ``H:MM:SS`` (hours may pass 24) as seconds; ``None`` when empty or bad."""
    return _parse_seconds(text) if text else None


@functools.lru_cache(maxsize=1 << 17)  # a feed repeats few distinct clock strings
def _parse_seconds(text: str) -> float | None:
    match = _CLOCK.match(text)
    if not match or match.group(3) is None:
        return None
    return float(int(match.group(1)) * 3600 + int(match.group(2)) * 60 + int(match.group(3)))


def _float(text: str | None) -> float | None:
    try:
        value = float(text) if text else None
    except ValueError:
        return None
    return value if value is not None and math.isfinite(value) else None


def _date(text: str) -> dt.date | None:
    try:
        return dt.datetime.strptime(text.strip(), "%Y%m%d").date()
    except ValueError:
        return None


# ------------------------------------------------------------------ service days


_WEEKDAYS = ("monday", "tuesday", "wednesday", "thursday", "friday", "saturday", "sunday")


class _Calendar:
    """Which services run on which date (calendar.txt + calendar_dates.txt)."""

    def __init__(self, source: _Source) -> None:
        self.weekly: dict[str, tuple[dt.date, dt.date, tuple[bool, ...]]] = {}
        for row in source.table("calendar.txt", required=False):
            start, end = _date(row.get("start_date", "")), _date(row.get("end_date", ""))
            if start is None or end is None or "service_id" not in row:
                continue
            days = tuple(row.get(day, "0") == "1" for day in _WEEKDAYS)
            self.weekly[row["service_id"]] = (start, end, days)
        self.added: dict[dt.date, set[str]] = defaultdict(set)
        self.removed: dict[dt.date, set[str]] = defaultdict(set)
        for row in source.table("calendar_dates.txt", required=False):
            day = _date(row.get("date", ""))
            if day is None or "service_id" not in row:
                continue
            kind = row.get("exception_type", "")
            if kind == "1":
                self.added[day].add(row["service_id"])
            elif kind == "2":
                self.removed[day].add(row["service_id"])
        self.empty = not self.weekly and not self.added

    def services(self, day: dt.date) -> set[str]:
        running = {
            s
            for s, (start, end, days) in self.weekly.items()
            if start <= day <= end and days[day.weekday()]
        }
        return (running | self.added.get(day, set())) - self.removed.get(day, set())

    def dates(self) -> list[dt.date]:
        days: set[dt.date] = set(self.added)
        for start, end, _ in self.weekly.values():
            span = min((end - start).days, 3 * 366)  # a feed is valid for months, not ages
            days.update(start + dt.timedelta(days=k) for k in range(span + 1))
        return sorted(days)

    def span_text(self) -> str:
        """`` (the calendar covers A to B)`` or an empty string."""
        days = self.dates()
        return f" (the calendar covers {days[0]} to {days[-1]})" if days else ""

    def busiest_weekday(self, trips_per_service: Counter[str]) -> dt.date | None:
        best: tuple[int, dt.date] | None = None
        for day in self.dates():
            if day.weekday() >= 5:
                continue
            count = sum(trips_per_service[s] for s in self.services(day))
            if count and (best is None or count > best[0]):
                best = (count, day)
        return best[1] if best else None


def _parse_date(value: str | dt.date) -> dt.date:
    if isinstance(value, dt.date):
        return value
    try:
        return dt.date.fromisoformat(value.strip())
    except ValueError as exc:
        raise InvalidInputError(f"GTFS date {value!r}: give YYYY-MM-DD") from exc


# ------------------------------------------------------------------ trips


def _interpolate(times: list[float | None], dist: list[float | None]) -> tuple[list[float], int]:
    """Fill empty times between timed stops (by distance when all are known)."""
    known = [d for d in dist if d is not None]
    use_dist = len(known) == len(dist) and all(b >= a for a, b in itertools.pairwise(known))
    filled = 0
    out: list[float] = []
    last = 0
    for k, value in enumerate(times):
        if value is not None:
            out.append(value)
            last = k
            continue
        nxt = next(j for j in range(k + 1, len(times)) if times[j] is not None)
        t0, t1 = times[last], times[nxt]
        assert t0 is not None and t1 is not None
        if use_dist and dist[nxt] != dist[last]:
            share = (dist[k] - dist[last]) / (dist[nxt] - dist[last])  # type: ignore[operator]
        else:
            share = (k - last) / (nxt - last)
        out.append(t0 + share * (t1 - t0))
        filled += 1
    return out, filled


def read_gtfs(
    feed: bytes | str | Path,
    *,
    route_types: Sequence[int] | None = DEFAULT_ROUTE_TYPES,
    date: str | dt.date | None = None,
    window: str | tuple[float, float] | None = None,
    bbox: tuple[float, float, float, float] | None = None,
) -> GtfsFeed:
    """Read the route patterns of a GTFS feed running on one day within one window.

    Parameters
    ----------
    feed
        A zip file, a folder of ``.txt`` files, or a zip file's bytes.
    route_types
        Basic GTFS route types to keep (default bus and trolleybus); ``None``: all.
    date
        Service day ``YYYY-MM-DD``; default the feed's busiest weekday; ``"any"``:
        ignore the calendar (every trip runs).
    window
        ``"HH:MM-HH:MM"``; default :data:`DEFAULT_WINDOW`; ``"any"``: the whole day.
    bbox
        ``(min lon, min lat, max lon, max lat)``: keep only stops inside.

    Returns
    -------
    GtfsFeed
        Patterns sorted by route id, then direction, and the :class:`GtfsReport`.

    Raises
    ------
    InvalidInputError
        For a file that is not a feed, a missing table or column, a bad date or
        window, or a feed with no usable trip (the message says why).
    """
    types = None if route_types is None else {_basic_route_type(int(t)) for t in route_types}
    span = parse_window(window)
    source = _Source(feed)
    try:
        stops_rows = source.table("stops.txt", columns=_STOP_COLUMNS)
        routes_rows = source.table("routes.txt", columns=_ROUTE_COLUMNS)
        trips_rows = source.table("trips.txt", columns=_TRIP_COLUMNS)
        if not source.has("stop_times.txt"):
            source.table("stop_times.txt")  # raises: the feed lacks it
        freq_rows = source.table("frequencies.txt", required=False)
        calendar = _Calendar(source)
        return _read(
            source,
            stops_rows,
            routes_rows,
            trips_rows,
            freq_rows,
            calendar,
            types=types,
            span=span,
            date=date,
            bbox=bbox,
        )
    finally:
        source.close()


_STOP_COLUMNS = ("stop_id", "stop_name", "stop_lat", "stop_lon")
_ROUTE_COLUMNS = ("route_id", "route_short_name", "route_type")
_TRIP_COLUMNS = ("route_id", "service_id", "trip_id", "direction_id")
_TIME_COLUMNS = (
    "trip_id",
    "arrival_time",
    "departure_time",
    "stop_id",
    "stop_sequence",
    "shape_dist_traveled",
)


def _read(
    source: _Source,
    stops_rows: list[dict[str, str]],
    routes_rows: list[dict[str, str]],
    trips_rows: list[dict[str, str]],
    freq_rows: list[dict[str, str]],
    calendar: _Calendar,
    *,
    types: set[int] | None,
    span: tuple[float, float] | None,
    date: str | dt.date | None,
    bbox: tuple[float, float, float, float] | None,
) -> GtfsFeed:
    name = source.name
    skipped: Counter[str] = Counter()

    stops: dict[str, tuple[str, float, float]] = {}
    stop_ids = {row["stop_id"] for row in stops_rows}
    outside = 0
    for row in stops_rows:
        lat, lon = _float(row.get("stop_lat")), _float(row.get("stop_lon"))
        if lat is None or lon is None or not (-90 <= lat <= 90 and -180 <= lon <= 180):
            continue
        if bbox is not None and not (bbox[0] <= lon <= bbox[2] and bbox[1] <= lat <= bbox[3]):
            outside += 1
            continue
        stops[row["stop_id"]] = (row.get("stop_name", ""), lon, lat)
    routes: dict[str, tuple[str, int]] = {}
    for row in routes_rows:
        try:
            kind = _basic_route_type(int(row.get("route_type") or 3))
        except ValueError:
            kind = -1
        routes[row["route_id"]] = (row.get("route_short_name", ""), kind)

    # service day
    service_date: str | None = None
    if isinstance(date, str) and date.strip().lower() == _ANY:
        running: set[str] | None = None
    elif calendar.empty:
        if date is not None:
            logger.warning("%s has no calendar.txt or calendar_dates.txt: every trip runs", name)
        running = None
    else:
        if date is None:
            per_service = Counter(row.get("service_id", "") for row in trips_rows)
            day = calendar.busiest_weekday(per_service)
            if day is None:
                raise InvalidInputError(f"{name}: the calendar has no weekday with any trip")
        else:
            day = _parse_date(date)
        running = calendar.services(day)
        service_date = day.isoformat()
        if not running:
            raise InvalidInputError(
                f"{name}: no service runs on {service_date}; choose another --gtfs-date"
                + calendar.span_text()
            )

    trips: dict[str, tuple[str, int]] = {}
    for row in trips_rows:
        route = routes.get(row["route_id"])
        if route is None:
            skipped["unknown route"] += 1
            continue
        if types is not None and route[1] not in types:
            skipped["other route type"] += 1
            continue
        if running is not None and row["service_id"] not in running:
            skipped["not running on the day"] += 1
            continue
        try:
            direction = int(row.get("direction_id") or 0)
        except ValueError:
            direction = 0
        trips[row["trip_id"]] = (row["route_id"], direction)
    known_trips = {row["trip_id"] for row in trips_rows}
    times_rows = source.table(
        "stop_times.txt", columns=_TIME_COLUMNS, where=("trip_id", set(trips))
    )
    unknown_trips = source.filtered_out - known_trips

    visits: dict[str, list[tuple[int, str, float | None, float | None, float | None]]] = (
        defaultdict(list)
    )
    bad_rows: set[str] = set()
    for row in times_rows:
        trip_id = row["trip_id"]
        try:
            position = int(float(row["stop_sequence"]))
        except (ValueError, OverflowError):
            bad_rows.add(trip_id)
            continue
        arrive = _seconds(row.get("arrival_time"))
        depart = _seconds(row.get("departure_time"))
        visits[trip_id].append(
            (
                position,
                row["stop_id"],
                arrive if arrive is not None else depart,
                depart if depart is not None else arrive,
                _float(row.get("shape_dist_traveled")),
            )
        )
    if unknown_trips:
        skipped["unknown trip in stop_times"] = len(unknown_trips)
    frequencies: dict[str, list[tuple[float, float, float]]] = defaultdict(list)
    for row in freq_rows:
        start, end = _seconds(row.get("start_time")), _seconds(row.get("end_time"))
        headway = _float(row.get("headway_secs"))
        if start is None or end is None or headway is None or headway <= 0 or end <= start:
            continue
        frequencies[row.get("trip_id", "")].append((start, end, headway))

    interpolated = 0
    generated = 0
    by_pattern: dict[tuple[str, int, tuple[str, ...]], list[tuple[float, np.ndarray]]] = (
        defaultdict(list)
    )
    for trip_id, rows in visits.items():
        if trip_id in bad_rows:
            skipped["bad stop_sequence"] += 1
            continue
        rows.sort(key=lambda r: r[0])
        if len({r[0] for r in rows}) != len(rows):
            skipped["bad stop_sequence"] += 1
            continue
        if any(r[1] not in stop_ids for r in rows):
            skipped["unknown stop"] += 1
            continue
        if len(rows) < 2:
            skipped["one stop only"] += 1
            continue
        arr = [r[2] for r in rows]
        dep = [r[3] for r in rows]
        if dep[0] is None or arr[-1] is None:
            skipped["no time at first or last stop"] += 1
            continue
        dist = [r[4] for r in rows]
        arr_f, n1 = _interpolate(arr, dist)
        dep_f, _ = _interpolate(dep, dist)
        interpolated += n1
        full = np.array([*dep_f[:-1], arr_f[-1]])
        if np.any(np.diff(full) < 0):
            skipped["times run backwards"] += 1
            continue
        inside = [k for k, r in enumerate(rows) if r[1] in stops]
        if len(inside) < 2:
            skipped["outside the area (or stops without lat/lon)"] += 1
            continue
        rows = [rows[k] for k in inside]
        times = full[inside]
        offsets = times - times[0]
        starts = [times[0]]
        if trip_id in frequencies:
            starts = []
            for start, end, headway in frequencies[trip_id]:
                count = math.ceil((end - start) / headway)
                starts.extend(start + k * headway for k in range(count))
            generated += len(starts) - 1
        route_id, direction = trips[trip_id]
        key = (route_id, direction, tuple(r[1] for r in rows))
        for start in starts:
            if span is not None and (start >= span[1] or start + offsets[-1] <= span[0]):
                skipped["outside the window"] += 1
                continue
            by_pattern[key].append((float(start), offsets))
    no_times = [t for t in trips if t not in visits]
    if no_times:
        skipped["no stop_times"] += len(no_times)

    counts = Counter({key: len(v) for key, v in by_pattern.items()})
    best: dict[tuple[str, int], tuple[str, int, tuple[str, ...]]] = {}
    for key in sorted(counts, key=lambda k: (-counts[k], -len(k[2]), k)):
        if (key[0], key[1]) in best:
            skipped["on a minor pattern"] += counts[key]
        else:
            best[(key[0], key[1])] = key
    patterns = []
    for route_dir in sorted(best):
        key = best[route_dir]
        sequence = key[2]
        runs = by_pattern[key]
        offsets = np.median(np.vstack([o for _, o in runs]), axis=0)
        patterns.append(
            BusPattern(
                route_id=key[0],
                short_name=routes[key[0]][0],
                direction=key[1],
                stop_ids=sequence,
                stop_names=tuple(stops[s][0] for s in sequence),
                lon=tuple(stops[s][1] for s in sequence),
                lat=tuple(stops[s][2] for s in sequence),
                scheduled_s=tuple(float(v) for v in offsets),
                n_trips=len(runs),
                route_type=routes[key[0]][1],
                departures_s=tuple(sorted(s for s, _ in runs)),
            )
        )
    kept = sum(p.n_trips for p in patterns)
    report = GtfsReport(
        feed=name,
        service_date=service_date,
        window=span,
        route_types=None if types is None else tuple(sorted(types)),
        routes_in_feed=len(routes),
        patterns_kept=len(patterns),
        trips_in_feed=len(trips_rows) + generated,
        trips_kept=kept,
        frequency_trips=generated + sum(1 for t in frequencies if t in visits),
        skipped={k: v for k, v in skipped.items() if v},
        stops_outside_area=outside,
        times_interpolated=interpolated,
    )
    if not patterns:
        raise InvalidInputError(f"{name}: no usable trip: {report.summary()}")
    logger.info("%s: %s", name, report.summary())
    return GtfsFeed(patterns=tuple(patterns), report=report)


def read_gtfs_patterns(feed: bytes | str | Path) -> tuple[BusPattern, ...]:
    """The main pattern of every (route, direction) over all days, times and route types.

    The form used to build the bundled cities' data; see :func:`read_gtfs` for a
    service day, a window and a route-type filter. The patterns carry no departures:
    trips of every day together are no timetable, so their routes wait W_i of Stage I.
    """
    return tuple(
        dataclasses.replace(p, departures_s=())
        for p in read_gtfs(feed, route_types=None, date=_ANY, window=_ANY).patterns
    )
