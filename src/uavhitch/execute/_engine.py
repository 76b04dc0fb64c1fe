"""The discrete-event core of the executor: UAVs, interchanges, queues, realised legs.

The engine moves every UAV through the legs of its current subtask: a flight takes its
planned duration; a ride first asks to board its interchange, which admits it when the
policy allows (:meth:`Policy.pick`) and fewer than ``capacity`` UAVs occupy it, then
draws the realised wait from the wait model, occupies the interchange until a vehicle
takes it, and rides for the route's vehicle time. A UAV that cannot board waits (a
``hold`` in the executed plan: occupying nothing, using no flight). The policy chooses
each UAV's next subtask and its legs (:meth:`Policy.next_job`) and may react to events:
a UAV reaching its package (:meth:`Policy.on_reach`, which may re-plan the way back)
or a full interchange (:meth:`Policy.on_queue`, which may re-route it from there). A
subtask with ``not_before`` (a ground hold) waits at its depot until then. Capacity
holds by construction, whatever the policy.

At equal times a vehicle's departure (freeing a slot) is handled before a UAV's
request, then late-ride checks, then the policy's periodic tick.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from uavhitch.execute.waits import WaitSource
from uavhitch.geometry import carry_geometry
from uavhitch.plan import Failure, FlyLeg, HoldLeg, Leg, Plan, RideLeg, Subtask, UavSchedule

__all__ = ["Engine", "Job", "Policy", "UavState"]

_RELEASE, _READY, _LATE, _TICK = 0, 1, 2, 3


@dataclass
class Job:
    """One subtask to execute: where from and to, and its legs in planned times.

    ``legs`` is ``None`` until a re-planning policy has planned it. ``duration`` is
    the planned duration of the subtask from ``depot_from`` (``None``: not planned).
    """

    depot_from: str
    package: str | None
    depot_to: str
    legs: list[Leg] | None = None
    duration: float | None = None
    release: float | None = None
    """The package's release time: the subtask starts no earlier."""
    not_before: float | None = None
    """Ground hold: the UAV waits at the depot and leaves no earlier (the legs are
    planned from then)."""


@dataclass
class UavState:
    """What the engine knows about one UAV while it executes."""

    index: int
    id: str
    agenda: list[Job]
    depot: str
    start: float
    cur: Job | None = None
    leg_i: int = 0
    sub_start: float = 0.0
    legs_done: list[Leg] = field(default_factory=list)
    reach: float = math.nan
    subtasks: list[Subtask] = field(default_factory=list)
    shift: float = 0.0  # realised - planned time at the start of the current leg
    leg_started: float = 0.0
    hold_at: str | None = None
    hold_start: float = 0.0
    request: tuple[str, float] | None = None  # (interchange, time asked to board)
    boarded: tuple[str, float, int] | None = None  # (interchange, board time, ride number)
    rides: int = 0  # rides requested so far
    idle: bool = False
    at_package: bool = False  # just reached the package of the current subtask
    deliveries: list[float] = field(default_factory=list)

    def projected_ready(self, now: float) -> float:
        """Expected end of the current subtask (now when idle), from its planned legs."""
        if self.cur is None or not self.cur.legs:
            return now
        legs = self.cur.legs
        end = legs[-1].finish
        if self.leg_i >= len(legs):
            return now
        leg = legs[self.leg_i]
        expected_finish = max(self.leg_started + (leg.finish - leg.begin), now)
        return end + max(self.shift, expected_finish - leg.finish)


class Policy(Protocol):
    """How the executor decides (see :mod:`uavhitch.execute.policies`)."""

    name: str
    replay_holds: bool

    def setup(self, engine: Engine) -> None: ...

    def next_job(self, engine: Engine, n: int, t: float) -> Job | None: ...

    def pick(self, engine: Engine, node: str, queue: list[int]) -> int | None: ...

    def on_board(self, engine: Engine, n: int, node: str, t: float) -> None: ...

    def on_subtask_end(self, engine: Engine, n: int, t: float) -> None: ...

    def on_reach(self, engine: Engine, n: int, t: float) -> None: ...

    def on_queue(self, engine: Engine, n: int, t: float) -> bool: ...

    def on_late(self, engine: Engine, n: int, t: float) -> None: ...

    def on_tick(self, engine: Engine, t: float) -> None: ...


class Engine:
    """One executed run of ``plan`` under ``policy`` with realised waits from ``waits``."""

    def __init__(
        self,
        plan: Plan,
        policy: Policy,
        waits: WaitSource,
        *,
        seed: int,
        run: int,
        tick: float | None = None,
        late_after: float | None = None,
    ) -> None:
        self.plan = plan
        self.policy = policy
        self.waits = waits
        self.seed = seed
        self.run_index = run
        self.tick = tick
        self.late_after = late_after
        self.capacity = plan.params.capacity
        self.interchanges = [k for k, n in plan.nodes.items() if n.kind == "interchange"]
        self._inter_index = {k: j for j, k in enumerate(self.interchanges)}
        self._rngs: dict[str, np.random.Generator] = {}
        self.occupied: dict[str, int] = {}
        self.queues: dict[str, list[int]] = {}
        self.events: list[tuple[float, int, int, int, int]] = []
        self._seq = 0
        self.failed: list[Failure] = list(plan.failed)
        self.total_wait = 0.0
        self.total_payment = 0.0
        self.waits_drawn: list[float] = []
        self.replans = 0
        self.moves = 0
        self.reroutes = 0
        self.ground_hold = 0.0
        self.now = 0.0
        self.uavs: list[UavState] = []
        for k, u in enumerate(plan.uavs):
            agenda = [
                Job(
                    s.depot_from,
                    s.package,
                    s.depot_to,
                    list(s.legs),
                    s.end - s.start,
                    None if s.package is None else plan.nodes[s.package].release,
                )
                for s in u.subtasks
            ]
            depot = u.subtasks[0].depot_from if u.subtasks else ""
            start = u.subtasks[0].start if u.subtasks else 0.0
            self.uavs.append(UavState(k, u.id, agenda, depot, start))

    # ------------------------------------------------------------ events
    def push(self, t: float, kind: int, n: int, token: int = 0) -> None:
        heapq.heappush(self.events, (t, kind, self._seq, n, token))
        self._seq += 1

    def wake(self, n: int, t: float) -> None:
        """Start an idle UAV again (a policy gave it new work)."""
        u = self.uavs[n]
        if u.idle:
            u.idle = False
            self.push(t, _READY, n)

    def rng(self, node: str) -> np.random.Generator:
        g = self._rngs.get(node)
        if g is None:
            seq = np.random.SeedSequence([self.seed, self.run_index, self._inter_index[node]])
            g = self._rngs[node] = np.random.default_rng(seq)
        return g

    def run(self) -> Plan:
        """Execute to the end and return the executed run as a plan."""
        self.policy.setup(self)
        for u in self.uavs:
            if u.agenda:
                self.push(u.start, _READY, u.index)
            else:
                u.idle = True
        if self.tick is not None and any(u.agenda for u in self.uavs):
            self.push(self.tick, _TICK, -1)
        while self.events:
            t, kind, _, n, token = heapq.heappop(self.events)
            self.now = t
            if kind == _RELEASE:
                self._release(n, t)
            elif kind == _READY:
                self._advance(n, t)
            elif kind == _LATE:
                u = self.uavs[n]
                if u.boarded is not None and u.boarded[2] == token:
                    self.policy.on_late(self, n, t)
            else:
                self.policy.on_tick(self, t)
                busy = any(not u.idle for u in self.uavs)
                if busy and self.tick is not None:
                    self.push(t + self.tick, _TICK, -1)
        stuck = [u.id for u in self.uavs if not u.idle]
        if stuck:  # pragma: no cover - a policy bug, never a property of the input
            raise RuntimeError(f"execution ended with UAVs {stuck} still busy (deadlock)")
        return self._executed_plan()

    # ------------------------------------------------------------ UAVs
    def _advance(self, n: int, t: float) -> None:
        u = self.uavs[n]
        while True:
            if u.cur is None:
                release = u.agenda[0].release if u.agenda else None
                if release is not None and t < release:
                    self.push(release, _READY, n)  # wait at the depot for the package
                    return
                job = self.policy.next_job(self, n, t)
                if job is None:
                    u.idle = True
                    return
                if not job.legs:  # a no-op reposition
                    continue
                u.cur, u.leg_i, u.sub_start, u.legs_done = job, 0, t, []
                u.reach = math.nan
                if job.not_before is not None and job.not_before > t:
                    # a ground hold: wait at the depot, leave when the legs say
                    self.ground_hold += job.not_before - t
                    u.sub_start = job.not_before
                    u.shift, u.leg_started = 0.0, job.not_before
                    self.push(job.not_before, _READY, n)
                    return
            job = u.cur
            assert job.legs is not None
            if u.at_package:
                u.at_package = False
                self.policy.on_reach(self, n, t)  # may re-plan the way back
            if u.leg_i >= len(job.legs):
                self._finish_subtask(u, t)
                self.policy.on_subtask_end(self, n, t)
                continue
            leg = job.legs[u.leg_i]
            u.shift = t - leg.begin
            u.leg_started = t
            if isinstance(leg, FlyLeg):
                arrive = t + (leg.arrive - leg.depart)
                self._flush_hold(u, t)
                u.legs_done.append(FlyLeg(leg.from_, leg.to, t, arrive))
                if leg.to == job.package:
                    u.reach = arrive
                    u.at_package = True
                u.leg_i += 1
                self.push(arrive, _READY, n)
                return
            if isinstance(leg, HoldLeg):
                u.leg_i += 1
                duration = leg.end - leg.start
                if self.policy.replay_holds and duration > 0:
                    if u.hold_at != leg.at:
                        self._flush_hold(u, t)
                        u.hold_at, u.hold_start = leg.at, t
                    self.push(t + duration, _READY, n)
                    return
                continue
            # a ride: ask to board
            node = leg.from_
            full = self.occupied.get(node, 0) >= self.capacity or bool(self.queues.get(node))
            if full and self.policy.on_queue(self, n, t):
                continue  # the policy re-routed the UAV around the queue
            if u.hold_at is not None and u.hold_at != node:
                self._flush_hold(u, t)
            if u.hold_at is None:
                u.hold_at, u.hold_start = node, t
            u.request = (node, t)
            u.rides += 1
            self.queues.setdefault(node, []).append(n)
            self.try_board(node, t)
            return

    def _flush_hold(self, u: UavState, t: float) -> None:
        if u.hold_at is not None and t > u.hold_start:
            u.legs_done.append(HoldLeg(u.hold_at, u.hold_start, t))
        u.hold_at = None

    def _finish_subtask(self, u: UavState, t: float) -> None:
        job = u.cur
        assert job is not None
        self._flush_hold(u, t)
        u.subtasks.append(
            Subtask(job.depot_from, job.package, job.depot_to, u.sub_start, t, tuple(u.legs_done))
        )
        if job.package is not None and math.isfinite(u.reach):
            u.deliveries.append(u.reach - u.sub_start)
        u.depot = job.depot_to
        u.cur = None

    def try_board(self, node: str, t: float) -> None:
        """Board queued UAVs at ``node`` while the policy allows and a slot is free."""
        queue = self.queues.get(node)
        while queue and self.occupied.get(node, 0) < self.capacity:
            k = self.policy.pick(self, node, queue)
            if k is None:
                return
            n = queue.pop(k)
            self._board(n, node, t)

    def _board(self, n: int, node: str, t: float) -> None:
        u = self.uavs[n]
        assert u.cur is not None and u.cur.legs is not None
        leg = u.cur.legs[u.leg_i]
        assert isinstance(leg, RideLeg)
        self.occupied[node] = self.occupied.get(node, 0) + 1
        self._flush_hold(u, t)
        u.request = None
        draw = self.waits.draw(node, leg.route, t, self.rng(node))
        self.total_wait += draw.seconds
        self.total_payment += draw.price
        self.waits_drawn.append(draw.seconds)
        u.boarded = (node, t, u.rides)
        u.cur.legs[u.leg_i] = RideLeg(
            leg.route,
            leg.from_,
            leg.to,
            leg.board,
            leg.depart,
            leg.arrive,
            slots=draw.slots,
        )
        self.push(t + draw.seconds, _RELEASE, n)
        if self.late_after is not None:
            self.push(t + self.waits.expected(node) + self.late_after, _LATE, n, u.rides)
        self.policy.on_board(self, n, node, t)

    def _release(self, n: int, t: float) -> None:
        u = self.uavs[n]
        assert u.cur is not None and u.cur.legs is not None and u.boarded is not None
        node, board, _ = u.boarded
        u.boarded = None
        leg = u.cur.legs[u.leg_i]
        assert isinstance(leg, RideLeg)
        self.occupied[node] -= 1
        arrive = t + (leg.arrive - leg.depart)
        u.legs_done.append(RideLeg(leg.route, leg.from_, leg.to, board, t, arrive, slots=leg.slots))
        u.leg_i += 1
        self.push(arrive, _READY, n)
        self.try_board(node, t)

    # ------------------------------------------------------------ result
    def _executed_plan(self) -> Plan:
        uavs = [UavSchedule(u.id, tuple(u.subtasks)) for u in self.uavs]
        holds = [
            leg.end - leg.start
            for u in self.uavs
            for s in u.subtasks
            for leg in s.legs
            if isinstance(leg, HoldLeg)
        ]
        deliveries = [d for u in self.uavs for d in u.deliveries]
        planned = self.plan.metrics
        extra: dict[str, float | int] = {
            "mean_delivery_time": float(np.mean(deliveries)) if deliveries else 0.0,
            "rides": len(self.waits_drawn),
            "total_wait_time": self.total_wait,
            "total_hold_time": float(sum(holds)),
            "payment": self.total_payment,
            "planned_makespan": float(planned["makespan"]),
            "replans": self.replans,
            "moves": self.moves,
            "reroutes": self.reroutes,
            "ground_hold_time": self.ground_hold,
        }
        execution: dict[str, Any] = {
            "policy": self.policy.name,
            "seed": self.seed,
            "run": self.run_index,
        }
        if self.waits.slot_seconds is not None:
            execution["slot_seconds"] = self.waits.slot_seconds
        failed = sorted(self.failed, key=lambda f: f.package)
        executed = Plan.build(
            planner=self.plan.planner,
            params=self.plan.params,
            nodes=self.plan.nodes,
            routes=self.plan.routes,
            uavs=uavs,
            failed=failed,
            extra_metrics=extra,
            execution=execution,
        )
        # the executed run keeps the plan's map: CRS, lon/lat, road, ride road paths
        return carry_geometry(self.plan, executed)


def ride_ranks(plan: Plan) -> Mapping[tuple[int, int], int]:
    """The planned order of boardings at each interchange (the ADG's type-2 edges).

    Key ``(uav index, ride number)`` (rides counted from 1 in the UAV's planned order),
    value the rank of that boarding among all boardings of its interchange, ordered by
    planned board time, then UAV index.
    """
    by_node: dict[str, list[tuple[float, int, int]]] = {}
    for n, u in enumerate(plan.uavs):
        k = 0
        for s in u.subtasks:
            for leg in s.legs:
                if isinstance(leg, RideLeg):
                    k += 1
                    by_node.setdefault(leg.from_, []).append((leg.board, n, k))
    ranks: dict[tuple[int, int], int] = {}
    for rows in by_node.values():
        rows.sort()
        for r, (_, n, k) in enumerate(rows):
            ranks[(n, k)] = r
    return ranks
