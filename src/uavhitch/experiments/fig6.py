"""Placeholder: written against uavhitch.planning once it exists."""

from __future__ import annotations

from uavhitch.experiments.runner import Experiment

EXPERIMENT = Experiment(
    name="fig6",
    runner="uavhitch.experiments.fig6:run",
    parameters={},
    requires=("uavhitch.planning:plan_scenario",),
)
