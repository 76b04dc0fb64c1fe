"""uavhitch: UAV package delivery with rides on crowdsourced ground vehicles.

Implements, and goes beyond, Lu, Yu and Wang, "Incentive Mechanism and Path Planning
for UAV Hitching over Traffic Networks": Stage I dynamic pricing of rides, Stage II
Layer 1 task allocation (minimum connecting tours) and Layer 2 conflict-free path
finding over flight and ride edges, an independent plan verifier, a stochastic
execution simulation and the paper's experiments.

``import uavhitch as uh`` gives the user's API: build a network and a scenario
(:func:`build_network`, :func:`make_scenario`, :func:`load_scenario`), plan it
(:func:`solve` → :class:`Solution`), check, save and replay the plan
(:func:`check_plan`, :func:`write_plan`, :func:`read_plan`, :func:`plot_plan`), and
execute it with random vehicles (:func:`simulate_plan`, :func:`execute_plan`).
Every name is also in its own module (``uavhitch.solver``, ``uavhitch.scenario``, ...);
they load on first use, so ``import uavhitch`` stays cheap.

Examples
--------
>>> import uavhitch as uh
>>> net = uh.build_network("coquimbo", n_interchanges=10, n_routes=5, seed=0)
>>> scenario = uh.make_scenario(net, n_depots=2, n_packages=6, n_uavs=2, seed=0)
>>> solution = uh.solve(scenario)
>>> print(solution.summary().splitlines()[3])
delivered   6 of 6, failed 0
"""

from __future__ import annotations

import importlib
import logging
from typing import TYPE_CHECKING, Any

from uavhitch._version import __version__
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

if TYPE_CHECKING:  # the same names as _LAZY, for type checkers and IDEs
    from uavhitch.allocation import Allocation, allocate
    from uavhitch.execute import execute_plan
    from uavhitch.plan import Plan, read_plan, write_plan
    from uavhitch.planning import PLANNERS, PlannerOptions, PlannerSpec
    from uavhitch.plotting.plan import plot_plan
    from uavhitch.pricing import PricingParams
    from uavhitch.scenario import (
        Scenario,
        UavParams,
        build_network,
        load_scenario,
        make_scenario,
        save_scenario,
    )
    from uavhitch.simulate import SimulationResult, alpha_by_interchange, simulate_plan
    from uavhitch.solver import DeliveryStatus, Solution, StageSeconds, solve
    from uavhitch.verify import VerificationReport, check_plan, verify_plan

#: Public name -> the module that defines it (imported on first access).
_LAZY: dict[str, str] = {
    "Allocation": "uavhitch.allocation",
    "allocate": "uavhitch.allocation",
    "execute_plan": "uavhitch.execute",
    "plot_plan": "uavhitch.plotting.plan",
    "Plan": "uavhitch.plan",
    "read_plan": "uavhitch.plan",
    "write_plan": "uavhitch.plan",
    "PLANNERS": "uavhitch.planning",
    "PlannerOptions": "uavhitch.planning",
    "PlannerSpec": "uavhitch.planning",
    "PricingParams": "uavhitch.pricing",
    "Scenario": "uavhitch.scenario",
    "UavParams": "uavhitch.scenario",
    "build_network": "uavhitch.scenario",
    "load_scenario": "uavhitch.scenario",
    "make_scenario": "uavhitch.scenario",
    "save_scenario": "uavhitch.scenario",
    "SimulationResult": "uavhitch.simulate",
    "alpha_by_interchange": "uavhitch.simulate",
    "simulate_plan": "uavhitch.simulate",
    "DeliveryStatus": "uavhitch.solver",
    "Solution": "uavhitch.solver",
    "StageSeconds": "uavhitch.solver",
    "solve": "uavhitch.solver",
    "VerificationReport": "uavhitch.verify",
    "check_plan": "uavhitch.verify",
    "verify_plan": "uavhitch.verify",
}

__all__ = [
    "PLANNERS",
    "Allocation",
    "DataUnavailableError",
    "DeliveryStatus",
    "InfeasibleError",
    "InvalidGraphError",
    "InvalidInputError",
    "InvalidScenarioError",
    "NoPathError",
    "Plan",
    "PlanInvalidError",
    "PlannerOptions",
    "PlannerSpec",
    "PricingParams",
    "Scenario",
    "SearchTimeoutError",
    "SimulationResult",
    "Solution",
    "StageSeconds",
    "UavHitchError",
    "UavParams",
    "VerificationReport",
    "__version__",
    "allocate",
    "alpha_by_interchange",
    "build_network",
    "check_plan",
    "execute_plan",
    "load_scenario",
    "make_scenario",
    "plot_plan",
    "read_plan",
    "save_scenario",
    "simulate_plan",
    "solve",
    "verify_plan",
    "write_plan",
]


def __getattr__(name: str) -> Any:
    """Import a public name's module on first use (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'uavhitch' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


# Library code never configures logging; only the CLI attaches handlers.
logging.getLogger(__name__).addHandler(logging.NullHandler())
