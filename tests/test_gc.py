"""uavhitch._gc.collect_less: raised thresholds inside, the caller's restored after."""

from __future__ import annotations

import gc
from collections.abc import Iterator

import pytest

from uavhitch._gc import THRESHOLDS, collect_less
from uavhitch.verify import verify_report


@pytest.fixture
def default_thresholds() -> Iterator[tuple[int, int, int]]:
    before = gc.get_threshold()
    gc.set_threshold(700, 10, 10)
    yield gc.get_threshold()
    gc.set_threshold(*before)


def test_raised_inside_and_restored_after(default_thresholds: tuple[int, int, int]) -> None:
    with collect_less():
        assert gc.get_threshold() == THRESHOLDS
        with collect_less():  # nested: the same, and the outer block's kept on exit
            assert gc.get_threshold() == THRESHOLDS
        assert gc.get_threshold() == THRESHOLDS
    assert gc.get_threshold() == default_thresholds


def test_restored_when_the_block_raises(default_thresholds: tuple[int, int, int]) -> None:
    with pytest.raises(RuntimeError, match="boom"), collect_less():
        raise RuntimeError("boom")
    assert gc.get_threshold() == default_thresholds


def test_never_lowers_a_higher_threshold(default_thresholds: tuple[int, int, int]) -> None:
    gc.set_threshold(10**6, 5, 10**4)
    with collect_less():
        assert gc.get_threshold() == (10**6, THRESHOLDS[1], 10**4)
    assert gc.get_threshold() == (10**6, 5, 10**4)


def test_collection_still_runs_inside(default_thresholds: tuple[int, int, int]) -> None:
    """Collection is less frequent, not off: an explicit collect still frees cycles."""
    with collect_less():
        assert gc.isenabled()
        a: list[object] = []
        a.append(a)
        del a
        assert gc.collect() >= 1


def test_decorated_entry_points_restore(default_thresholds: tuple[int, int, int]) -> None:
    from uavhitch.errors import InvalidInputError

    report = verify_report('{"format": "uavhitch-plan"}')
    assert report.violations  # a real run of the decorated function
    assert gc.get_threshold() == default_thresholds
    with pytest.raises(InvalidInputError):
        verify_report("[1, 2]")
    assert gc.get_threshold() == default_thresholds
