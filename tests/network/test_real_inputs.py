"""Users' own road graphs and GTFS feeds, on real files (tests/data/README.md)."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.cli import main
from uavhitch.errors import InvalidGraphError, InvalidInputError
from uavhitch.network import prepare_road_graph, read_graphml, read_osm_xml
from uavhitch.network.gtfs import parse_route_types, parse_window, read_gtfs
from uavhitch.network.projection import UtmProjection, normalize_crs

DATA = Path(__file__).resolve().parents[1] / "data"
SHARED = Path(__file__).resolve().parents[3] / "shared" / "data" / "real" / "gtfs"
SEOUL = DATA / "graphml" / "seoul_gwanak.graphml"
COQUIMBO = DATA / "graphml" / "coquimbo_lonlat.graphml"
COQUIMBO_GTFS = DATA / "gtfs" / "coquimbo.zip"
FEEDS = sorted((DATA / "gtfs").glob("*.zip")) + (
    sorted(SHARED.glob("*.zip")) if SHARED.is_dir() else []
)


# ------------------------------------------------------------------ road graphs


def _xy(graph: nx.MultiDiGraph) -> np.ndarray:
    return np.array([(graph.nodes[n]["x"], graph.nodes[n]["y"]) for n in sorted(graph.nodes)])


def _distances(xy: np.ndarray) -> np.ndarray:
    d = xy[:, None, :] - xy[None, :, :]
    return np.sqrt((d**2).sum(axis=2))


def test_unprojected_osmnx_graphml_is_projected_to_utm():
    graph = read_graphml(SEOUL)
    assert graph.graph["crs"] == "epsg:4326"
    prepared, report = prepare_road_graph(graph)
    assert prepared.graph["crs"] == "EPSG:32652"  # Seoul: UTM 52 N
    assert "epsg:4326" in report.crs_conversion
    # edge lengths (metres, from OSMnx) match the projected straight lines closely
    ratios = [
        d["length"]
        / np.hypot(
            prepared.nodes[u]["x"] - prepared.nodes[v]["x"],
            prepared.nodes[u]["y"] - prepared.nodes[v]["y"],
        )
        for u, v, d in prepared.edges(data=True)
        if u != v
    ]
    assert 1.0 <= float(np.median(ratios)) < 1.1
    # 'path' edges have no speed and no known class: the mean speed, in one warning
    assert report.speeds_imputed == 14
    assert report.imputed_speed_kph == pytest.approx(30.05, abs=0.01)


def test_old_osmnx_crs_form():
    assert normalize_crs("{'init': 'epsg:4326'}") == "epsg:4326"
    assert normalize_crs("+init=epsg:32719 +units=m") == "epsg:32719"
    graph = read_graphml(COQUIMBO)
    prepared, _report = prepare_road_graph(graph)
    assert prepared.graph["crs"] == "EPSG:32719"
    x, _ = UtmProjection(19, True).forward([-71.2390798], [-29.8988799])
    assert prepared.nodes[10183]["x"] == pytest.approx(float(x[0]))


@pytest.mark.parametrize(
    "crs",
    [
        "+proj=utm +zone=52 +datum=WGS84 +units=us-ft +no_defs",  # converted by uavhitch
        "EPSG:3857",  # Web Mercator: distances 1.26x too long at Seoul, inverted exactly
        "EPSG:5186",  # Korea 2000 central belt (metres; needs pyproj)
        "+proj=tmerc +lat_0=38 +lon_0=127 +k=1 +x_0=200000 +y_0=600000 +ellps=GRS80 +units=ft",
    ],
)
def test_same_graph_in_other_crs_gives_the_same_distances(crs):
    pyproj = pytest.importorskip("pyproj")
    graph = read_graphml(SEOUL)
    base, _ = prepare_road_graph(graph)
    transformer = pyproj.Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    other = graph.copy()
    for _, data in other.nodes(data=True):
        data["x"], data["y"] = transformer.transform(data["x"], data["y"])
    other.graph["crs"] = crs
    raw = _distances(_xy(other))
    converted, report = prepare_road_graph(other)
    reference = _distances(_xy(base))
    mask = reference > 0
    assert report.crs_conversion is not None
    if "ft" in crs or "3857" in crs:
        assert np.median(raw[mask] / reference[mask]) > 1.2  # planned as is: wrong
    np.testing.assert_allclose(_distances(_xy(converted))[mask], reference[mask], rtol=1e-6)


def test_feet_graph_without_pyproj_is_refused_with_the_fix(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_pyproj(name, *args, **kwargs):
        if name == "pyproj":
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pyproj)
    graph = read_graphml(SEOUL)
    metres, _ = prepare_road_graph(graph)
    feet = metres.copy()
    for _, data in feet.nodes(data=True):
        data["x"], data["y"] = data["x"] / 0.3048, data["y"] / 0.3048
        del data["lon"], data["lat"]
    feet.graph["crs"] = "EPSG:2263"
    with pytest.raises(InvalidGraphError, match=r"EPSG:2263.*install pyproj"):
        prepare_road_graph(feet)
    # a metric CRS uavhitch cannot name: x/y distances match the lengths, used as metres
    metres.graph["crs"] = "EPSG:5186"
    kept, report = prepare_road_graph(metres)
    assert report.crs_conversion is None
    assert kept.nodes[577466441]["x"] == metres.nodes[577466441]["x"]


def test_osm_xml_plain_and_bz2():
    oakland = read_osm_xml(DATA / "osm" / "West-Oakland.osm.bz2")
    munich = read_osm_xml(DATA / "osm" / "munich_small.osm")
    assert oakland.graph["crs"] == "EPSG:32610"
    assert munich.graph["crs"] == "EPSG:32632"
    assert oakland.number_of_edges() > 20 and munich.number_of_edges() > 10
    with pytest.raises(InvalidGraphError, match="GraphML file, not OSM"):
        read_osm_xml(SEOUL)
    with pytest.raises(InvalidGraphError, match="OSM XML file, not GraphML"):
        read_graphml(DATA / "osm" / "munich_small.osm")


# ------------------------------------------------------------------ GTFS


@pytest.mark.parametrize("feed", FEEDS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_real_feed_loads(feed):
    for options in ({}, {"date": "any", "window": "any", "route_types": None}):
        result = read_gtfs(feed, **options)
        assert result.patterns
        for pattern in result.patterns:
            assert len(pattern.stop_ids) >= 2
            assert np.all(np.diff(pattern.scheduled_s) >= 0)
            assert pattern.n_trips == len(pattern.departures_s) >= 1


def test_empty_times_are_interpolated_between_timepoints():
    feed = DATA / "gtfs" / "petaluma_2018.zip"
    with zipfile.ZipFile(feed) as archive:
        text = archive.read("stop_times.txt").decode()
    assert '_0",,,' in text  # the feed really has stops without times
    result = read_gtfs(feed, date="any", window="any")
    assert result.report.times_interpolated > 1000
    assert result.report.skipped.get("no time at first or last stop", 0) == 0


def test_frequencies_and_calendar_of_googles_sample_feed():
    feed = DATA / "gtfs" / "google_sample.zip"
    result = read_gtfs(feed, date="2007-06-05", window="06:00-22:00", route_types=None)
    by_id = {p.id: p for p in result.patterns}
    # STBA runs every 30 minutes from 06:00 to 22:00 (frequencies.txt)
    stba = next(p for p in result.patterns if p.route_id == "STBA")
    assert np.all(np.diff(stba.departures_s) == 1800.0)
    assert stba.departures_s[0] == 6 * 3600
    assert result.report.frequency_trips > 0
    assert by_id  # and the weekend-only routes are not running on a Monday
    weekend = read_gtfs(feed, date="2007-06-09", window="06:00-22:00", route_types=None)
    assert {p.route_id for p in weekend.patterns} != {p.route_id for p in result.patterns}
    # calendar_dates.txt removes the weekday service FULLW on Monday 2007-06-04
    with pytest.raises(InvalidInputError, match="no service runs on 2007-06-04"):
        read_gtfs(feed, date="2007-06-04")
    with pytest.raises(InvalidInputError, match="no service runs"):
        read_gtfs(feed, date="1999-01-01")


def test_busiest_weekday_is_the_default():
    result = read_gtfs(DATA / "gtfs" / "coquimbo.zip")
    assert result.report.service_date is not None
    day = np.datetime64(result.report.service_date)
    assert day.astype("datetime64[D]").item().weekday() < 5
    assert result.report.window == (7 * 3600.0, 10 * 3600.0)


def test_route_types_and_windows_parse():
    assert parse_route_types("bus,trolleybus") == (3, 11)
    assert parse_route_types("tram, 700") == (0, 3)
    assert parse_route_types("all") is None
    with pytest.raises(InvalidInputError, match="is not a number"):
        parse_route_types("hovercraft")
    assert parse_window("06:30-25:00") == (23400.0, 90000.0)
    for bad in ("7-8", "10:00-07:00", "07:00"):
        with pytest.raises(InvalidInputError):
            parse_window(bad)


def _zip(files: dict[str, str]) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name, text in files.items():
            archive.writestr(name, text)
    return buffer.getvalue()


def test_tolerant_of_boms_quotes_extra_columns_one_stop_trips_and_folders(tmp_path):
    files = {
        "stops.txt": '\ufeffstop_id,stop_name,stop_lat,stop_lon,extra\n"A","A, first",'
        "-29.90,-71.30,x\nB,B,-29.91,-71.30,y\nC,C,-29.92,-71.30,z\nF,Far,10.0,10.0,w\n",
        "routes.txt": "route_id,route_short_name,route_type\nR,7,3\nT,8,0\n",
        "trips.txt": "route_id,service_id,trip_id\nR,S,t1\nR,S,t2\nR,S,one\nT,S,tram\n",
        "stop_times.txt": "trip_id,arrival_time,departure_time,stop_id,stop_sequence\n"
        "t1,07:00:00,07:00:00,A,1\nt1,,,B,2\nt1, 07:10:00 ,07:10:00,C,3\n"
        "t2,07:30:00,07:30:00,A,1\nt2,07:35:00,07:35:00,B,2\nt2,07:40:00,07:40:00,C,3\n"
        "one,07:00:00,07:00:00,A,1\n"
        "tram,07:00:00,07:00:00,A,1\ntram,07:05:00,07:05:00,B,2\n",
    }
    result = read_gtfs(_zip(files), date="any")
    (pattern,) = result.patterns
    assert pattern.stop_names[0] == "A, first"
    assert pattern.departures_s == (25200.0, 27000.0)
    assert pattern.scheduled_s == (0.0, 300.0, 600.0)  # t1's B interpolated to 07:05
    assert result.report.skipped == {"one stop only": 1, "other route type": 1}
    trams = read_gtfs(_zip(files), route_types=[0], date="any").patterns
    assert [p.route_type for p in trams] == [0]
    folder = tmp_path / "feed"
    folder.mkdir()
    for name, text in files.items():
        (folder / name).write_text(text, encoding="utf-8")
    assert read_gtfs(folder, date="any").patterns == result.patterns
    nested = _zip({f"feed-2024/{name.upper()}": text for name, text in files.items()})
    assert read_gtfs(nested, date="any").patterns == result.patterns  # a sub-folder, any case
    clipped = read_gtfs(folder, date="any", bbox=(-71.31, -29.915, -71.29, -29.89))
    assert clipped.patterns[0].stop_ids == ("A", "B")
    assert clipped.report.stops_outside_area == 2


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (_zip({"routes.txt": "route_id\nR\n"}), "lacks stops.txt"),
        (b"garbage \x00\x01 not a feed", "neither a zip file nor a folder"),
        (_zip({}), "lacks stops.txt (an empty zip file)"),
        (_zip({"stops.txt": "a,b\n1,2\n"}), "stops.txt lacks column(s) stop_id"),
    ],
)
def test_bad_feeds_give_one_line_and_exit_2(tmp_path, capsys, content, message):
    feed = tmp_path / "feed.zip"
    feed.write_bytes(content)
    code = main(["network", "--no-cache", "--gtfs", str(feed), "--routes", "2"])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_far_stops_are_skipped_counted_and_reported(capsys):
    code = main(
        [
            "network",
            "--no-cache",
            "--graphml",
            str(SEOUL),
            "--gtfs",
            str(DATA / "gtfs" / "google_sample.zip"),
            "--interchanges",
            "5",
            "--routes",
            "2",
            "--json",
        ]
    )
    # a feed in Nevada on a graph of Seoul: clipped away entirely, one clear error
    err = capsys.readouterr().err
    assert code == 2 and "no usable trip" in err and "outside the area" in err


_SAMPLE_TABLES: dict[str, str] = {}


def _sample_tables() -> dict[str, str]:
    if not _SAMPLE_TABLES:
        with zipfile.ZipFile(DATA / "gtfs" / "google_sample.zip") as archive:
            for name in archive.namelist():
                _SAMPLE_TABLES[name] = archive.read(name).decode("utf-8-sig")
    return _SAMPLE_TABLES


@settings(max_examples=80, deadline=None)
@given(st.data())
def test_damaged_feeds_never_crash(data):
    """Blanked cells, garbage values and cut lines: a feed or one InvalidInputError."""
    tables = dict(_sample_tables())
    for name in data.draw(st.lists(st.sampled_from(sorted(tables)), max_size=4)):
        lines = tables[name].splitlines()
        if len(lines) < 2:
            continue
        k = data.draw(st.integers(1, len(lines) - 1))
        cells = lines[k].split(",")
        j = data.draw(st.integers(0, len(cells) - 1))
        cells[j] = data.draw(
            st.sampled_from(["", "x", "-1", "99:99:99", '"', "1e400", "nan", " 7 ", "\ufeff"])
        )
        lines[k] = ",".join(cells)
        if data.draw(st.booleans()):
            lines.insert(k, data.draw(st.sampled_from(["", ",,,,", "garbage", '"open'])))
        tables[name] = "\n".join(lines) + "\n"
    feed = _zip(tables)
    results = []
    for options in ({"date": "any", "window": "any", "route_types": None}, {}):
        try:
            results.append(read_gtfs(feed, **options))
        except InvalidInputError:
            continue
    for pattern in (p for r in results for p in r.patterns):
        assert len(pattern.stop_ids) >= 2
        assert np.all(np.isfinite(pattern.scheduled_s))
        assert np.all(np.diff(pattern.scheduled_s) >= 0)
