"""The bundled planners, registered by name as :class:`~uavhitch.planning.PlannerSpec`.

Choose a planner by name (:func:`get_planner`) or pass a spec or a planner function
(:func:`resolve_planner`); nothing here is changed at run time: a custom planner joins a
run by being passed, as a :class:`~uavhitch.planning.PlannerSpec` when Layer 1 must know
its ride limit.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from uavhitch.errors import InvalidInputError
from uavhitch.planning.cabps import plan_cabps
from uavhitch.planning.cbs import plan_cbs
from uavhitch.planning.direct import plan_direct
from uavhitch.planning.planner import Planner, PlannerSpec
from uavhitch.planning.single_hop import plan_single_hop

__all__ = ["PLANNERS", "get_planner", "resolve_planner"]

PLANNERS: Mapping[str, PlannerSpec] = MappingProxyType(
    {
        spec.name: spec
        for spec in (
            PlannerSpec("direct", plan_direct, max_rides=0),  # flight network (Sec. V-A)
            PlannerSpec("single_hop", plan_single_hop, max_rides=1),  # Algorithm 3
            PlannerSpec("cabps", plan_cabps),  # Algorithm 4, multi-hop
            PlannerSpec("cbs", plan_cbs),  # the paper's optimal baseline
        )
    }
)
"""The bundled planners by name (read-only)."""


def get_planner(name: str) -> PlannerSpec:
    """The planner registered under ``name``; :class:`InvalidInputError` lists the known ones."""
    try:
        return PLANNERS[name]
    except (KeyError, TypeError):
        known = ", ".join(sorted(PLANNERS))
        raise InvalidInputError(f"unknown planner {name!r}; known planners: {known}") from None


def resolve_planner(planner: str | PlannerSpec | Planner) -> PlannerSpec:
    """The spec of a planner given by name, as a spec, or as a bare planner function.

    A bundled planner's function resolves to its registered spec; any other function
    gets a spec named after it (``__name__``) with no ride limit.
    """
    if isinstance(planner, str):
        return get_planner(planner)
    if isinstance(planner, PlannerSpec):
        return planner
    for spec in PLANNERS.values():
        if spec.plan is planner:
            return spec
    if not callable(planner):
        raise InvalidInputError(
            f"planner must be a name, a PlannerSpec or a planner function, got {planner!r}"
        )
    return PlannerSpec(str(getattr(planner, "__name__", "custom")), planner)
