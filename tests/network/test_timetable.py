import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.errors import InvalidInputError
from uavhitch.network.routes import Route
from uavhitch.network.timetable import expected_wait, next_departure, stop_departures


def test_regular_headway_waits_half_of_it():
    departures = np.arange(0.0, 3601.0, 600.0)
    assert expected_wait(departures, 3600.0) == pytest.approx(300.0)
    assert next_departure(departures, 601.0) == 1200.0
    assert next_departure(departures, 1200.0) == 1200.0
    assert next_departure(departures, 3601.0) == float("inf")
    with pytest.raises(InvalidInputError):
        expected_wait(departures, 0.0)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(0.0, 3600.0, allow_nan=False), min_size=2, max_size=12, unique=True),
    st.integers(0, 2**31),
)
def test_expected_wait_is_the_mean_of_next_departure_waits(times, seed):
    """Cross-check: the closed form against arrivals drawn between first and last bus."""
    d = np.sort(np.array(times))
    if d[-1] - d[0] < 1.0:
        return
    window = 3600.0
    rng = np.random.default_rng(seed)
    arrivals = rng.uniform(d[0], d[-1], 40_000)
    waits = d[np.searchsorted(d, arrivals, side="left")] - arrivals
    for t, w in zip(arrivals[:50], waits[:50], strict=True):  # the function, one by one
        assert next_departure(d, t) - t == pytest.approx(w)
    # the closed form averages over [first, last] departure inside the window
    assert expected_wait(d, window) == pytest.approx(waits.mean(), rel=0.03, abs=2.0)


def test_scheduled_route_waits_and_departures_at_each_stop():
    route = Route(
        "bus-1-0",
        (0, 1, 2),
        np.array([0.0, 120.0, 300.0]),
        "bus",
        departures=np.array([0.0, 600.0, 1200.0, 1800.0]),
        window_s=1800.0,
    )
    assert route.scheduled
    np.testing.assert_allclose(route.departures_at(1), [120.0, 720.0, 1320.0, 1920.0])
    np.testing.assert_allclose(stop_departures(route.departures, route.times, 2)[:2], [300, 900])
    # stop 0: 4 departures in the window (300 s); later stops: 3 (still 300 s)
    np.testing.assert_allclose(route.stop_wait, [300.0, 300.0, 300.0])
    edges = route.ride_edges(np.array([9999.0, 9999.0, 9999.0]))  # Stage I W ignored
    assert edges[0] == (0, 1, 420.0)
    with pytest.raises(InvalidInputError, match="window_s"):
        Route("b", (0, 1), np.array([0.0, 1.0]), "bus", departures=np.array([0.0]))
    crowd = Route("r0", (0, 1), np.array([0.0, 60.0]), "road")
    assert not crowd.scheduled and crowd.ride_edges(np.array([10.0, 20.0])) == [(0, 1, 70.0)]
