"""The occupancy table: earliest free slot against a brute-force scan."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavhitch.errors import InvalidInputError
from uavhitch.planning import ReservationTable
from uavhitch.planning.reservations import max_overlap


def _fits(ivs, cap, s, w, forbidden) -> bool:
    if any(lo <= s < hi for lo, hi in forbidden):
        return False
    # the count is piecewise constant; check the window start and every start inside
    pts = [s] + [a for a, _ in ivs if s < a < s + w]
    return all(sum(1 for a, b in ivs if a <= x < b) < cap for x in pts)


@settings(max_examples=200, deadline=None)
@given(
    st.integers(1, 3),
    st.lists(st.tuples(st.integers(0, 40), st.integers(1, 12)), max_size=12),
    st.integers(0, 40),
    st.integers(0, 10),
    st.lists(st.tuples(st.integers(0, 40), st.integers(1, 8)), max_size=3),
)
def test_earliest_start_is_the_first_feasible_time(cap, raw, t, w, raw_forbidden) -> None:
    table = ReservationTable(1, cap)
    for s, d in raw:
        if table.count_max(0, s, s + d) < cap:
            table.add(0, float(s), float(s + d))
    ivs = table.intervals(0)
    forbidden = [(float(a), float(a + d)) for a, d in raw_forbidden]
    got = table.earliest_start(0, float(t), float(w), forbidden=forbidden)
    assert got >= t
    if w > 0:
        assert _fits(ivs, cap, got, w, forbidden)
        # no earlier feasible time on a fine grid (all data are integers: half steps suffice)
        x = float(t)
        while x < got:
            assert not _fits(ivs, cap, x, w, forbidden)
            x += 0.5
    else:
        assert not any(lo <= got < hi for lo, hi in forbidden)
    # FIFO: a later arrival never boards earlier
    assert table.earliest_start(0, float(t) + 0.5, float(w), forbidden=forbidden) >= got


def test_half_open_intervals_and_capacity() -> None:
    table = ReservationTable(2, 1)
    table.add(0, 0.0, 10.0)
    assert table.earliest_start(0, 0.0, 5.0) == 10.0
    assert table.earliest_start(0, 10.0, 5.0) == 10.0  # touching is not overlapping
    assert table.earliest_start(1, 3.0, 5.0) == 3.0
    with pytest.raises(InvalidInputError, match="full"):
        table.add(0, 9.0, 12.0)
    table2 = ReservationTable(1, 2)
    table2.add(0, 0.0, 10.0)
    table2.add(0, 5.0, 15.0)
    assert table2.earliest_start(0, 6.0, 3.0) == 10.0
    assert max_overlap(table2.intervals(0), 0.0, 20.0) == 2


@pytest.mark.parametrize("cap", [0, -1, 1.5, True])
def test_bad_capacity(cap) -> None:
    with pytest.raises(InvalidInputError, match="capacity"):
        ReservationTable(3, cap)


def test_bad_interval() -> None:
    with pytest.raises(InvalidInputError, match="bad occupancy interval"):
        ReservationTable(1, 1).add(0, 5.0, 1.0)
