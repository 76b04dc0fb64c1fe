"""Execution policies: how a plan is carried out when the vehicles do not keep to it.

* ``open_loop`` — the plan's commands, no feedback: every leg as planned (a planned
  hold is held for its planned time), each subtask as soon as the previous one ends;
  a UAV that finds its interchange full queues first come, first served. The baseline.
* ``ordered`` — the planned order of UAVs at every interchange is kept: a UAV boards
  only after every UAV planned to board that interchange before it has boarded (the
  type-2 edges of an action dependency graph, Hönig et al., RA-L 2019). Planned holds
  are not replayed: the dependencies replace them. The executed run has the plan's
  precedences whatever the delays; with waits equal to the plan's it is the plan. It
  cannot deadlock: every dependency points to a boarding planned no later.
* ``replan`` — rolling-horizon re-planning. Each subtask after a UAV's first is
  re-planned with CABPS (the exact multi-hop search, Algorithm 4) when it starts, from
  the depot where the UAV is, against the *current* reservations: the UAVs now waiting
  at interchanges and the remaining rides of every other UAV's subtask in progress,
  shifted by that UAV's current delay. With ``reallocate`` (default), Layer 1 runs in
  the loop: every ``interval`` seconds (Δ, default 5 min), whenever a UAV runs out of
  work, and optionally when a ride is ``late_after`` seconds past its expected wait,
  the packages no UAV has started are moved between UAVs to lower the projected
  makespan (the latest projected finish: each UAV's projected end of its current
  subtask plus its remaining subtasks, at their planned durations where unchanged and
  Layer 1's passage-time estimates otherwise). A package moves from the UAV that
  finishes last to the UAV where it ends earliest, as a round trip from a depot on
  that UAV's way, as long as that lowers the larger of the two finishes. With
  ``longest_first`` (default) each run of round trips from one depot in a UAV's
  unstarted work is sequenced longest first, so that the day ends with short subtasks
  that can still be balanced (on the default run the UAV that finishes last otherwise
  ends with a 20–25 minute subtask that nothing can move once started).

Policies are registered by name in :data:`POLICIES`; each run gets a fresh instance.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from uavhitch.errors import InvalidInputError, NoPathError
from uavhitch.execute._engine import Engine, Job, ride_ranks
from uavhitch.execute.space import PlanIndex
from uavhitch.passage import PassageTimes
from uavhitch.plan import Failure, RideLeg
from uavhitch.planning import SubtaskRequest, search_subtask
from uavhitch.planning.reservations import ReservationTable
from uavhitch.planning.search import SearchCounters

__all__ = ["POLICIES", "OpenLoop", "Ordered", "Replan", "ReplanOptions", "make_policy"]


@dataclass(frozen=True)
class ReplanOptions:
    """Options of the ``replan`` policy (times in seconds)."""

    interval: float | None = 300.0
    """Δ: Layer 1 re-runs every ``interval`` seconds, besides whenever a UAV runs out of
    work (``None``: only then)."""
    late_after: float | None = None
    """A ride not taken ``late_after`` seconds past its expected wait also triggers
    Layer 1 (``None``: off)."""
    reallocate: bool = True
    """Run Layer 1 in the loop (False: only re-plan paths with CABPS)."""
    longest_first: bool = True
    """Re-sequence every run of consecutive round trips from one depot in a UAV's
    unstarted work, longest first (the last subtasks of the day are then short, and a
    late UAV's work can be balanced until the end)."""
    planned_durations: bool = True
    """Project a UAV's remaining work with the plan's own subtask durations where the
    subtask is unchanged (False: Layer 1's passage-time estimates throughout)."""

    def __post_init__(self) -> None:
        for name in ("interval", "late_after"):
            v = getattr(self, name)
            if v is None:
                continue
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, float))
                or not (math.isfinite(v) and v > 0)
            ):
                raise InvalidInputError(f"replan {name} must be a finite number > 0 s, got {v!r}")


class OpenLoop:
    """The plan's commands without feedback; FCFS queues (see module docstring)."""

    name = "open_loop"
    replay_holds = True

    def setup(self, engine: Engine) -> None:
        pass

    def next_job(self, engine: Engine, n: int, t: float) -> Job | None:
        agenda = engine.uavs[n].agenda
        return agenda.pop(0) if agenda else None

    def pick(self, engine: Engine, node: str, queue: list[int]) -> int | None:
        return 0

    def on_board(self, engine: Engine, n: int, node: str, t: float) -> None:
        pass

    def on_subtask_end(self, engine: Engine, n: int, t: float) -> None:
        pass

    def on_late(self, engine: Engine, n: int, t: float) -> None:
        pass

    def on_tick(self, engine: Engine, t: float) -> None:
        pass


class Ordered(OpenLoop):
    """Keep the planned order of boardings at every interchange (ADG execution)."""

    name = "ordered"
    replay_holds = False

    def setup(self, engine: Engine) -> None:
        self.ranks = ride_ranks(engine.plan)
        self.boarded: dict[str, int] = {}

    def pick(self, engine: Engine, node: str, queue: list[int]) -> int | None:
        want = self.boarded.get(node, 0)
        for k, n in enumerate(queue):
            if self.ranks[(n, engine.uavs[n].rides)] == want:
                return k
        return None

    def on_board(self, engine: Engine, n: int, node: str, t: float) -> None:
        self.boarded[node] = self.boarded.get(node, 0) + 1


class Replan(OpenLoop):
    """Rolling-horizon CABPS re-planning with Layer 1 in the loop (see module docstring)."""

    name = "replan"

    def __init__(self, index: PlanIndex, times: PassageTimes, options: ReplanOptions) -> None:
        self.index = index
        self.times = times
        self.options = options
        self.counters = SearchCounters()

    def setup(self, engine: Engine) -> None:
        self.first = [True] * len(engine.uavs)
        if self.options.longest_first:
            for u in engine.uavs:
                # the first subtask runs as planned; the rest is re-planned anyway
                u.agenda[1:] = self._longest_first(u.agenda[1:])

    def _trip(self, job: Job) -> float:
        if job.duration is not None:
            return job.duration
        ix = self.index
        d = ix.depot_index[job.depot_to]
        if job.package is None:
            return 0.0
        g = ix.point(job.package)
        return float(self.times[d, g] + self.times[g, d])

    def _longest_first(self, agenda: list[Job]) -> list[Job]:
        """Sort each maximal block of round trips from one depot by decreasing duration."""
        out: list[Job] = []
        block: list[Job] = []

        def flush() -> None:
            out.extend(sorted(block, key=lambda j: (j.release or 0.0, -self._trip(j))))
            block.clear()

        for job in agenda:
            round_trip = job.package is not None and job.depot_from == job.depot_to
            if round_trip and block and block[0].depot_from == job.depot_from:
                block.append(job)
                continue
            flush()
            if round_trip:
                block.append(job)
            else:
                out.append(job)
        flush()
        return out

    # ------------------------------------------------------------ paths
    def next_job(self, engine: Engine, n: int, t: float) -> Job | None:
        u = engine.uavs[n]
        while u.agenda:
            job = u.agenda.pop(0)
            if self.first[n] and job.legs is not None and job.depot_from == u.depot:
                self.first[n] = False
                return job  # the first subtask runs as planned
            self.first[n] = False
            if job.package is None and job.depot_to == u.depot:
                continue  # a reposition to where the UAV already is
            planned = self._plan(engine, n, job, t)
            if planned is not None:
                return planned
        return None

    def _plan(self, engine: Engine, n: int, job: Job, t: float) -> Job | None:
        ix = self.index
        u = engine.uavs[n]
        pkg = None if job.package is None else ix.package_index[job.package]
        req = SubtaskRequest(n, ix.depot_index[u.depot], pkg, ix.depot_index[job.depot_to], t, 0)
        table = self._reservations(engine, n, t)
        try:
            path = search_subtask(ix.space, req, table, max_rides=None, counters=self.counters)
        except NoPathError as exc:
            if job.package is not None:
                engine.failed.append(
                    Failure(job.package, u.id, f"re-planning from {u.depot}: {exc}")
                )
            return None
        engine.replans += 1
        legs = ix.plan_legs(path.legs)
        return Job(u.depot, job.package, ix.point_id(path.depot_to), legs, release=job.release)

    def _reservations(self, engine: Engine, me: int, t: float) -> ReservationTable:
        """Current occupancy and the other UAVs' remaining rides of their subtask."""
        ix = self.index
        node_index = {k: j for j, k in enumerate(ix.interchanges)}
        table = ReservationTable(len(ix.interchanges), engine.capacity)
        slot = engine.waits.slot_seconds or 0.0
        for u in engine.uavs:
            if u.index == me:
                continue
            if u.boarded is not None:
                node, board, _ = u.boarded
                end = max(board + engine.waits.expected(node), t + slot)
                table.add(node_index[node], board, end, strict=False)
            if u.cur is None or not u.cur.legs:
                continue
            first = u.leg_i + (1 if u.boarded is not None else 0)
            for leg in u.cur.legs[first:]:
                if isinstance(leg, RideLeg) and leg.depart > leg.board:
                    b = max(leg.board + u.shift, t)
                    table.add(node_index[leg.from_], b, b + (leg.depart - leg.board), strict=False)
        return table

    # ------------------------------------------------------------ Layer 1 in the loop
    def on_subtask_end(self, engine: Engine, n: int, t: float) -> None:
        if self.options.reallocate and not engine.uavs[n].agenda:
            self.reallocate(engine, t)

    def on_late(self, engine: Engine, n: int, t: float) -> None:
        if self.options.reallocate:
            self.reallocate(engine, t)

    def on_tick(self, engine: Engine, t: float) -> None:
        if self.options.reallocate:
            self.reallocate(engine, t)

    def reallocate(self, engine: Engine, t: float) -> None:
        """Move unstarted packages from the UAV that finishes last while that helps."""
        ix, times = self.index, self.times
        # A UAV with no subtask in the plan has no known depot: it stays idle, as planned.
        members = [
            k for k, u in enumerate(engine.uavs) if u.cur is not None or u.depot in ix.depot_index
        ]
        uavs = [engine.uavs[k] for k in members]
        if not uavs:
            return

        def cost(prev: int, job: Job) -> float:
            """Planned duration when the job leaves where it was planned to, else Layer 1's."""
            if (
                self.options.planned_durations
                and job.duration is not None
                and prev == ix.depot_index[job.depot_from]
            ):
                return job.duration
            d = ix.depot_index[job.depot_to]
            if job.package is None:
                return float(times[prev, d]) if prev != d else 0.0
            g = ix.point(job.package)
            return float(times[prev, g] + times[g, d])

        def chain(u: Any) -> tuple[int, list[int]]:
            """Ready depot and the depot before each agenda item."""
            r = ix.depot_index[u.cur.depot_to if u.cur is not None else u.depot]
            before = []
            prev = r
            for job in u.agenda:
                before.append(prev)
                prev = ix.depot_index[job.depot_to]
            return r, before

        finish = []
        for u in uavs:
            r, before = chain(u)
            f = u.projected_ready(t)
            for job, p in zip(u.agenda, before, strict=True):
                f += cost(p, job)
            finish.append(f)
        woken: set[int] = set()
        for _ in range(4 * sum(len(u.agenda) for u in uavs) + 1):
            a = int(np.argmax(finish))
            ua = uavs[a]
            if not ua.agenda:
                break
            _, before_a = chain(ua)
            best: tuple[float, int, int, int, float, float] | None = None
            for i, job in enumerate(ua.agenda):
                if job.package is None:
                    continue
                p = before_a[i]
                removed = finish[a] - cost(p, job)
                if i + 1 < len(ua.agenda):
                    nxt = ua.agenda[i + 1]
                    removed += cost(p, nxt) - cost(ix.depot_index[job.depot_to], nxt)
                g = ix.point(job.package)
                for b, ub in enumerate(uavs):
                    if b == a:
                        continue
                    r, before_b = chain(ub)
                    deps = np.asarray([*before_b, _last(r, ub, ix)], dtype=int)
                    trip = times[deps, g] + times[g, deps]
                    j = int(np.argmin(trip))
                    if not math.isfinite(trip[j]):
                        continue
                    fb = finish[b] + float(trip[j])
                    val = max(removed, fb)
                    if best is None or val < best[0]:
                        best = (val, i, b, j, removed, fb)
            if best is None or best[0] >= finish[a] - 1.0:
                break
            _, i, b, j, fa, fb = best
            job = ua.agenda.pop(i)
            ub = uavs[b]
            r, before_b = chain(ub)
            dep = [*before_b, _last(r, ub, ix)][j]
            ub.agenda.insert(
                j, Job(ix.depots[dep], job.package, ix.depots[dep], None, release=job.release)
            )
            finish[a], finish[b] = fa, fb
            engine.moves += 1
            if ub.idle:
                woken.add(members[b])
        if self.options.longest_first:
            for u in uavs:
                u.agenda[:] = self._longest_first(u.agenda)
        for b in sorted(woken):
            engine.wake(b, t)


def _last(r: int, u: Any, ix: PlanIndex) -> int:
    """The depot where ``u`` ends its agenda."""
    return ix.depot_index[u.agenda[-1].depot_to] if u.agenda else r


def _replan(
    index: PlanIndex | None, times: PassageTimes | None, options: ReplanOptions
) -> OpenLoop:
    if index is None or times is None:
        raise InvalidInputError("the replan policy needs the plan's search space")
    return Replan(index, times, options)


_FACTORIES: Mapping[str, Callable[[PlanIndex | None, PassageTimes | None, ReplanOptions], OpenLoop]]
_FACTORIES = MappingProxyType(
    {
        "open_loop": lambda index, times, options: OpenLoop(),
        "ordered": lambda index, times, options: Ordered(),
        "replan": _replan,
    }
)

#: The policies by name, each with one line on what it does (read-only).
POLICIES: Mapping[str, str] = MappingProxyType(
    {
        "open_loop": "the plan's commands, FCFS queues (baseline)",
        "ordered": "planned order of UAVs at every interchange kept (ADG)",
        "replan": "rolling-horizon CABPS re-planning with Layer 1 in the loop",
    }
)


def make_policy(
    name: str,
    *,
    index: PlanIndex | None = None,
    times: PassageTimes | None = None,
    options: ReplanOptions | None = None,
) -> OpenLoop:
    """A fresh policy instance; ``replan`` needs the plan's search space and Layer 1 times."""
    factory = _FACTORIES.get(name) if isinstance(name, str) else None
    if factory is None:
        known = ", ".join(POLICIES)
        raise InvalidInputError(f"unknown policy {name!r}; known policies: {known}")
    return factory(index, times, options or ReplanOptions())
