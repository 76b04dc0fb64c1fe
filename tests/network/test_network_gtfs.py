import io
import zipfile

import pytest

from uavhitch.errors import InvalidInputError
from uavhitch.network.gtfs import BusPattern, read_gtfs, read_gtfs_patterns


def feed(stop_times: str, trips: str) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr(
            "stops.txt",
            "stop_id,stop_name,stop_lat,stop_lon\nA,Alpha,-29.9,-71.3\nB,Beta,-29.91,-71.3\n"
            "C,Gamma,-29.92,-71.3\n",
        )
        archive.writestr("routes.txt", "route_id,route_short_name\nR,7\n")
        archive.writestr("trips.txt", "route_id,service_id,trip_id,direction_id\n" + trips)
        archive.writestr(
            "stop_times.txt",
            "trip_id,arrival_time,departure_time,stop_id,stop_sequence\n" + stop_times,
        )
    return buffer.getvalue()


def test_most_frequent_pattern_with_median_times():
    trips = "R,S,t1,0\nR,S,t2,0\nR,S,t3,0\nR,S,t4,1\n"
    stop_times = (
        "t1,08:00:00,08:00:00,A,1\nt1,08:02:00,08:02:00,B,2\nt1,08:05:00,08:05:00,C,3\n"
        "t2,09:00:00,09:00:00,A,1\nt2,09:04:00,09:04:00,B,2\nt2,09:09:00,09:09:00,C,3\n"
        "t3,10:00:00,10:00:00,A,1\nt3,10:03:00,10:03:00,C,2\n"  # a short pattern, less frequent
        "t4,25:01:00,25:01:00,A,2\nt4,25:00:00,25:00:00,C,1\n"  # sorted by sequence; past midnight
    )
    patterns = read_gtfs_patterns(feed(stop_times, trips))
    assert [p.id for p in patterns] == ["bus-7-0", "bus-7-1"]
    forward, backward = patterns
    assert forward.stop_ids == ("A", "B", "C")
    assert forward.stop_names == ("Alpha", "Beta", "Gamma")
    assert forward.n_trips == 2
    assert forward.scheduled_s == (0.0, 180.0, 420.0)  # medians of (120, 240) and (300, 540)
    assert backward.stop_ids == ("C", "A")
    assert backward.scheduled_s == (0.0, 60.0)
    assert backward.departures_s == ()  # every day together: no timetable
    assert read_gtfs(feed(stop_times, trips), date="any", window="any").patterns[
        1
    ].departures_s == (90000.0,)
    assert BusPattern.from_dict(forward.to_dict()) == forward


def test_broken_feeds():
    with pytest.raises(InvalidInputError, match="neither a zip file nor a folder"):
        read_gtfs_patterns(b"plain text")
    with pytest.raises(InvalidInputError, match="unknown trip"):
        read_gtfs_patterns(feed("tx,08:00:00,08:00:00,A,1\n", "R,S,t1,0\n"))
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr("stops.txt", "stop_id,stop_lat,stop_lon\n")
    with pytest.raises(InvalidInputError, match=r"lacks routes\.txt"):
        read_gtfs_patterns(buffer.getvalue())


def test_pattern_needs_two_stops():
    with pytest.raises(InvalidInputError, match="< 2 stops"):
        BusPattern("R", "7", 0, ("A",), ("a",), (0.0,), (0.0,), (0.0,), 1)
