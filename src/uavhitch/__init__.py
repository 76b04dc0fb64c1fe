"""uavhitch: UAV package delivery with rides on crowdsourced ground vehicles.

Implements, and goes beyond, Lu, Yu and Wang, "Incentive Mechanism and Path Planning
for UAV Hitching over Traffic Networks": Stage I dynamic pricing of rides, Stage II
Layer 1 task allocation (minimum connecting tours) and Layer 2 conflict-free path
finding over flight and ride edges, an independent plan verifier, a stochastic
execution simulation and the paper's experiments.
"""

from __future__ import annotations

import logging

from uavhitch.errors import (
    DataUnavailableError,
    InfeasibleError,
    InvalidGraphError,
    InvalidInputError,
    InvalidScenarioError,
    NoPathError,
    PlanInvalidError,
    SearchTimeoutError,
    UavHitchError,
)

__version__ = "0.1.0"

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
    "__version__",
]

# Library code never configures logging; only the CLI attaches handlers.
logging.getLogger(__name__).addHandler(logging.NullHandler())
