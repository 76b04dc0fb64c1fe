"""Fewer garbage collections while uavhitch builds and checks large plans.

A city-day plan is millions of small Python objects (subtasks, legs, their dicts and
strings) that live until the plan is written. CPython's cyclic collector runs after
every 700 net allocations and now and then traverses *every* tracked object, so at
100,000 packages it spent about 40 % of the verifier's time and 16 % of the whole
``uavhitch plan`` (user CPU 33.1 / 31.8 s against 27.9 / 26.7 s with collection off,
same peak RSS; BENCHMARKS.md, session 7). :func:`collect_less` raises the thresholds
for the duration of a call and restores them afterwards; reference counting frees
everything that is not in a cycle as before, and cycles are still collected, only
less often.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["THRESHOLDS", "collect_less"]

#: Generation 0 every 100,000 net allocations (CPython's default: 700), generation 1
#: every 50 of those, generation 2 every 1,000 of generation 1 (default: 10 and 10).
THRESHOLDS = (100_000, 50, 1_000)


@contextmanager
def collect_less() -> Iterator[None]:
    """Collect garbage less often inside the ``with`` block (or decorated call).

    Never lowers a threshold the caller set higher; restores the previous thresholds
    on exit, also when the block raises. Nested uses are harmless.
    """
    before = gc.get_threshold()
    gc.set_threshold(*(max(a, b) for a, b in zip(before, THRESHOLDS, strict=True)))
    try:
        yield
    finally:
        gc.set_threshold(*before)
