"""The limits of uavhitch._limits: derived from memory, overridable, named in messages."""

from __future__ import annotations

import numpy as np
import pytest

from uavhitch import _limits as lim
from uavhitch.errors import InvalidInputError


def test_memory_budget_follows_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("UAVHITCH_MEMORY_GB", "2")
    assert lim.memory_budget() == 2 * 2**30
    assert lim.max_points() == 2 * 2**30 // lim.BYTES_PER_POINT  # no (K + M)^2 matrix
    with pytest.raises(InvalidInputError, match=r"memory limit is 2\.0 GiB"):
        lim.check_points(5, lim.max_points())
    lim.check_points(5, lim.max_points() - 5)  # exactly at the limit is fine
    monkeypatch.setenv("UAVHITCH_MEMORY_GB", "nonsense")
    assert 0 < lim.memory_budget() <= 64 * 2**30  # ignored: half the RAM


@pytest.mark.parametrize(
    ("value", "needle"),
    [(True, "must be an integer"), (1.0, "must be an integer"), (-1, ">= 0"), (11, "<= 10")],
)
def test_check_count(value: object, needle: str) -> None:
    with pytest.raises(InvalidInputError, match=needle):
        lim.check_count("n", value, minimum=0, maximum=10, why="a reason")
    assert lim.check_count("n", np.int64(3), minimum=0, maximum=10) == 3


def test_check_number_names_the_reason() -> None:
    with pytest.raises(InvalidInputError, match=r"speed must be <= 10 \(because\)"):
        lim.check_number("speed", 11.0, maximum=10.0, why="because")
    with pytest.raises(InvalidInputError, match="finite"):
        lim.check_number("speed", 10**400)
    with pytest.raises(InvalidInputError, match="> 0"):
        lim.check_number("speed", 0.0, minimum=0.0, exclusive_minimum=True)
    assert lim.check_number("speed", 3) == 3.0


def test_run_time_limits_can_be_lifted(monkeypatch: pytest.MonkeyPatch) -> None:
    kwargs = {"planner": "cbs", "n_uavs": 100, "n_interchanges": 10, "n_routes": 10, "n_points": 10}
    with pytest.raises(InvalidInputError, match="use --planner cabps"):
        lim.check_run_time(**kwargs)  # type: ignore[arg-type]
    monkeypatch.setenv("UAVHITCH_NO_TIME_LIMITS", "1")
    lim.check_run_time(**kwargs)  # type: ignore[arg-type]


def test_seed_range() -> None:
    assert lim.check_seed(2**63 - 1) == 2**63 - 1
    with pytest.raises(InvalidInputError, match="64-bit"):
        lim.check_seed(2**63)


def test_transit_work_counts_package_addresses() -> None:
    """Parcels at one address count once in the transit work (the estimate runs per
    address): 200,000 parcels on 15,500 addresses pass, as many distinct ones do not."""
    kw = {"planner": "cabps", "n_uavs": 10_000, "n_interchanges": 134, "n_routes": 62}
    lim.check_run_time(n_points=200_050, n_addresses=15_550, **kw)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match=r"package addresses = 1\.7e\+09"):
        lim.check_run_time(n_points=200_050, **kw)  # type: ignore[arg-type]
