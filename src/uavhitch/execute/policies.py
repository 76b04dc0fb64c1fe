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
* ``replan`` — rolling-horizon re-planning with re-routing mid-subtask.

  - *Paths.* Each subtask after a UAV's first is re-planned with CABPS (the exact
    multi-hop search, Algorithm 4) when it starts, from the depot where the UAV is,
    against a forecast of the *current* reservations: a UAV riding from an
    interchange occupies it for its expected *remaining* wait (for Stage I waits the
    exact conditional mean given how long it has waited, which is a fresh mean when
    the wait is geometric), the UAVs queued there board in turn after it, and the
    remaining rides of every other subtask in progress are shifted by their UAV's
    current delay (and queueing). A planned hold is a forecast, not a command: a UAV
    boards as soon as a slot is free. With ``ground_hold`` a hold before the first
    ride, reached by flight only, is spent at the depot instead (the UAV leaves that
    much later; ``ground_hold_time`` in the executed run).
  - *Re-routing mid-subtask.* With ``reroute_queued``, a UAV that reaches a full
    interchange re-plans the rest of its way *from that interchange* (a search that
    starts on it, with the flight budget it has left) and flies on — to another
    interchange or straight to its goal — when that is expected to arrive earlier
    than queueing. With ``reroute_at_package`` the way back is re-planned when the
    UAV reaches its package, from there and then; with ``any_depot_last`` a UAV with
    no further work returns to whichever depot it reaches earliest.
  - *Boarding order.* With ``critical_first`` the UAV queued at a full interchange
    that is projected to finish last boards first (the makespan is the latest
    finish); otherwise FCFS.
  - *Layer 1 in the loop* (``reallocate``, default): every ``interval`` seconds (Δ,
    default 5 min), whenever a UAV runs out of work, and optionally when a ride is
    ``late_after`` seconds past its expected wait, the packages no UAV has started
    are moved between UAVs to lower the projected makespan (the latest projected
    finish: each UAV's projected end of its current subtask plus its remaining
    subtasks, at their planned durations where unchanged and Layer 1's passage-time
    estimates otherwise, none starting before its package's release). A package
    moves from the UAV that finishes last to the UAV and position where it ends
    earliest, as a round trip from a depot on that UAV's way, or (``swaps``) two
    round trips trade places between the last UAV and another, as long as that
    lowers the larger of the two finishes. With ``longest_first`` (default) each run
    of round trips from one depot in a UAV's unstarted work is sequenced longest
    first, so that the day ends with short subtasks that can still be balanced.

Policies are registered by name in :data:`POLICIES`; each run gets a fresh instance.
"""

from __future__ import annotations

import heapq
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
from uavhitch.plan import Failure, FlyLeg, HoldLeg, Leg, RideLeg
from uavhitch.planning import SubtaskRequest, search_subtask
from uavhitch.planning.reservations import ReservationTable
from uavhitch.planning.search import SearchCounters, multimodal_search
from uavhitch.types import POLICIES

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
    ground_hold: bool = True
    """A re-planned subtask whose path holds at its first interchange before any ride
    waits at the depot instead and leaves that much later (a ground hold)."""
    reroute_at_package: bool = True
    """Re-plan the way back when a UAV reaches its package, from there and then,
    against the current reservations (mid-subtask re-routing)."""
    any_depot_last: bool = True
    """With ``reroute_at_package``: a UAV with no further work returns to the depot it
    reaches earliest, not necessarily the planned one."""
    swaps: bool = True
    """Layer 1 in the loop may also exchange two unstarted round trips between the UAV
    that finishes last and another (finer than moving a whole package)."""
    reroute_queued: bool = True
    """A UAV that reaches a full interchange re-plans the rest of its way from there
    (CABPS from the interchange, with the flight it has left) and flies on when that
    is expected to arrive earlier than queueing."""
    critical_first: bool = True
    """A UAV queued at a full interchange boards before the others queued there when it
    is projected to finish later (the makespan is the latest finish); else FCFS."""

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

    def on_reach(self, engine: Engine, n: int, t: float) -> None:
        pass

    def on_queue(self, engine: Engine, n: int, t: float) -> bool:
        return False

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
    replay_holds = False  # a planned hold is a forecast: board as soon as a slot is free

    def __init__(self, index: PlanIndex, times: PassageTimes, options: ReplanOptions) -> None:
        self.index = index
        self.times = times
        k = len(index.depots)
        self._k = k
        # Layer 1's depot → package and package → depot times, as nested lists (hot)
        self._dg = np.asarray(times.dg, dtype=float).tolist()
        self._gd = np.asarray(times.gd, dtype=float).tolist()
        self._dd = np.asarray(times.dd, dtype=float).tolist()
        self.options = options
        self.counters = SearchCounters()

    def setup(self, engine: Engine) -> None:
        self.first = [True] * len(engine.uavs)
        if self.options.longest_first:
            for u in engine.uavs:
                # the first subtask runs as planned; the rest is re-planned anyway
                u.agenda[1:] = self._longest_first(u.agenda[1:])

    def _round(self, d: int, g: int, back: int) -> float:
        """Layer 1's time of ``d`` → point ``g`` (a package) → ``back``."""
        m = g - self._k
        return self._dg[d][m] + self._gd[m][back]

    def _trip(self, job: Job) -> float:
        if job.duration is not None:
            return job.duration
        ix = self.index
        d = ix.depot_index[job.depot_to]
        if job.package is None:
            return 0.0
        g = ix.point(job.package)
        return self._round(d, g, d)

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
        not_before = None
        if self.options.ground_hold:
            legs, delay = _ground_hold(legs)
            if delay > 0:
                not_before = t + delay
        return Job(
            u.depot,
            job.package,
            ix.point_id(path.depot_to),
            legs,
            release=job.release,
            not_before=not_before,
        )

    def on_reach(self, engine: Engine, n: int, t: float) -> None:
        """Re-plan the way back from the package, now, against the current reservations."""
        if not self.options.reroute_at_package:
            return
        ix = self.index
        space = ix.space
        u = engine.uavs[n]
        job = u.cur
        assert job is not None and job.legs is not None and job.package is not None
        if space.budget_mode == "per_leg":
            budget = space.leg_budgets()[1]
        else:
            flown = sum(leg.arrive - leg.depart for leg in u.legs_done if isinstance(leg, FlyLeg))
            budget = max(0.0, space.flight_budget - flown)
        last = self.options.any_depot_last and not u.agenda
        goals = list(range(space.n_depots)) if last else [ix.depot_index[job.depot_to]]
        table = self._reservations(engine, n, t)
        res = multimodal_search(
            space, ix.point(job.package), [goals], t, budget, table, counters=self.counters
        )
        if res is None:  # pragma: no cover - the planned way back fits the budget
            return
        depot = ix.depots[res.stage_ends[-1][0]]
        legs = ix.plan_legs(res.legs)
        if depot == job.depot_to and _same_way(legs, job.legs[u.leg_i :]):
            return  # the same way: keep it (the search is exact under the forecast)
        job.legs[u.leg_i :] = legs
        job.depot_to = depot
        engine.reroutes += 1

    def on_queue(self, engine: Engine, n: int, t: float) -> bool:
        """Re-plan from the full interchange where UAV ``n`` would queue; fly on if faster."""
        if not self.options.reroute_queued:
            return False
        ix = self.index
        space = ix.reroute_space
        u = engine.uavs[n]
        job = u.cur
        assert job is not None and job.legs is not None
        here = job.legs[u.leg_i]
        assert isinstance(here, RideLeg)
        reached = math.isfinite(u.reach)
        flights = [leg.arrive - leg.depart for leg in u.legs_done if isinstance(leg, FlyLeg)]
        if space.budget_mode == "per_leg" and job.package is not None:
            k = next(
                (j for j, leg in enumerate(u.legs_done) if getattr(leg, "to", None) == job.package),
                None,
            )
            flown = (
                sum(flights)
                if k is None
                else sum(
                    leg.arrive - leg.depart
                    for leg in u.legs_done[k + 1 :]
                    if isinstance(leg, FlyLeg)
                )
            )
            budget = space.leg_budgets()[0] - flown
        else:
            budget = space.flight_budget - sum(flights)
        if budget < 0:  # pragma: no cover - the plan's own way keeps the budget
            return False
        tail: list[Leg] = []
        if job.package is not None and not reached:
            g = ix.point(job.package)
            if space.budget_mode == "per_leg":
                stages = [[g]]
                k = next(
                    j for j, leg in enumerate(job.legs) if getattr(leg, "to", None) == job.package
                )
                tail = job.legs[k + 1 :]  # the way back, re-planned at the package
            else:
                stages = [[g], list(range(space.n_depots))]
        else:
            last = self.options.any_depot_last and not u.agenda and job.package is not None
            stages = [list(range(space.n_depots)) if last else [ix.depot_index[job.depot_to]]]
        table = self._reservations(engine, n, t)
        res = multimodal_search(
            space, ix.at_interchange(here.from_), stages, t, budget, table, counters=self.counters
        )
        if res is None:
            return False
        legs = ix.plan_legs(res.legs)
        first = next((leg for leg in legs if not isinstance(leg, HoldLeg)), None)
        if isinstance(first, RideLeg) and first.from_ == here.from_:
            return False  # queueing here is still the earliest way
        if not tail:
            job.depot_to = ix.depots[res.stage_ends[-1][0]]
        job.legs[u.leg_i :] = legs + tail
        engine.reroutes += 1
        return True

    def pick(self, engine: Engine, node: str, queue: list[int]) -> int | None:
        if not self.options.critical_first or len(queue) < 2:
            return 0
        t = engine.now
        proj = [self._finish(engine, engine.uavs[k], t) for k in queue]
        return int(np.argmax(proj))  # ties: the first queued

    def _reservations(self, engine: Engine, me: int, t: float) -> ReservationTable:
        """Current occupancy, the queues, and the other UAVs' remaining rides.

        A UAV riding from an interchange occupies it until its expected departure
        (no earlier than one slot from now); the UAVs queued there board in turn as
        the slots free (in the order the policy picks) and their later rides are
        delayed by that queueing; every other remaining ride of a subtask in progress
        is shifted by its UAV's current delay.
        """
        ix = self.index
        node_index = {k: j for j, k in enumerate(ix.interchanges)}
        table = ReservationTable(len(ix.interchanges), engine.capacity)
        slot = engine.waits.slot_seconds or 0.0
        frees: dict[str, list[float]] = {}
        for u in engine.uavs:
            if u.boarded is not None:
                node, board, _ = u.boarded
                end = max(t + _residual(engine.waits, node, t - board), t + slot)
                frees.setdefault(node, []).append(end)
                if u.index != me:
                    table.add(node_index[node], board, end, strict=False)
        delay: dict[int, float] = {}
        for node, queue in engine.queues.items():
            if not queue:
                continue
            ends = sorted(frees.get(node, []))
            ends = [t] * max(0, engine.capacity - len(ends)) + ends
            heapq.heapify(ends)
            for k in self._queue_order(engine, node, queue):
                b = max(heapq.heappop(ends), t)
                e = b + engine.waits.expected(node)
                heapq.heappush(ends, e)
                if k != me:
                    table.add(node_index[node], b, e, strict=False)
                    req = engine.uavs[k].request
                    delay[k] = b - (t if req is None else max(req[1], t))
        for u in engine.uavs:
            if u.index == me or u.cur is None or not u.cur.legs:
                continue
            first = u.leg_i + (1 if u.boarded is not None or u.request is not None else 0)
            extra = delay.get(u.index, 0.0)
            for leg in u.cur.legs[first:]:
                if isinstance(leg, RideLeg) and leg.depart > leg.board:
                    b = max(leg.board + u.shift + extra, t)
                    table.add(node_index[leg.from_], b, b + (leg.depart - leg.board), strict=False)
        return table

    def _queue_order(self, engine: Engine, node: str, queue: list[int]) -> list[int]:
        """The order in which the UAVs queued at ``node`` are expected to board."""
        if not self.options.critical_first:
            return list(queue)
        t = engine.now
        return sorted(queue, key=lambda k: -self._finish(engine, engine.uavs[k], t))

    # ------------------------------------------------------------ projections
    def _cost(self, prev: int, job: Job) -> float:
        """Planned duration when the job leaves where it was planned to, else Layer 1's."""
        ix = self.index
        if (
            self.options.planned_durations
            and job.duration is not None
            and prev == ix.depot_index[job.depot_from]
        ):
            return job.duration
        d = ix.depot_index[job.depot_to]
        if job.package is None:
            return self._dd[prev][d] if prev != d else 0.0
        return self._round(prev, ix.point(job.package), d)

    def _chain(self, u: Any) -> tuple[int, list[int]]:
        """Ready depot and the depot before each agenda item."""
        ix = self.index
        r = ix.depot_index[u.cur.depot_to if u.cur is not None else u.depot]
        before = []
        prev = r
        for job in u.agenda:
            before.append(prev)
            prev = ix.depot_index[job.depot_to]
        return r, before

    def _finish(self, engine: Engine, u: Any, t: float) -> float:
        """Projected finish of ``u``: its current subtask, then its agenda.

        A subtask starts no earlier than its package's release.
        """
        r, _ = self._chain(u)
        return self._run(u.projected_ready(t), r, u.agenda)

    def _run(self, ready: float, depot: int, jobs: list[Job]) -> float:
        """Projected end of ``jobs`` done in turn from ``depot``, free at ``ready``."""
        ix = self.index
        f, prev = ready, depot
        for job in jobs:
            if job.release is not None and job.release > f:
                f = job.release
            f += self._cost(prev, job)
            prev = ix.depot_index[job.depot_to]
        return f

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

    def _trip_from(self, job: Job, depot: str) -> float:
        """Duration of ``job``'s package as a round trip from ``depot``."""
        assert job.package is not None
        if job.duration is not None and depot == job.depot_from == job.depot_to:
            return job.duration
        ix = self.index
        d, g = ix.depot_index[depot], ix.point(job.package)
        return self._round(d, g, d)

    def _best_swap(
        self, ua: Any, a: int, finish: list[float]
    ) -> tuple[float, int, int, int, float, float] | None:
        """The exchange of two unstarted round trips that most lowers ``max(fa, fb)``.

        ``ua`` (index ``a``) finishes last; a round trip of its agenda and one of
        another UAV's trade places (each flown from the depot of the one it replaces),
        which balances finer than moving a whole package. ``None``: no exchange lowers
        the latest finish by at least 1 s.
        """
        best: tuple[float, int, int, int, float, float] | None = None
        mine = [  # a release time ties a package to its slot in time: never swapped
            (i, job, self._cost(p, job))
            for i, (job, p) in enumerate(zip(ua.agenda, self._chain(ua)[1], strict=True))
            if job.package is not None and job.depot_from == job.depot_to and job.release is None
        ]
        if not mine:
            return None
        for b, ub in enumerate(self._engine_uavs):
            if b == a or not ub.agenda:
                continue
            _, before_b = self._chain(ub)
            for j, (jb, p) in enumerate(zip(ub.agenda, before_b, strict=True)):
                if jb.package is None or jb.depot_from != jb.depot_to or jb.release is not None:
                    continue
                cb = self._cost(p, jb)
                for i, ja, ca in mine:
                    fa = finish[a] - ca + self._trip_from(jb, ja.depot_from)
                    fb = finish[b] - cb + self._trip_from(ja, jb.depot_from)
                    val = max(fa, fb)
                    if val < finish[a] - 1.0 and (best is None or val < best[0]):
                        best = (val, i, b, j, fa, fb)
        return best

    def reallocate(self, engine: Engine, t: float) -> None:
        """Move unstarted packages from the UAV that finishes last while that helps."""
        ix = self.index
        # A UAV with no subtask in the plan has no known depot: it stays idle, as planned.
        members = [
            k for k, u in enumerate(engine.uavs) if u.cur is not None or u.depot in ix.depot_index
        ]
        uavs = [engine.uavs[k] for k in members]
        if not uavs:
            return
        self._engine_uavs = uavs
        ready = [u.projected_ready(t) for u in uavs]
        start = [self._chain(u)[0] for u in uavs]
        finish = [self._run(ready[k], start[k], u.agenda) for k, u in enumerate(uavs)]
        woken: set[int] = set()
        for _ in range(4 * sum(len(u.agenda) for u in uavs) + 1):
            a = int(np.argmax(finish))
            ua = uavs[a]
            if not ua.agenda:
                break
            best = self._best_transfer(ua, a, ready, start, finish)
            swap = self._best_swap(ua, a, finish) if self.options.swaps else None
            if swap is not None and (best is None or swap[0] < best[0]):
                _, i, b, j, fa, fb = swap
                ub = uavs[b]
                ja, jb = ua.agenda[i], ub.agenda[j]
                da, db = ja.depot_from, jb.depot_from
                ua.agenda[i] = _round_trip(jb, da)
                ub.agenda[j] = _round_trip(ja, db)
                finish[a], finish[b] = fa, fb
                engine.moves += 2
                continue
            if best is None or best[0] >= finish[a] - 1.0:
                break
            _, i, b, j, fa, fb = best
            job = ua.agenda.pop(i)
            ub = uavs[b]
            _, before_b = self._chain(ub)
            dep = [*before_b, _last(start[b], ub, ix)][j]
            ub.agenda.insert(j, _round_trip(job, ix.depots[dep]))
            finish[a], finish[b] = fa, fb
            engine.moves += 1
            if ub.idle:
                woken.add(members[b])
        if self.options.longest_first:
            for u in uavs:
                u.agenda[:] = self._longest_first(u.agenda)
        for b in sorted(woken):
            engine.wake(b, t)

    def _best_transfer(
        self,
        ua: Any,
        a: int,
        ready: list[float],
        start: list[int],
        finish: list[float],
    ) -> tuple[float, int, int, int, float, float] | None:
        """The move of one of ``ua``'s unstarted packages that most lowers ``max(fa, fb)``.

        The package goes to UAV ``b`` as a round trip from a depot on ``b``'s way, at
        the position (before its ``j``-th job, or last) where ``b`` ends earliest;
        both ends are projected with the releases (:meth:`_run`).
        """
        ix = self.index
        uavs = self._engine_uavs
        ways = []
        for b, ub in enumerate(uavs):
            _, before_b = self._chain(ub)
            deps = [*before_b, _last(start[b], ub, ix)]
            # no release can hold b up: every insertion adds just its own duration
            free = all(j.release is None or j.release <= ready[b] for j in ub.agenda)
            ways.append((deps, free))
        best: tuple[float, int, int, int, float, float] | None = None
        profiles: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
        for i, job in enumerate(ua.agenda):
            if job.package is None:
                continue
            fa = self._run(ready[a], start[a], ua.agenda[:i] + ua.agenda[i + 1 :])
            if best is not None and fa >= best[0]:
                continue
            g = ix.point(job.package)
            # the plan's own duration when the package stays the round trip it was
            home = (
                ix.depot_index[job.depot_from]
                if self.options.planned_durations
                and job.duration is not None
                and job.depot_from == job.depot_to
                else -1
            )
            planned = math.inf if job.duration is None else job.duration
            for b, ub in enumerate(uavs):
                if b == a or (best is not None and finish[b] >= best[0]):
                    continue
                deps, free = ways[b]
                est = [self._round(d, g, d) for d in deps]  # Layer 1's round trips
                if free and (job.release is None or job.release <= ready[b]):
                    # the depot with the shortest estimate; its projected duration
                    j = min(range(len(est)), key=est.__getitem__)
                    if not math.isfinite(est[j]):
                        continue
                    fb = finish[b] + (planned if deps[j] == home else est[j])
                    val = max(fa, fb)
                    if best is None or val < best[0]:
                        best = (val, i, b, j, fa, fb)
                    continue
                prof = profiles.get(b)
                if prof is None:
                    prof = profiles[b] = self._profile(ready[b], deps, ub.agenda)
                pf, sa, sb, dep_arr = prof
                r_new = -math.inf if job.release is None else job.release
                cost = np.asarray(est)
                if home >= 0:
                    cost[dep_arr == home] = planned
                ends = np.maximum(np.maximum(pf, r_new) + cost + sa, sb)
                ends[~np.isfinite(cost)] = math.inf
                j = int(np.argmin(ends))  # the first position where b ends earliest
                fb = float(ends[j])
                if not math.isfinite(fb):
                    continue
                val = max(fa, fb)
                if best is None or val < best[0]:
                    best = (val, i, b, j, fa, fb)
        return best

    def _profile(
        self, ready: float, deps: list[int], jobs: list[Job]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """What inserting a round trip anywhere in ``jobs`` does to their end, in O(1).

        ``pf[j]``: projected end of the first ``j`` jobs (from ``ready``). The jobs
        from ``j`` on, started at ``x``, end at ``max(x + sa[j], sb[j])`` (each job is
        ``x -> max(x, release) + cost``, and such maps compose to that form). A round
        trip inserted before job ``j`` returns to the depot job ``j`` leaves from, so
        the costs of the others do not change. The last array is ``deps``.
        """
        costs = [self._cost(d, job) for d, job in zip(deps, jobs, strict=False)]
        rel = [-math.inf if job.release is None else job.release for job in jobs]
        pf = [ready]
        for c, r in zip(costs, rel, strict=True):
            pf.append(max(pf[-1], r) + c)
        n = len(jobs)
        sa, sb = [0.0] * (n + 1), [-math.inf] * (n + 1)
        for k in range(n - 1, -1, -1):
            sa[k] = costs[k] + sa[k + 1]
            sb[k] = max(rel[k] + costs[k] + sa[k + 1], sb[k + 1])
        return np.asarray(pf), np.asarray(sa), np.asarray(sb), np.asarray(deps)


def _ground_hold(legs: list[Leg]) -> tuple[list[Leg], float]:
    """Move a hold before the first ride, reached by flight only, to the depot.

    Returns the legs without that hold, the flights before it later by its length,
    and the length (0: nothing moved).
    """
    k = 0
    while k < len(legs) and isinstance(legs[k], FlyLeg):
        k += 1
    if k == len(legs) or not isinstance(legs[k], HoldLeg):
        return legs, 0.0
    hold = legs[k]
    assert isinstance(hold, HoldLeg)
    d = hold.end - hold.start
    if d <= 0:
        return legs[:k] + legs[k + 1 :], 0.0
    moved: list[Leg] = []
    for leg in legs[:k]:
        assert isinstance(leg, FlyLeg)
        moved.append(FlyLeg(leg.from_, leg.to, leg.depart + d, leg.arrive + d))
    return moved + legs[k + 1 :], d


def _same_way(a: list[Leg], b: list[Leg]) -> bool:
    """Whether two leg lists go the same way: same kinds, nodes and routes."""

    def key(x: Leg) -> tuple[str, str, str | None, str | None]:
        if isinstance(x, HoldLeg):
            return ("hold", x.at, None, None)
        if isinstance(x, RideLeg):
            return ("ride", x.from_, x.to, x.route)
        return ("fly", x.from_, x.to, None)

    return [key(x) for x in a] == [key(x) for x in b]


def _residual(waits: Any, node: str, waited: float) -> float:
    """Expected remaining wait at ``node`` after ``waited`` s (the wait model's own
    conditional expectation when it has one, else the expected wait's rest)."""
    residual = getattr(waits, "residual", None)
    if residual is not None:
        return float(residual(node, waited))
    return max(float(waits.expected(node)) - waited, 0.0)


def _round_trip(job: Job, depot: str) -> Job:
    """``job``'s package as a round trip from ``depot`` (its legs planned when it starts).

    The planned duration is kept when that is the round trip the plan made.
    """
    same = depot == job.depot_from == job.depot_to
    return Job(
        depot,
        job.package,
        depot,
        None,
        job.duration if same else None,
        release=job.release,
    )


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
