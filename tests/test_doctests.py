"""The ``Examples`` sections of the docstrings run and give what they show."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "uavhitch",
    "uavhitch.allocation",
    "uavhitch.experiments",
    "uavhitch.experiments.runner",
    "uavhitch.network.projection",
    "uavhitch.planning.planner",
    "uavhitch.planning.search",
    "uavhitch.pricing",
    "uavhitch.pricing.interchanges",
    "uavhitch.queues",
    "uavhitch.scenario",
    "uavhitch.scenario.build",
    "uavhitch.solver",
    "uavhitch.types",
    "uavhitch.verify",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{name} has no examples"
    assert result.failed == 0
