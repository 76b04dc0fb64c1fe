"""The literal types shared across layers, each defined once (with its tuple of values).

Examples
--------
>>> from uavhitch.types import BUDGET_MODES
>>> BUDGET_MODES
('per_leg', 'round_trip')
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Literal, TypeAlias, get_args

__all__ = [
    "BUDGET_MODES",
    "BUS_TIMES",
    "BUS_WAITS",
    "ESTIMATES",
    "INTERCHANGE_METHODS",
    "POLICIES",
    "PRICING_SCHEDULES",
    "WAIT_MODELS",
    "BudgetMode",
    "BusTimes",
    "BusWait",
    "Estimate",
    "InterchangeMethod",
    "PricingSchedule",
    "WaitModel",
]

BudgetMode: TypeAlias = Literal["per_leg", "round_trip"]
"""How the flight budget T̄ applies: ``per_leg`` (the paper: T̄/2 for d→g and for g→d')
or ``round_trip`` (one T̄ for d→g→d')."""
BUDGET_MODES: tuple[BudgetMode, ...] = get_args(BudgetMode)

WaitModel: TypeAlias = Literal["expected_wait", "paper_steady"]
"""W_i from Stage I: one UAV's expected wait E[N] (default) or the paper's steady W̄."""
WAIT_MODELS: tuple[WaitModel, ...] = get_args(WaitModel)

PricingSchedule: TypeAlias = Literal["constrained", "closed_form"]
"""Stage I price schedule: the box-constrained optimum or the paper's closed form."""
PRICING_SCHEDULES: tuple[PricingSchedule, ...] = get_args(PricingSchedule)

BusTimes: TypeAlias = Literal["road", "gtfs"]
"""Travel times of a bus route: road shortest paths, or the GTFS timetable."""
BUS_TIMES: tuple[BusTimes, ...] = get_args(BusTimes)

BusWait: TypeAlias = Literal["timetable", "stage1"]
"""W_i at a bus stop: from the GTFS timetable's headways, or Stage I's pricing."""
BUS_WAITS: tuple[BusWait, ...] = get_args(BusWait)

InterchangeMethod: TypeAlias = Literal["farthest", "kmeans++"]
"""How interchange points are spread over the road network."""
INTERCHANGE_METHODS: tuple[InterchangeMethod, ...] = get_args(InterchangeMethod)

Estimate: TypeAlias = Literal["multimodal", "planner"]
"""Layer 1's passage times: on the full multimodal network (the paper), or with the
planner's own ride limit."""
ESTIMATES: tuple[Estimate, ...] = get_args(Estimate)

POLICIES: Mapping[str, str] = MappingProxyType(
    {
        "open_loop": "the plan's commands, FCFS queues (baseline)",
        "ordered": "planned order of UAVs at every interchange kept (ADG)",
        "replan": "rolling-horizon CABPS re-planning with Layer 1 in the loop",
    }
)
"""The execution policies by name (:mod:`uavhitch.execute`), each with one line on what
it does (read-only); here so that the command line lists them without importing the
executor."""
