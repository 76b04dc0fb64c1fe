"""Collect every problem of a scenario before raising (private)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from uavhitch.errors import InvalidScenarioError

T = TypeVar("T")


class Problems:
    """The problems found so far; :meth:`raise_if_any` raises them all in one error.

    A check is any callable that raises :class:`~uavhitch.errors.InvalidScenarioError`;
    :meth:`check` runs it, records what it raised and goes on.
    """

    def __init__(self) -> None:
        self._items: list[str] = []

    def __bool__(self) -> bool:
        return bool(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def add(self, problem: str) -> None:
        """Record one problem (a sentence that starts with its field)."""
        self._items.append(problem)

    def check(self, func: Callable[..., T], *args: object, **kwargs: object) -> T | None:
        """``func(*args, **kwargs)``, or ``None`` after recording the problems it raised."""
        try:
            return func(*args, **kwargs)
        except InvalidScenarioError as exc:
            self._items.extend(exc.problems)
            return None

    def raise_if_any(self, *, source: str | None = None) -> None:
        """Raise one :class:`~uavhitch.errors.InvalidScenarioError` listing every problem."""
        if self._items:
            raise InvalidScenarioError(*self._items, source=source)
