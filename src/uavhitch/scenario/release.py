"""Release times of packages: when each is ready at the depots (seconds from plan start).

A scenario may give every package a release time (issue 13): a ``release`` column in
the packages' CSV, or ``release = [...]`` in the ``[packages]`` table of a scenario
file. ``uavhitch plan --online`` then plans each package only once it is released.

Accepted values, per package:

* a number of seconds from the plan's start, ``>= 0`` (``0``, ``90``, ``5400.5``);
* a clock time ``HH:MM`` or ``HH:MM:SS`` (``08:30``, ``14:05:30``; hours up to 47, for
  a day that runs past midnight as GTFS does), **only** with a day start: ``[packages]
  day_start = "08:00"``. The release is then the clock time minus the day start, so
  ``08:30`` with ``day_start = "08:00"`` is 1,800 s. Without a day start a clock time
  is refused (plan time 0 has no time of day), and a clock time before the day start
  is refused (negative).

Anything else — an empty cell, ``NaN``, ``inf``, a negative number, a word, a boolean
— is refused. Every bad value is reported at once, each naming its place (the file,
row and column of a CSV; the list index in a TOML file), in one
:class:`~uavhitch.errors.InvalidScenarioError`.

Examples
--------
>>> parse_release("08:30", day_start=parse_clock("08:00"))
1800.0
>>> parse_release(90)
90.0
>>> parse_release("08:30")
Traceback (most recent call last):
...
ValueError: clock time '08:30' needs packages.day_start (e.g. day_start = "08:00")
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from uavhitch._limits import MAX_TIME
from uavhitch.errors import InvalidScenarioError

__all__ = ["load_release_csv", "parse_clock", "parse_release", "parse_releases"]

_CLOCK = re.compile(r"(\d{1,2}):([0-5]\d)(?::([0-5]\d(?:\.\d+)?))?")
_MAX_CLOCK_HOURS = 47


def parse_clock(text: object) -> float:
    """Seconds after midnight of ``"HH:MM"`` or ``"HH:MM:SS"`` (hours 0–47).

    Raises
    ------
    ValueError
        Not a clock time.
    """
    if not isinstance(text, str):
        raise ValueError(f"not a clock time HH:MM[:SS]: {text!r}")
    m = _CLOCK.fullmatch(text.strip())
    if not m or int(m.group(1)) > _MAX_CLOCK_HOURS:
        raise ValueError(f"not a clock time HH:MM[:SS] (hours 0-{_MAX_CLOCK_HOURS}): {text!r}")
    return int(m.group(1)) * 3600.0 + int(m.group(2)) * 60.0 + float(m.group(3) or 0.0)


def _check_seconds(value: float, shown: object) -> float:
    if not math.isfinite(value):
        raise ValueError(f"must be a finite number of seconds, got {shown!r}")
    if value < 0:
        raise ValueError(f"must be >= 0 s (seconds from the plan's start), got {shown!r}")
    if value > MAX_TIME:
        raise ValueError(f"must be <= {MAX_TIME:g} s, got {shown!r}")
    return value


def parse_release(value: object, *, day_start: float | None = None) -> float:
    """One release time in seconds from the plan's start (see the module docstring).

    Parameters
    ----------
    value
        A number of seconds, or a string holding one or a clock time.
    day_start
        Seconds after midnight of plan time 0 (:func:`parse_clock`); clock times are
        accepted only when it is given.

    Raises
    ------
    ValueError
        With the reason (the caller adds where the value is).
    """
    if isinstance(value, bool):
        raise ValueError(f"must be a number of seconds or a clock time, got {value!r}")
    if isinstance(value, int | float | np.integer | np.floating):
        return _check_seconds(float(value), value)
    if not isinstance(value, str):
        raise ValueError(f"must be a number of seconds or a clock time, got {value!r}")
    text = value.strip()
    if not text:
        raise ValueError("is empty (every package needs a release time when the column is given)")
    if ":" in text:
        clock = parse_clock(text)
        if day_start is None:
            raise ValueError(
                f'clock time {text!r} needs packages.day_start (e.g. day_start = "08:00")'
            )
        if clock < day_start:
            raise ValueError(f"clock time {text!r} is before the day start ({_hms(day_start)})")
        return _check_seconds(clock - day_start, text)
    try:
        number = float(text)
    except ValueError:
        raise ValueError(f"not a number of seconds nor a clock time HH:MM[:SS]: {text!r}") from None
    return _check_seconds(number, text)


def _hms(seconds: float) -> str:
    s = round(seconds)
    return f"{s // 3600:02d}:{s // 60 % 60:02d}:{s % 60:02d}"


def parse_releases(
    values: Sequence[object],
    *,
    where: Callable[[int], str],
    day_start: float | None = None,
) -> np.ndarray:
    """Release times of many packages; every bad one reported in one error.

    Parameters
    ----------
    values
        One value per package (:func:`parse_release`).
    where
        ``where(i)``: the place of value ``i``, starting the problem's sentence
        (``"packages.release[3]"``).
    day_start
        As in :func:`parse_release`.

    Raises
    ------
    InvalidScenarioError
        One problem per bad value.
    """
    out = np.empty(len(values), dtype=np.float64)
    problems = []
    for i, value in enumerate(values):
        try:
            out[i] = parse_release(value, day_start=day_start)
        except ValueError as exc:
            problems.append(f"{where(i)}: {exc}")
    if problems:
        raise InvalidScenarioError(*problems)
    out.setflags(write=False)
    return out


#: Header names (case-insensitive, trimmed) of the release column.
RELEASE_COLUMNS = ("release", "release_s", "release_time")


def load_release_csv(path: str | Path, *, day_start: float | None = None) -> np.ndarray | None:
    """The ``release`` column of a packages CSV, one value per data row; ``None`` if absent.

    The column is found by name, case-insensitive (``release``, ``release_s`` or
    ``release_time``); the rows are those of :func:`uavhitch.scenario.load_packages_csv`
    (one package per data row, in order).

    Raises
    ------
    InvalidScenarioError
        One problem per bad cell, each naming the file, the row (its line number in
        the file) and the column; or the file cannot be read.
    """
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            reader = csv.reader(handle)
            header = next(reader, None)
            if header is None:
                return None
            names = [h.strip().lower() for h in header]
            column = next((names.index(c) for c in RELEASE_COLUMNS if c in names), None)
            if column is None:
                return None
            # blank lines hold no package (csv.DictReader, and so load_packages_csv, skip them)
            rows = [(reader.line_num, row) for row in reader if row]
    except UnicodeDecodeError:
        raise InvalidScenarioError(f"packages.csv: {path} is not a UTF-8 text file") from None
    except OSError as exc:
        raise InvalidScenarioError(f"packages.csv: cannot read {path}: {exc}") from exc
    label = header[column].strip()
    cells = [row[column] if column < len(row) else "" for _, row in rows]
    return parse_releases(
        cells,
        where=lambda i: f"{path}: row {rows[i][0]}, column {label!r}",
        day_start=day_start,
    )
