"""Placeholder: written against uavhitch.planning once it exists."""

from __future__ import annotations

from uavhitch.experiments.runner import Experiment

EXPERIMENT = Experiment(
    name="fig8",
    runner="uavhitch.experiments.fig8:run",
    parameters={},
    requires=("uavhitch.planning:plan_scenario",),
)
