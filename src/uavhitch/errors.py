"""The exception tree of uavhitch.

Every error that the library raises on purpose derives from :class:`UavHitchError`,
so a caller can catch the whole family at once. Invalid input is also a
:class:`ValueError` and a missing path is also a :class:`LookupError`, so code that
already handles the built-in families keeps working.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

__all__ = [
    "DataUnavailableError",
    "InfeasibleError",
    "InvalidGraphError",
    "InvalidInputError",
    "InvalidScenarioError",
    "NoPathError",
    "PlanInvalidError",
    "SearchTimeoutError",
    "UavHitchError",
    "UnservableError",
]


class UavHitchError(Exception):
    """Root of every error raised on purpose by uavhitch."""


class InvalidInputError(UavHitchError, ValueError):
    """An argument, parameter or file is not valid; the message names the problem."""


class InvalidGraphError(InvalidInputError):
    """A road graph breaks the attribute contract; lists every problem found."""

    def __init__(self, problems: Iterable[str]) -> None:
        self.problems: tuple[str, ...] = tuple(problems)
        if len(self.problems) == 1:
            message = f"invalid road graph: {self.problems[0]}"
        else:
            lines = "\n".join(f"  - {p}" for p in self.problems)
            message = f"invalid road graph ({len(self.problems)} problems):\n{lines}"
        super().__init__(message)

    def __reduce__(self) -> tuple[type, tuple[tuple[str, ...]]]:
        # rebuilt from its problems, not from the message (Dask workers pickle errors)
        return (type(self), (self.problems,))


class InvalidScenarioError(InvalidInputError):
    """A scenario (or its TOML file) is not valid; ``problems`` lists every problem found.

    Each problem is one sentence that starts with the field it is about
    (``"uav.speed: must be a finite number > 0, got -3.0"``). With one problem the
    message is that sentence; with several it names ``source`` (e.g. the file) and
    lists them all, one per line.
    """

    def __init__(self, *problems: str, source: str | None = None) -> None:
        if not problems:
            raise TypeError("InvalidScenarioError needs at least one problem")
        self.problems: tuple[str, ...] = tuple(problems)
        if len(self.problems) == 1:
            message = self.problems[0]
        else:
            where = f"{source}: " if source else ""
            lines = "\n".join(f"  - {p}" for p in self.problems)
            message = f"{where}invalid scenario ({len(self.problems)} problems):\n{lines}"
        self.source = source
        super().__init__(message)

    def __reduce__(self) -> tuple[Any, ...]:
        return (_rebuild_scenario_error, (self.problems, self.source))


def _rebuild_scenario_error(problems: tuple[str, ...], source: str | None) -> InvalidScenarioError:
    return InvalidScenarioError(*problems, source=source)


class InfeasibleError(UavHitchError):
    """The problem has no solution under its constraints (e.g. budgets, capacity)."""


class UnservableError(InfeasibleError):
    """Layer 1 can allocate no package at all; ``reasons`` maps each package to why.

    Raised by :func:`uavhitch.allocation.allocate` (also importable from there).

    Parameters
    ----------
    message
        The error message.
    reasons
        Caller's package index -> reason (as in ``Allocation.excluded_reasons``).
    """

    def __init__(self, message: str, reasons: Mapping[int, str]) -> None:
        super().__init__(message)
        self.reasons: dict[int, str] = {int(g): reasons[g] for g in sorted(reasons)}

    def __reduce__(self) -> tuple[type, tuple[str, dict[int, str]]]:
        return (type(self), (str(self), self.reasons))


class NoPathError(UavHitchError, LookupError):
    """No path between two points satisfies the resource budgets."""


class SearchTimeoutError(UavHitchError, TimeoutError):
    """A search passed its time limit before it could prove a result."""


class PlanInvalidError(UavHitchError):
    """A plan breaks the rules of the plan format; ``violations`` lists them all."""

    def __init__(self, violations: Iterable[str]) -> None:
        self.violations: tuple[str, ...] = tuple(violations)
        n = len(self.violations)
        head = f"plan is invalid ({n} violation{'s' if n != 1 else ''})"
        shown = "\n".join(f"  - {v}" for v in self.violations[:50])
        more = f"\n  ... and {n - 50} more" if n > 50 else ""
        super().__init__(f"{head}:\n{shown}{more}" if n else head)

    def __reduce__(self) -> tuple[type, tuple[tuple[str, ...]]]:
        return (type(self), (self.violations,))


class DataUnavailableError(UavHitchError):
    """Data or an optional dependency needed for this call is not installed."""
