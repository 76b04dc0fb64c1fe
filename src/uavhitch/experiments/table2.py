"""Placeholder: written against uavhitch.planning once it exists."""

from __future__ import annotations

from uavhitch.experiments.runner import Experiment

EXPERIMENT = Experiment(
    name="table2",
    runner="uavhitch.experiments.table2:run",
    parameters={},
    requires=("uavhitch.planning:plan_scenario",),
)
