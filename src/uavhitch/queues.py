"""Where a plan queues: every interchange's boardings, occupancy and the holds before it.

At city scale a plan's makespan is set by a few interchanges that hold one UAV at a
time (capacity C̄) and are busy from their first boarding to their last departure:
at 10,000 packages × 1,000 UAVs on the full Coquimbo network, four interchanges are
occupied 96–100 % of that span, and the ride subtasks queue in front of them
(BENCHMARKS.md, "Session 9"). :func:`interchange_load` reads this from a plan alone
(a :class:`uavhitch.plan.Plan`, planned or read from a file), so that an operator sees
which interchanges to relieve (a second vehicle pickup point, a lower wait) and a
researcher sees whether a planner's schedule is limited by them.

For interchange ``i`` (plan rules 6 and 8, docs/plan-format.md): a boarding occupies
``i`` during ``[board, depart)``; ``occupied_s`` sums those intervals, ``span_s`` runs
from the first boarding to the last departure, and ``saturation = occupied_s / (C̄
span_s)`` is the fraction of that span the capacity is in use (at most 1 in a plan
that verifies, up to the verifier's tolerance). ``held_s`` sums the holds a UAV makes
after its previous ride (or the subtask's start) and before boarding at ``i``: the
time it queues for ``i`` (a hold occupies nothing, rule 5).
"""

from __future__ import annotations

from dataclasses import dataclass

from uavhitch.errors import InvalidInputError
from uavhitch.plan import Plan

__all__ = ["InterchangeLoad", "interchange_load"]


@dataclass(frozen=True)
class InterchangeLoad:
    """One interchange's use in a plan (module docstring).

    Attributes
    ----------
    interchange
        The node id.
    boardings
        Ride legs that board there.
    occupied_s
        Seconds of occupancy, ``sum(depart - board)``.
    first_board_s, last_depart_s
        The first boarding and the last departure there, seconds.
    held_s
        Seconds of holds made before boarding there.
    capacity
        The plan's C̄.
    """

    interchange: str
    boardings: int
    occupied_s: float
    first_board_s: float
    last_depart_s: float
    held_s: float
    capacity: int

    @property
    def span_s(self) -> float:
        """From the first boarding to the last departure, seconds."""
        return self.last_depart_s - self.first_board_s

    @property
    def saturation(self) -> float:
        """``occupied_s / (capacity × span_s)``; 0 for an empty span."""
        span = self.span_s
        return self.occupied_s / (self.capacity * span) if span > 0 else 0.0

    def to_dict(self) -> dict[str, float | int | str]:
        """The numbers, JSON-ready."""
        return {
            "interchange": self.interchange,
            "boardings": self.boardings,
            "occupied_s": self.occupied_s,
            "first_board_s": self.first_board_s,
            "last_depart_s": self.last_depart_s,
            "span_s": self.span_s,
            "saturation": self.saturation,
            "held_s": self.held_s,
        }


def interchange_load(plan: Plan) -> list[InterchangeLoad]:
    """Every interchange where the plan boards, busiest (most occupied) first.

    Ties are broken by the node id, so the order is deterministic.

    Raises
    ------
    InvalidInputError
        ``plan`` is not a :class:`~uavhitch.plan.Plan`.

    Examples
    --------
    >>> from uavhitch.plan import (Plan, PlanNode, PlanParams, PlanRoute, RideLeg,
    ...     FlyLeg, HoldLeg, Subtask, UavSchedule)
    >>> nodes = {"d": PlanNode("depot", 0.0, 0.0), "i": PlanNode("interchange",
    ...     1.0, 0.0, wait=10.0), "j": PlanNode("interchange", 9.0, 0.0, wait=10.0),
    ...     "g": PlanNode("package", 10.0, 0.0)}
    >>> def sub(hold):
    ...     legs = [FlyLeg("d", "i", 0.0, 1.0)]
    ...     if hold:
    ...         legs.append(HoldLeg("i", 1.0, 1.0 + hold))
    ...     legs += [RideLeg("r", "i", "j", 1.0 + hold, 11.0 + hold, 20.0 + hold),
    ...              FlyLeg("j", "g", 20.0 + hold, 21.0 + hold),
    ...              FlyLeg("g", "d", 21.0 + hold, 31.0 + hold)]
    ...     return Subtask("d", "g", "d", 0.0, 31.0 + hold, tuple(legs))
    >>> plan = Plan.build(planner="x", params=PlanParams(1.0, 100.0, "per_leg", 1),
    ...     nodes=nodes, routes={"r": PlanRoute(("i", "j"), (0.0, 9.0))},
    ...     uavs=[UavSchedule("u0", (sub(0.0),)), UavSchedule("u1", (sub(10.0),))],
    ...     failed=[])
    >>> (load,) = interchange_load(plan)
    >>> load.interchange, load.boardings, load.occupied_s, load.held_s, load.saturation
    ('i', 2, 20.0, 10.0, 1.0)
    """
    if not isinstance(plan, Plan):
        raise InvalidInputError(f"plan must be a Plan, got {type(plan).__name__}")
    acc: dict[str, list[float]] = {}  # boardings, occupied, first, last, held
    for uav in plan.uavs:
        for sub in uav.subtasks:
            pending = 0.0
            for leg in sub.legs:
                if leg.kind == "hold":
                    pending += leg.end - leg.start
                elif leg.kind == "ride":
                    a = acc.setdefault(leg.from_, [0, 0.0, leg.board, leg.depart, 0.0])
                    a[0] += 1
                    a[1] += leg.depart - leg.board
                    a[2] = min(a[2], leg.board)
                    a[3] = max(a[3], leg.depart)
                    a[4] += pending
                    pending = 0.0
    cap = int(plan.params.capacity)
    out = [
        InterchangeLoad(i, int(a[0]), float(a[1]), float(a[2]), float(a[3]), float(a[4]), cap)
        for i, a in acc.items()
    ]
    out.sort(key=lambda x: (-x.occupied_s, x.interchange))
    return out
