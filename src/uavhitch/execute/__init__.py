"""Execute a plan against random vehicles, with a policy that reacts (issue 13).

:func:`execute_plan` runs one plan once: an event-driven simulation in which every
UAV flies its legs, asks to board at interchanges (capacity enforced, queueing when
full), waits a *realised* time for a vehicle (:mod:`uavhitch.execute.waits`: the
Stage I model, or the plan's expected waits with zero variance) and rides on. The
policy (:mod:`uavhitch.execute.policies`: ``open_loop``, ``ordered``, ``replan``)
decides the order at interchanges and the subtasks that come next. The result is an
executed run in the plan format — realised times, queues as ``hold`` legs, each
ride's realised wait and slot count, an ``execution`` object — that
:func:`uavhitch.verify.verify_plan` checks like any plan (capacity and flight budget
included). :func:`uavhitch.simulate.simulate_plan` repeats it over many paired runs.

Examples
--------
>>> from uavhitch.execute import FixedWaits, execute_plan
>>> from uavhitch.plan import FlyLeg, Plan, PlanNode, PlanParams, Subtask, UavSchedule
>>> legs = (FlyLeg("d0", "g0", 0.0, 50.0), FlyLeg("g0", "d0", 50.0, 100.0))
>>> plan = Plan.build(
...     planner="handmade",
...     params=PlanParams(10.0, 200.0, "per_leg", 1),
...     nodes={"d0": PlanNode("depot", 0.0, 0.0), "g0": PlanNode("package", 300.0, 400.0)},
...     routes={},
...     uavs=[UavSchedule("u0", (Subtask("d0", "g0", "d0", 0.0, 100.0, legs),))],
...     failed=[],
... )
>>> execute_plan(plan, policy="ordered", waits=FixedWaits({})).makespan
100.0
"""

from __future__ import annotations

from dataclasses import dataclass

from uavhitch.execute._engine import Engine
from uavhitch.execute.policies import POLICIES, ReplanOptions, make_policy
from uavhitch.execute.space import PlanIndex, space_from_plan
from uavhitch.execute.waits import (
    FixedWaits,
    StageIWaits,
    TimetableWaits,
    WaitDraw,
    WaitSampler,
    WaitSource,
)
from uavhitch.passage import PassageTimes
from uavhitch.plan import Plan

__all__ = [
    "POLICIES",
    "ExecutionContext",
    "FixedWaits",
    "PlanIndex",
    "ReplanOptions",
    "StageIWaits",
    "TimetableWaits",
    "WaitDraw",
    "WaitSampler",
    "WaitSource",
    "execute_plan",
    "execution_context",
    "space_from_plan",
]


@dataclass(frozen=True, eq=False)
class ExecutionContext:
    """What re-planning needs about a plan, computed once for many runs.

    ``index`` is the plan's search space (:func:`space_from_plan`), ``times`` Layer 1's
    passage-time estimates in it (:func:`uavhitch.solver.passage_times`).
    """

    index: PlanIndex
    times: PassageTimes


def execution_context(plan: Plan) -> ExecutionContext:
    """The search space and Layer 1 estimates of ``plan`` (for the ``replan`` policy).

    The estimates follow the rule :func:`uavhitch.solve` uses
    (:func:`uavhitch.solver.passage_times`).
    """
    from uavhitch.solver import passage_times

    index = space_from_plan(plan)
    return ExecutionContext(index, passage_times(index.space))


def execute_plan(
    plan: Plan,
    *,
    policy: str = "open_loop",
    waits: WaitSource,
    seed: int = 0,
    run: int = 0,
    options: ReplanOptions | None = None,
    context: ExecutionContext | None = None,
) -> Plan:
    """Execute ``plan`` once and return the executed run as a plan.

    Parameters
    ----------
    plan
        The plan to execute (it should be valid).
    policy
        A name from :data:`POLICIES`.
    waits
        The wait model: :class:`StageIWaits` (random vehicles) or :class:`FixedWaits`.
    seed, run
        The random streams are those of ``(seed, run, interchange)``: the same run index
        gets the same draws under every policy (paired comparison).
    options
        Options of the ``replan`` policy.
    context
        Precomputed :func:`execution_context` (``replan`` only; computed if omitted).

    Returns
    -------
    Plan
        Realised times; its ``execution`` names the policy, seed and run; metrics add
        ``planned_makespan``, ``total_wait_time``, ``total_hold_time`` (queueing and
        replayed holds), ``payment``, ``rides``, ``replans`` and ``moves``.

    Raises
    ------
    InvalidInputError
        An unknown policy or bad options; an interchange the waits know nothing of.
    """
    options = options or ReplanOptions()
    if policy == "replan" and context is None:
        context = execution_context(plan)
    pol = make_policy(
        policy,
        index=None if context is None else context.index,
        times=None if context is None else context.times,
        options=options,
    )
    replanning = policy == "replan" and options.reallocate
    engine = Engine(
        plan,
        pol,
        waits,
        seed=seed,
        run=run,
        tick=options.interval if replanning else None,
        late_after=options.late_after if replanning else None,
    )
    return engine.run()
