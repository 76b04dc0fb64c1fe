"""Layer 1 ↔ Layer 2 feedback: a large-neighbourhood search on the realised plan.

Layer 1 (:func:`uavhitch.allocation.allocate`) balances tours on *estimated* passage
times, which know nothing of the interchanges' capacity C̄. Layer 2
(:func:`uavhitch.planning.plan_tours`) then realises the tours against the
reservation table I_c, and where many tours need a ride from the same few
interchanges their UAVs queue there (*hold*): the plan ends far later than Layer 1
said. :func:`improve_plan` feeds the realised subtask times, holds included, back
into the allocation.

First, the **ride stage** (``ride_stage=True``, with any ``rounds`` > 0; see
:mod:`uavhitch.rides` and :func:`_ride_stage`): the packages whose subtask rides a
vehicle each get a UAV of their own, their joint schedule is optimised by
:func:`uavhitch.rides.schedule_rides`, Layer 1 re-allocates every other package to the
other UAVs (on the passage times of straight flights), the ride UAVs take flight-only
packages after their ride where that lowers the estimated latest end, and every UAV is
planned again with the same planner. That plan replaces the first one only if it
delivers at least as many packages, ends no later and lowers the key below; the search
then starts from it. It does not run when nothing rides or when there are as many ride
packages as UAVs. Then the search:

1. The UAVs are ranked by the time their realised schedule ends; the search works on
   the one that ends last (then the next ones, up to ten, if nothing helps the first).
2. Three neighbourhoods of that UAV ``c`` are tried, each re-planned for real with
   the same planner against the reservations of every other UAV (whose paths stay
   as they are, so the plan stays conflict-free):

   * **settle**: re-plan ``c``'s tour alone (reservations freed by earlier moves may
     shorten its holds);
   * **relocate**: take one package out of ``c``'s tour and insert it into another
     UAV's tour, or elsewhere in ``c``'s own (another time, so another slot at the
     interchange, or another depot, so other interchanges). Candidate insertions are
     ranked by Layer 1's passage times plus the receiver's *realised* end; the best
     few of each depot are planned for real;
   * **priority**: re-plan ``c`` before the UAVs that occupy the interchanges where
     ``c`` held (those UAVs then queue instead, and may have the slack).

3. The best candidate is accepted when it lowers, lexicographically, (packages
   failed, makespan, sum of squared UAV end times); it never delivers fewer packages
   and never ends later, and the strictly decreasing key rules out cycles.

The search stops after ``rounds`` iterations, when no neighbourhood of the ten
latest UAVs improves (``"converged"``), or when the optional wall-clock budget
``seconds`` is spent. Every step is deterministic, so the same inputs and ``rounds``
give the same plan, byte for byte; a ``seconds`` budget makes the result depend on
the machine's speed (the report says which limit stopped the search). The final plan
is checked by :func:`uavhitch.verify.verify_plan`; a plan with a violation (a defect,
never expected) is discarded for the first one.

This is the MAPF-LNS idea (Li et al., IJCAI 2021: destroy the paths of a few agents,
re-plan them with prioritized planning against the rest) applied to the makespan of
the paper's two layers; it is not in the paper.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import math
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.distance import cdist

from uavhitch.allocation import UnservableError, allocate
from uavhitch.errors import InvalidInputError
from uavhitch.passage import PassageTimes
from uavhitch.planning import (
    PlannerOptions,
    PlannerSpec,
    PlanningResult,
    SearchCounters,
    SearchSpace,
    SubtaskFailure,
    SubtaskPath,
    SubtaskRequest,
)
from uavhitch.planning.pipeline import build_plan
from uavhitch.planning.reservations import ReservationTable
from uavhitch.rides import RideStageReport, schedule_rides
from uavhitch.rides_cp import optimise_rides
from uavhitch.verify import verify_plan

__all__ = ["DEFAULT_IMPROVE_ROUNDS", "FeedbackReport", "improve_plan"]

logger = logging.getLogger(__name__)

DEFAULT_IMPROVE_ROUNDS = 50
"""Iterations of :func:`improve_plan` when called without ``rounds``.

:func:`uavhitch.solve` and ``uavhitch plan`` run none unless asked (``improve_rounds``,
``--improve-rounds``): on the default run 20 rounds lower the makespan by 1.5 % for
about ten times the CPU of the whole solve (BENCHMARKS.md)."""

_TRIED = 10
"""UAVs (latest-ending first) whose neighbourhoods one iteration tries."""
_CANDIDATES = 6
"""Insertions of one removed package planned for real."""
_PER_DEPOT = 2
"""At most this many of those candidates start from the same depot."""
_BLOCKERS = 12
"""UAVs re-planned after ``c`` by the priority move."""
_EPS = 1e-9
_RIDE_ITERATIONS_PER_ROUND = 80
"""Iterations of the ride schedule's search (:func:`uavhitch.rides.schedule_rides`) per
round of the feedback."""
_RIDE_MAX_ITERATIONS = 20_000
"""At most this many in all (a ``seconds`` budget alone makes the rounds unlimited)."""
_RIDE_STALL = 1_000
"""The ride schedule's search stops after this many iterations in a row without
progress (at 10k the longest such run before its last improvement was 355)."""

Row = tuple[int, int | None, int]
"""``(depot_from, package or None, depot_to)``: package ``0..M-1``, depots ``0..K-1``."""
_Change = tuple[int, Sequence[Row], int]
"""A UAV to re-plan: ``(uav, its new rows, leading rows kept as they are)``."""


@dataclass(frozen=True)
class FeedbackReport:
    """What :func:`improve_plan` did.

    Attributes
    ----------
    rounds
        Iterations run (each tries the neighbourhoods of the ten latest UAVs in turn,
        until one improves).
    accepted
        Moves accepted (each lowered the key: failures, makespan, squared ends).
    evaluations
        Candidate moves planned for real.
    moved_packages
        Packages whose UAV or place in a tour changed.
    makespan_before, makespan_after
        The plan's makespan before and after, seconds.
    hold_before, hold_after
        Total holding time at full interchanges before and after, seconds.
    seconds
        Wall-clock seconds spent (never part of the plan).
    rides
        What the ride stage did (:class:`uavhitch.rides.RideStageReport`), ``None``
        when it did not run (``rounds = 0`` or no time left).
    stopped
        ``"rounds"`` (the iteration budget), ``"seconds"`` (the wall-clock budget),
        ``"converged"`` (no neighbourhood improves) or ``"unverified"`` (the final plan
        failed verification and the first plan was kept).
    """

    rounds: int
    accepted: int
    evaluations: int
    moved_packages: int
    makespan_before: float
    makespan_after: float
    hold_before: float
    hold_after: float
    seconds: float
    stopped: str
    rides: RideStageReport | None = None

    def to_dict(self) -> dict[str, object]:
        """The report as a JSON-ready dict (``rides``: the ride stage's, or ``None``)."""
        return {
            "rounds": self.rounds,
            "accepted": self.accepted,
            "evaluations": self.evaluations,
            "moved_packages": self.moved_packages,
            "makespan_before_s": self.makespan_before,
            "makespan_after_s": self.makespan_after,
            "hold_before_s": self.hold_before,
            "hold_after_s": self.hold_after,
            "seconds": self.seconds,
            "stopped": self.stopped,
            "rides": None if self.rides is None else self.rides.to_dict(),
        }


@dataclass(frozen=True)
class _Uav:
    """One UAV's tour and its realised schedule."""

    rows: tuple[Row, ...]
    paths: tuple[SubtaskPath, ...]
    failed: tuple[tuple[int, str], ...]  # (package, reason)
    skipped: tuple[str, ...]
    end: float
    hold: float
    occupancy: tuple[tuple[int, float, float], ...]  # (interchange, start, end)


class _Search:
    """The state of the search: every UAV's tour and schedule, and the shared context."""

    def __init__(
        self,
        space: SearchSpace,
        times: PassageTimes,
        planner: PlannerSpec,
        options: PlannerOptions,
        counters: SearchCounters,
        uavs: list[_Uav],
        n_failed: int,
    ) -> None:
        self.space, self.times, self.planner = space, times, planner
        self.options, self.counters = options, counters
        self.uavs = uavs
        self.n_failed = n_failed
        self.ends = np.asarray([u.end for u in uavs], dtype=float)
        self.riders = {n for n, u in enumerate(uavs) if u.occupancy}  # UAVs in the table
        self.cache: dict[tuple[int, tuple[Row, ...], int], _Uav | None] = {}
        self._slot_arrays: tuple[np.ndarray, ...] | None = None
        self.evaluations = 0

    # -- planning --------------------------------------------------------------------

    def plan_uav(
        self,
        n: int,
        rows: Sequence[Row],
        table: ReservationTable,
        keep: int = 0,
        limit: float = math.inf,
        *,
        reserve_kept: bool = True,
    ) -> _Uav | None:
        """Plan UAV ``n``'s rows one after the other against ``table`` (which it fills).

        The continuity rules of :func:`uavhitch.planning.plan_tours`: each subtask
        departs from the depot where the UAV is; a reposition to that depot is skipped;
        a failed subtask leaves the UAV where and when it was. The first ``keep`` rows,
        the same as the UAV's current ones, keep their paths (and reserve them in
        ``table`` unless ``reserve_kept`` is false: the caller did).
        ``None`` as soon as the schedule ends after ``limit`` (the move cannot help).
        """
        at_time = 0.0
        at_depot = rows[0][0] if rows else 0
        paths: list[SubtaskPath] = []
        failed: list[tuple[int, str]] = []
        skipped: list[str] = []
        if keep:
            old = self.uavs[n]
            paths = [p for p in old.paths if p.request.round < keep]
            kept = {g for _, g, _ in old.rows[:keep] if g is not None}
            failed = [f for f in old.failed if f[0] in kept]
            skipped = [m for m in old.skipped if _round_of(m) < keep]
            if reserve_kept:
                for p in paths:
                    table.add_all(p.occupancy)
            if paths:
                at_time, at_depot = paths[-1].end, paths[-1].depot_to
        for j, (_d, pkg, d2) in enumerate(rows):
            if j < keep:
                continue
            if pkg is None and d2 == at_depot:
                skipped.append(f"u{n} round {j}: reposition to d{d2}, where the UAV already is")
                continue
            req = SubtaskRequest(n, at_depot, pkg, d2, at_time, j)
            (out,) = self.planner(
                self.space, [req], table, options=self.options, counters=self.counters
            )
            if isinstance(out, SubtaskFailure):
                if pkg is None:
                    skipped.append(
                        f"u{n} round {j}: reposition d{at_depot}->d{d2} failed: {out.reason}"
                    )
                else:
                    failed.append((pkg, out.reason))
                continue
            paths.append(out)
            at_time, at_depot = out.end, out.depot_to
            if at_time > limit:
                return None
        hold = sum(leg.end - leg.begin for p in paths for leg in p.legs if leg.kind == "hold")
        return _Uav(
            tuple(rows), tuple(paths), tuple(failed), tuple(skipped), at_time, hold, _occ(paths)
        )

    def table_without(self, exclude: set[int]) -> ReservationTable:
        """The reservations of every UAV but ``exclude``."""
        table = ReservationTable(self.space.n_interchanges, self.space.capacity)
        for n in sorted(self.riders - exclude):
            for i, start, end in self.uavs[n].occupancy:
                # checked when each path was placed; the state never overfills
                table.add(i, start, end, strict=False)
        return table

    # -- the objective ---------------------------------------------------------------

    def key(self) -> tuple[int, float, float]:
        return self.n_failed, float(self.ends.max(initial=0.0)), float(np.square(self.ends).sum())

    def key_with(self, new: Mapping[int, _Uav]) -> tuple[int, float, float]:
        ends = self.ends.copy()
        failed = self.n_failed
        for n, u in new.items():
            ends[n] = u.end
            failed += len(u.failed) - len(self.uavs[n].failed)
        return failed, float(ends.max(initial=0.0)), float(np.square(ends).sum())

    def evaluate(
        self, changes: Sequence[_Change], limit: float, *, relocation: bool = False
    ) -> dict[int, _Uav] | None:
        """Re-plan the UAVs of ``changes`` (``(uav, rows, rows kept)``) in that order
        against all the others.

        ``None`` when a UAV would end after ``limit`` or a package the UAVs delivered
        before now fails (a move may never deliver fewer packages).
        """
        self.evaluations += 1
        new: dict[int, _Uav] = {}
        if relocation:
            # a relocation: the donor's rows without the package, planned once against
            # everyone else (the receiver's old paths included, which only constrains
            # it more), then the receiver against the rest and the donor's new paths
            (c, rows_c, keep_c), (v, rows_v, keep_v) = changes
            key = (c, tuple(rows_c), keep_c)
            if key not in self.cache:
                self.cache[key] = self.plan_uav(c, rows_c, self.table_without({c}), keep_c, limit)
            donor = self.cache[key]
            if donor is None:
                return None
            new[c] = donor
            table = self.table_without({c, v})
            table.add_all(donor.occupancy)
            got = self.plan_uav(v, rows_v, table, keep_v, limit)
            if got is None:
                return None
            new[v] = got
        else:
            table = self.table_without({n for n, _, _ in changes})
            for n, _, keep in changes:  # the kept prefixes first: all are fixed
                for p in self.uavs[n].paths:
                    if p.request.round < keep:
                        table.add_all(p.occupancy)
            for n, rows, keep in changes:
                got = self.plan_uav(n, rows, table, keep, limit, reserve_kept=False)
                if got is None:
                    return None
                new[n] = got
        before = {g for n in new for g, _ in self.uavs[n].failed}
        after = {g for u in new.values() for g, _ in u.failed}
        return None if after - before else new

    def apply(self, new: Mapping[int, _Uav]) -> None:
        for n, u in new.items():
            self.n_failed += len(u.failed) - len(self.uavs[n].failed)
            self.uavs[n] = u
            self.ends[n] = u.end
            self._slot_arrays = None
            if u.occupancy:
                self.riders.add(n)
            else:
                self.riders.discard(n)

    # -- neighbourhoods --------------------------------------------------------------

    def moves(self, c: int, makespan: float) -> Iterator[tuple[bool, list[_Change]]]:
        """The candidate moves of UAV ``c``: (a relocation?, the UAVs to re-plan in order)."""
        uav = self.uavs[c]
        yield False, [(c, uav.rows, 0)]  # settle
        blockers = self._blockers(c)
        if blockers:  # priority: c before those it queued behind
            yield False, [(c, uav.rows, 0), *((b, self.uavs[b].rows, 0) for b in blockers)]
        cluster = self._cluster(c)
        if len(cluster) > 1:  # priority: everyone at c's interchanges, two orders
            for order in (
                sorted(cluster, key=lambda n: (-self.ends[n], n)),
                sorted(cluster, key=lambda n: (-self._tour_cost(self.uavs[n].rows), n)),
            ):
                yield False, [(n, self.uavs[n].rows, 0) for n in order]
        # relocate: the packages of c, the most delayed subtask first
        late = []
        for p in uav.paths:
            if p.request.package is None:
                continue
            j = p.request.round
            late.append((-(p.end - p.request.start - self._row_cost(uav.rows[j])), j))
        for _, j in sorted(late):
            for v, pos, rows_v, rows_c in self._insertions(c, j, makespan):
                if v == c:
                    yield False, [(c, rows_v, min(j, pos))]
                else:
                    yield True, [(c, rows_c, j), (v, rows_v, pos)]

    def _row_cost(self, row: Row) -> float:
        t = self.times
        d, g, d2 = row
        return float(t.dd[d, d2]) if g is None else float(t.dg[d, g] + t.gd[g, d2])

    def _tour_cost(self, rows: Sequence[Row]) -> float:
        return sum(self._row_cost(r) for r in rows)

    def _cluster(self, c: int) -> list[int]:
        """``c`` and every UAV that occupies an interchange ``c`` occupies."""
        mine = {i for i, _, _ in self.uavs[c].occupancy}
        return [c] + [
            n
            for n in sorted(self.riders - {c})
            if any(i in mine for i, _, _ in self.uavs[n].occupancy)
        ]

    def _blockers(self, c: int) -> list[int]:
        """UAVs occupying an interchange while ``c`` held there for it (latest end first)."""
        spans: dict[int, list[tuple[float, float]]] = {}
        for p in self.uavs[c].paths:
            legs = p.legs
            for a, b in itertools.pairwise(legs):
                if a.kind == "hold" and b.kind == "ride":
                    spans.setdefault(a.a, []).append((a.begin, b.depart))
        if not spans:
            return []
        found: set[int] = set()
        for n in sorted(self.riders - {c}):
            for i, s, e in self.uavs[n].occupancy:
                if any(s < he and e > hs for hs, he in spans.get(i, ())):
                    found.add(n)
                    break
        return sorted(found, key=lambda n: (-self.ends[n], n))[:_BLOCKERS]

    def _slots(self) -> tuple[np.ndarray, ...]:
        """Every place a package could be inserted, as arrays (rebuilt after a move).

        ``(uav, position, depot there, kind, first depot)``; kind 0: between subtasks
        (from and back to the depot where the UAV is then), 1: at the end (back to the
        best depot), 2: the only subtask of an empty UAV.
        """
        if self._slot_arrays is None:
            uav, pos, dep, kind, first = [], [], [], [], []
            for v, u in enumerate(self.uavs):
                rows = u.rows
                if not rows:
                    uav.append(v)
                    pos.append(0)
                    dep.append(-1)
                    kind.append(2)
                    first.append(-1)
                    continue
                n_rows = len(rows)
                uav += [v] * (n_rows + 1)
                pos += range(n_rows + 1)
                first += [rows[0][0]] * (n_rows + 1)
                dep += [r[0] for r in rows] + [rows[-1][2]]
                kind += [0] * n_rows + [1]
            self._slot_arrays = tuple(
                np.asarray(x, dtype=np.int64) for x in (uav, pos, dep, kind, first)
            )
        return self._slot_arrays

    def _insertions(
        self, c: int, j: int, makespan: float
    ) -> list[tuple[int, int, tuple[Row, ...], tuple[Row, ...]]]:
        """Where package of row ``j`` of ``c`` could go:
        ``(v, position, v's new rows, c's new rows)``.

        Ranked by the receiver's realised end plus the estimated extra time of the
        insertion (Layer 1's passage times; ties by UAV, then position), at most
        ``_PER_DEPOT`` per start depot, only those estimated to end before
        ``makespan``. A place at the start of a tour may also start from the depot
        nearest the package (a UAV's first depot is free).
        """
        t = self.times
        uc = self.uavs[c]
        d, g, d2 = uc.rows[j]
        if g is None:  # a reposition: nothing to relocate
            return []
        rows_c = list(uc.rows[:j]) + list(uc.rows[j + 1 :])
        if j < len(rows_c):  # the next subtask now starts where the removed one started
            _, g2, e = rows_c[j]
            rows_c[j] = (d, g2, e)
        rows_c_t = tuple(rows_c)
        dg, gd = t.dg[:, g], t.gd[g, :]
        back = int(np.argmin(gd))
        out_ = int(np.argmin(dg))
        limit = makespan - _EPS
        # every UAV but c, from the slot arrays
        sv, spos, sdep, skind, sfirst = self._slots()
        keep = sv != c
        sv, spos, sdep, skind, sfirst = sv[keep], spos[keep], sdep[keep], skind[keep], sfirst[keep]
        dep = np.where(skind == 2, out_, sdep)
        cost = np.where(
            skind == 0,
            dg[dep] + gd[dep],
            np.where(skind == 1, dg[dep] + gd[back], dg[out_] + gd[back]),
        )
        alt = (spos == 0) & (skind == 0)
        alt_cost = dg[out_] + gd[np.where(alt, sfirst, 0)]
        use_alt = alt & (alt_cost < cost)
        cost = np.where(use_alt, alt_cost, cost)
        dep = np.where(use_alt, out_, dep)
        kind = np.where(use_alt, 3, skind)
        est = self.ends[sv] + cost
        ok = np.isfinite(self.ends[sv]) & (est < limit)
        est, sv, spos, dep, kind = est[ok], sv[ok], spos[ok], dep[ok], kind[ok]
        # c itself, without the package: another place in its own tour
        base = self.ends[c] - self._realised(c, j)
        c_cands: list[tuple[float, int, int, int]] = []  # est, pos, depot, kind
        if math.isfinite(base):
            if not rows_c_t:
                cost_c = float(dg[out_] + gd[back])
                if base + cost_c < limit:
                    c_cands.append((base + cost_c, 0, out_, 2))
            for p in range(len(rows_c_t) + 1) if rows_c_t else ():
                if p == len(rows_c_t):
                    a = rows_c_t[-1][2]
                    cand = (float(dg[a] + gd[back]), a, 1, (a, g, back))
                else:
                    a = rows_c_t[p][0]
                    cand = (float(dg[a] + gd[a]), a, 0, (a, g, a))
                    if p == 0:
                        a0 = rows_c_t[0][0]
                        cost0 = float(dg[out_] + gd[a0])
                        if cost0 < cand[0]:
                            cand = (cost0, out_, 3, (out_, g, a0))
                if not base + cand[0] < limit or (p == j and cand[3] == (d, g, d2)):
                    continue  # too late, or the move that changes nothing
                c_cands.append((base + cand[0], p, cand[1], cand[2]))
        if c_cands:
            ce, cp, cd, ck = (np.asarray(x) for x in zip(*c_cands, strict=True))
            est = np.concatenate([est, ce.astype(float)])
            sv = np.concatenate([sv, np.full(len(c_cands), c, dtype=np.int64)])
            spos = np.concatenate([spos, cp.astype(np.int64)])
            dep = np.concatenate([dep, cd.astype(np.int64)])
            kind = np.concatenate([kind, ck.astype(np.int64)])
        order = np.lexsort((spos, sv, est))
        per_depot: dict[int, int] = {}
        out = []
        for k in order.tolist():
            a = int(dep[k])
            if per_depot.get(a, 0) >= _PER_DEPOT:
                continue
            per_depot[a] = per_depot.get(a, 0) + 1
            v, p = int(sv[k]), int(spos[k])
            rows = rows_c_t if v == c else self.uavs[v].rows
            kk = int(kind[k])
            if kk == 0:
                row: Row = (a, g, a)
            elif kk == 1 or kk == 2:
                row = (a, g, back)
            else:
                row = (out_, g, rows[0][0])
            out.append((v, p, (*rows[:p], row, *rows[p:]), rows_c_t))
            if len(out) >= _CANDIDATES:
                break
        return out

    def _realised(self, c: int, j: int) -> float:
        """Realised duration of row ``j`` of ``c`` (0 if it was skipped or failed)."""
        for p in self.uavs[c].paths:
            if p.request.round == j:
                return p.end - p.request.start
        return 0.0


def improve_plan(
    space: SearchSpace,
    tours: Sequence[Sequence[tuple[int, int | None, int]]],
    result: PlanningResult,
    times: PassageTimes,
    *,
    planner: PlannerSpec,
    options: PlannerOptions | None = None,
    payment: np.ndarray | None = None,
    rounds: int = DEFAULT_IMPROVE_ROUNDS,
    seconds: float | None = None,
    ride_stage: bool = True,
    ride_cp: float = 0.0,
    ride_lns: float = 0.0,
) -> tuple[PlanningResult, FeedbackReport]:
    """Lower the makespan of a realised plan by re-allocating around its congestion.

    Parameters
    ----------
    space
        The search space the plan was made on.
    tours
        The tours ``result`` realised (Layer 1's, :attr:`uavhitch.allocation.Allocation.tours`:
        subtasks ``(d, g, d')`` with ``g`` a point index ``K..K+M-1`` or ``None``).
    result
        :func:`uavhitch.planning.plan_tours`'s result for ``tours``.
    times
        Layer 1's passage times (they rank the candidate insertions).
    planner
        The planner that made ``result``; every candidate is planned with it.
    options, payment
        As given to :func:`~uavhitch.planning.plan_tours`.
    rounds
        Iterations at most (``0``: return ``result`` unchanged). Deterministic.
    seconds
        Optional wall-clock budget in seconds, checked before every candidate move
        (a round it interrupts is dropped; the final plan's verification comes after
        it). The result then depends on the machine's speed.
    ride_stage
        Run the ride stage first (:mod:`uavhitch.rides`; ``rounds`` × 80 iterations of
        its search, at most 20,000, and at most half of ``seconds``); ``False``: the
        search below alone (an ablation).
    ride_cp
        CP-SAT's deterministic time for the ride stage's exact-model search after its
        LNS (:func:`uavhitch.rides_cp.optimise_rides`: the ride subtasks as a flexible
        job shop over candidate ways, started from the LNS's schedule, kept only when
        strictly earlier); ``0`` (the default): off.
    ride_lns
        Deterministic time of a large-neighbourhood search around that exact model
        (after its solve, or from the LNS's schedule when ``ride_cp`` is 0: a few
        packages freed per step, the others kept on their ways and in their order,
        each sub-model solved by CP-SAT); ``0`` (the default): off.

    Returns
    -------
    result, report
        The best plan found (``result`` itself when no move was accepted) and what the
        search did. The plan never ends later and never delivers fewer packages than
        ``result``'s.

    Raises
    ------
    InvalidInputError
        ``rounds`` not an integer >= 0, ``seconds`` not a finite number > 0, ``ride_cp``
        or ``ride_lns`` not a finite number >= 0, or tours
        that do not match ``result``.
    """
    if isinstance(rounds, bool) or not isinstance(rounds, int | np.integer) or rounds < 0:
        raise InvalidInputError(f"improve rounds must be an integer >= 0, got {rounds!r}")
    if seconds is not None and (
        isinstance(seconds, bool)
        or not isinstance(seconds, int | float)
        or not math.isfinite(seconds)
        or seconds <= 0
    ):
        raise InvalidInputError(f"improve seconds must be a finite number > 0, got {seconds!r}")
    for name, value in (("ride_cp", ride_cp), ("ride_lns", ride_lns)):
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
            or value < 0
        ):
            raise InvalidInputError(f"{name} must be a finite number >= 0, got {value!r}")
    t_start = time.perf_counter()
    k = space.n_depots
    if len(tours) != len(result.paths):
        raise InvalidInputError(
            f"{len(tours)} tours for a planning result of {len(result.paths)} UAVs"
        )
    options = options or PlannerOptions()
    counters = result.counters
    rows_of = [
        tuple((int(d), None if g is None else int(g) - k, int(d2)) for d, g, d2 in tour)
        for tour in tours
    ]
    by_uav: dict[int, list[tuple[int, str]]] = {}
    for g, u, reason in result.failures:
        if u >= 0:
            by_uav.setdefault(u, []).append((g, reason))
    skipped: dict[int, list[str]] = {}
    for msg in result.skipped:  # "u{n} round {j}: ..."
        skipped.setdefault(int(msg.split(" ", 1)[0][1:]), []).append(msg)
    uavs = []
    for n, rows in enumerate(rows_of):
        paths = result.paths[n]
        hold = sum(leg.end - leg.begin for p in paths for leg in p.legs if leg.kind == "hold")
        end = paths[-1].end if paths else 0.0
        failed = tuple(by_uav.get(n, ()))
        uavs.append(_Uav(rows, paths, failed, tuple(skipped.get(n, ())), end, hold, _occ(paths)))
    n_failed = sum(len(u.failed) for u in uavs)
    search = _Search(space, times, planner, options, counters, uavs, n_failed)
    first_key = search.key()
    hold_before = sum(u.hold for u in uavs)
    accepted = 0
    stopped = "rounds"
    it = 0
    deadline = math.inf if seconds is None else t_start + seconds
    ride_report: RideStageReport | None = None
    applied = False
    if ride_stage and rounds and time.perf_counter() < deadline:
        # the ride stage: half of a wall-clock budget at most
        ride_deadline = math.inf if seconds is None else t_start + seconds / 2
        iterations = min(rounds * _RIDE_ITERATIONS_PER_ROUND, _RIDE_MAX_ITERATIONS)
        staged, ride_report = _ride_stage(
            search, iterations, ride_deadline, first_key, ride_cp=ride_cp, ride_lns=ride_lns
        )
        if staged is not None:
            search = staged
            applied = True
    while it < rounds:
        if time.perf_counter() >= deadline:
            stopped = "seconds"
            break
        it += 1
        cur = search.key()
        order = sorted(range(len(uavs)), key=lambda n: (-search.ends[n], n))[:_TRIED]
        best: tuple[tuple[int, float, float], dict[int, _Uav]] | None = None
        limit = cur[1] * (1 + _EPS) + _EPS
        out_of_time = False
        for c in order:
            search.cache.clear()
            for relocation, move in search.moves(c, cur[1]):
                if time.perf_counter() >= deadline:  # mid-round: drop the round
                    out_of_time = True
                    break
                new = search.evaluate(move, limit, relocation=relocation)
                if new is not None and _better(key := search.key_with(new), cur):
                    best = (key, new)  # first improvement
                    break
            if best is not None or out_of_time:
                break
        if best is not None:
            search.apply(best[1])
            accepted += 1
        elif out_of_time:
            stopped = "seconds"
            break
        else:
            stopped = "converged"
            break
    makespan_before = first_key[1]
    if not accepted and not applied:
        report = FeedbackReport(
            it,
            0,
            search.evaluations,
            0,
            makespan_before,
            makespan_before,
            hold_before,
            hold_before,
            time.perf_counter() - t_start,
            stopped,
            ride_report,
        )
        return result, report
    final = _result(search, space, result, planner, payment)
    violations = verify_plan(final.plan)
    if violations:  # a defect: keep the first plan, which the caller verifies itself
        logger.warning(
            "feedback: the improved plan has %d violations (first: %s); keeping the first",
            len(violations),
            violations[0],
        )
        report = FeedbackReport(
            it,
            accepted,
            search.evaluations,
            0,
            makespan_before,
            makespan_before,
            hold_before,
            hold_before,
            time.perf_counter() - t_start,
            "unverified",
            ride_report,
        )
        return result, report
    moved = _moved(rows_of, [u.rows for u in search.uavs])
    report = FeedbackReport(
        rounds=it,
        accepted=accepted,
        evaluations=search.evaluations,
        moved_packages=moved,
        makespan_before=makespan_before,
        makespan_after=float(final.plan.metrics["makespan"]),
        hold_before=hold_before,
        hold_after=sum(u.hold for u in search.uavs),
        seconds=time.perf_counter() - t_start,
        stopped=stopped,
        rides=ride_report,
    )
    logger.info(
        "feedback: makespan %.1f s -> %.1f s in %d rounds (%d moves, %d evaluations, %.2f s)",
        report.makespan_before,
        report.makespan_after,
        report.rounds,
        report.accepted,
        report.evaluations,
        report.seconds,
    )
    return final, report


def _ride_stage(
    search: _Search,
    iterations: int,
    deadline: float,
    first_key: tuple[int, float, float],
    *,
    ride_cp: float = 0.0,
    ride_lns: float = 0.0,
) -> tuple[_Search | None, RideStageReport]:
    """The ride stage: the ride subtasks' schedule optimised on dedicated UAVs, the
    flight-only packages re-allocated around it; the new state if it is better.

    1. The ride packages are those whose subtask rides a vehicle in the plan.
    2. :func:`uavhitch.rides.schedule_rides` schedules them, one per UAV (UAVs
       ``0..R-1``), from ``t = 0``; with ``ride_cp > 0`` or ``ride_lns > 0``,
       :func:`uavhitch.rides_cp.optimise_rides` then searches the exact model from it.
    3. Layer 1 (:func:`uavhitch.allocation.allocate`, ``mct``) allocates every other
       package of the tours to the other ``N - R`` UAVs; then, while it lowers the
       estimated latest end, the last package of the latest flight-only tour moves to
       the ride UAV where it would end earliest after its ride.
    4. Every UAV is planned with the plan's planner: each ride UAV against the rides
       of all the others (its ride can only end earlier than in the schedule), then
       the other UAVs against all of them.

    The state is returned only when its key (failures, makespan, squared ends) is
    lower than ``first_key`` and it does not end later (more deliveries at a later end
    are not taken: the feedback never ends later).
    """
    t0 = time.perf_counter()
    space, times, old = search.space, search.times, search.uavs
    n_uavs = len(old)
    ride_pkgs = sorted(
        {
            p.request.package
            for u in old
            for p in u.paths
            if p.request.package is not None and any(leg.kind == "ride" for leg in p.legs)
        }
    )
    n_rides = len(ride_pkgs)

    def report(status: str, reason: str, **kw: object) -> RideStageReport:
        return RideStageReport(
            status,
            reason,
            n_rides,
            makespan_before=first_key[1],
            seconds=time.perf_counter() - t0,
            **kw,  # type: ignore[arg-type]
        )

    if not n_rides:
        return None, report("skipped", "no subtask rides a vehicle")
    if n_rides >= n_uavs:
        return None, report(
            "skipped", f"{n_rides} ride packages for {n_uavs} UAVs: one UAV each leaves none"
        )
    sched = schedule_rides(
        space,
        ride_pkgs,
        times,
        planner=search.planner,
        options=search.options,
        counters=search.counters,
        iterations=iterations,
        stall=_RIDE_STALL,
        deadline=deadline,
    )
    if sched is None:
        return None, report("not better", "a ride package has no path on a UAV of its own")
    cp_report = None
    if (ride_cp > 0 or ride_lns > 0) and time.perf_counter() < deadline:
        sched, cp = optimise_rides(
            space,
            sched,
            times,
            planner=search.planner,
            options=search.options,
            counters=search.counters,
            effort=ride_cp,
            deadline=deadline,
            lns=ride_lns,
        )
        cp_report = cp.to_dict()
    found: dict[str, object] = {
        "iterations": sched.iterations,
        "accepted": sched.accepted,
        "stopped": sched.stopped,
        "ride_makespan_first": sched.first_makespan,
        "ride_makespan": sched.makespan,
        "cp": cp_report,
    }
    ride_set = set(ride_pkgs)
    others = sorted(g for u in old for _, g, _ in u.rows if g is not None and g not in ride_set)
    k = space.n_depots
    n_fly = n_uavs - n_rides
    fly_tours: list[list[Row]] = [[] for _ in range(n_fly)]
    flown = _flight_times(space, times, others)
    if others:
        try:
            alloc = allocate(
                flown,
                list(range(k)),
                list(range(k, k + len(others))),
                n_fly,
                seed=0,
            )
        except (UnservableError, InvalidInputError) as exc:
            return None, report("not better", f"Layer 1 cannot allocate the others: {exc}", **found)
        if alloc.excluded_reasons:
            return None, report(
                "not better",
                f"Layer 1 leaves {len(alloc.excluded_reasons)} of the others out",
                **found,
            )
        fly_tours = [
            [(int(d), None if g is None else others[int(g) - k], int(d2)) for d, g, d2 in tour]
            for tour in alloc.tours
        ]
        fly_tours += [[] for _ in range(n_fly - len(fly_tours))]
    ride_rows, filled = _fill(flown, others, sched.paths, fly_tours)
    occ = [p.occupancy for p in sched.paths]
    new: list[_Uav] = []
    for a, rows in enumerate(ride_rows):
        table = ReservationTable(space.n_interchanges, space.capacity)
        for b, o in enumerate(occ):
            if b != a:
                for i, s, e in o:
                    table.add(i, s, e, strict=False)  # conflict-free together
        got = search.plan_uav(a, rows, table)
        assert got is not None  # no limit
        occ[a] = got.occupancy
        new.append(got)
    table = ReservationTable(space.n_interchanges, space.capacity)
    for o in occ:
        for i, s, e in o:
            table.add(i, s, e, strict=False)
    for v, rows in enumerate(fly_tours):
        got = search.plan_uav(n_rides + v, rows, table)
        assert got is not None
        new.append(got)
    n_failed = sum(len(u.failed) for u in new)
    staged = _Search(space, times, search.planner, search.options, search.counters, new, n_failed)
    key = staged.key()
    found["filled"] = filled
    found["makespan_after"] = key[1]
    if not _better(key, first_key) or key[1] > first_key[1] * (1 + _EPS) + _EPS:
        # better means fewer failures, or as many and an earlier end; never a later end
        return None, report("not better", "its plan is not better than the first", **found)
    logger.info(
        "feedback: ride stage: %d ride packages end at %.1f s (from %.1f s); plan %.1f s -> %.1f s",
        n_rides,
        sched.makespan,
        sched.first_makespan,
        first_key[1],
        key[1],
    )
    return staged, report("applied", "", **found)


def _flight_times(space: SearchSpace, times: PassageTimes, packages: list[int]) -> PassageTimes:
    """Layer 1's passage times of ``packages`` (in that order), kept only where the
    estimate is the straight flight.

    A flight-only package allocated to a depot that only a ride connects it to would
    queue behind the ride schedule; a package with no flown round trip at all keeps
    its estimates.
    """
    cols = np.asarray(packages, dtype=np.int64)
    dg = np.asarray(times.dg)[:, cols]
    gd = np.asarray(times.gd)[cols, :]
    fly = cdist(space.depot_xy, space.package_xy[cols]) / space.uav_speed

    def flown(est: np.ndarray, f: np.ndarray) -> np.ndarray:
        return np.isfinite(est) & (np.abs(est - f) <= 1e-9 * np.maximum(1.0, f))

    dg_f = np.where(flown(dg, fly), dg, np.inf)
    gd_f = np.where(flown(gd, fly.T), gd, np.inf)
    none = ~(np.isfinite(dg_f).any(axis=0) & np.isfinite(gd_f).any(axis=1))
    dg_f[:, none] = dg[:, none]
    gd_f[none, :] = gd[none, :]
    return PassageTimes(np.asarray(times.dd), dg_f, gd_f)


def _fill(
    flown: PassageTimes,
    others: Sequence[int],
    rides: Sequence[SubtaskPath],
    fly_tours: list[list[Row]],
) -> tuple[list[list[Row]], int]:
    """The ride UAVs' rows, with flight-only packages moved onto them from ``fly_tours``
    (in place); and the number moved.

    ``flown`` are the passage times of ``others`` (in that order) by straight flight
    (:func:`_flight_times`), so that a moved package never needs a ride. While it
    lowers the estimated latest end of the flight-only tours, the latest tour gives one
    round trip (a row from and back to one depot, or its last row) to a ride UAV:
    *before* its ride when the ride first holds at an interchange at least that long
    (the UAV then leaves later and boards in the same slot: its ride ends no later) and
    the row can start and end at the ride's depot, otherwise *after* its ride, at the
    ride UAV where it would end earliest (out from where that UAV is, back to the
    package's nearest depot). Among the rows that fit, the longest moves first.
    """
    col = {g: c for c, g in enumerate(others)}
    dg_c, gd_c = flown.dg, flown.gd

    def row_cost(row: Row) -> float:
        d, g, d2 = row
        if g is None:
            return float(flown.dd[d, d2])
        return float(dg_c[d, col[g]] + gd_c[col[g], d2])

    n = len(rides)
    prefix: list[list[Row]] = [[] for _ in range(n)]
    suffix: list[list[Row]] = [[] for _ in range(n)]
    first = np.asarray([p.request.depot_from for p in rides], dtype=np.int64)
    slack = np.zeros(n)
    for a, p in enumerate(rides):
        legs = p.legs
        if len(legs) >= 2 and legs[0].kind == "fly" and legs[1].kind == "hold":
            slack[a] = legs[1].end - legs[1].begin
    at = np.asarray([p.depot_to for p in rides], dtype=np.int64)
    ends = np.asarray([p.end for p in rides], dtype=float)
    est = [sum(row_cost(r) for r in rows) for rows in fly_tours]
    heap = [(-e, v) for v, e in enumerate(est) if fly_tours[v]]
    heapq.heapify(heap)
    moved = 0
    while heap:
        neg, v = heapq.heappop(heap)
        tour = fly_tours[v]
        while tour and tour[-1][1] is None:  # a trailing reposition serves nothing
            est[v] -= row_cost(tour.pop())
        if not tour:
            continue
        if -neg != est[v]:
            heapq.heappush(heap, (-est[v], v))
            continue
        limit = est[v] - _EPS * max(1.0, est[v])
        best: tuple[float, int, int, int, int] | None = None  # (-cost, before?, j, a, back)
        for j, row in enumerate(tour):
            d, g, d2 = row
            if g is None or (d != d2 and j != len(tour) - 1):
                continue  # removing it would break the tour's chain of depots
            cost = row_cost(row)
            c = col[g]
            rt = dg_c[first, c] + gd_c[c, first]
            fits = np.flatnonzero(rt <= slack)
            if fits.size:
                a = int(fits[np.argmin(rt[fits])])
                cand = (-cost, 0, j, a, int(first[a]))
            else:
                back = int(np.argmin(gd_c[c]))
                after = ends + dg_c[at, c] + gd_c[c, back]
                a = int(np.argmin(after))
                if not after[a] < limit:
                    continue
                cand = (-cost, 1, j, a, back)
            if best is None or cand < best:
                best = cand
        if best is None:
            break  # the latest tour cannot end earlier this way
        neg_cost, after_ride, j, a, back = best
        d, g, d2 = tour.pop(j)
        assert g is not None
        c = col[g]
        if after_ride:
            suffix[a].append((int(at[a]), g, back))
            ends[a] += dg_c[at[a], c] + gd_c[c, back]
            at[a] = back
        else:
            prefix[a].append((int(first[a]), g, int(first[a])))
            slack[a] -= dg_c[first[a], c] + gd_c[c, first[a]]
        est[v] += neg_cost
        heapq.heappush(heap, (-est[v], v))
        moved += 1
    rows = [
        [*prefix[a], (p.request.depot_from, p.request.package, p.depot_to), *suffix[a]]
        for a, p in enumerate(rides)
    ]
    return rows, moved


def _round_of(message: str) -> int:
    """The round of a skip message ``"u{n} round {j}: ..."``."""
    return int(message.split(" ", 3)[2].rstrip(":"))


def _occ(paths: Sequence[SubtaskPath]) -> tuple[tuple[int, float, float], ...]:
    return tuple(o for p in paths for o in p.occupancy)


def _better(a: tuple[int, float, float], b: tuple[int, float, float]) -> bool:
    """``a`` strictly better than ``b``, with a tolerance on the float parts."""
    if a[0] != b[0]:
        return a[0] < b[0]
    if a[1] < b[1] - _EPS * max(1.0, b[1]):
        return True
    if a[1] > b[1] + _EPS * max(1.0, b[1]):
        return False
    return a[2] < b[2] - 1e-9 * max(1.0, b[2])


def _moved(before: Sequence[Sequence[Row]], after: Sequence[Sequence[Row]]) -> int:
    """Packages whose UAV or place in its tour changed."""

    def where(tours: Sequence[Sequence[Row]]) -> dict[int, tuple[int, int]]:
        return {
            g: (n, j)
            for n, rows in enumerate(tours)
            for j, (_, g, _) in enumerate(rows)
            if g is not None
        }

    a, b = where(before), where(after)
    return sum(1 for g in a if b.get(g) != a[g])


def _result(
    search: _Search,
    space: SearchSpace,
    first: PlanningResult,
    planner: PlannerSpec,
    payment: np.ndarray | None,
) -> PlanningResult:
    """The :class:`PlanningResult` of the search's state (timings: the first pass's)."""
    done = [u.paths for u in search.uavs]
    failed = [(g, n, reason) for n, u in enumerate(search.uavs) for g, reason in u.failed]
    failed += [f for f in first.failures if f[1] < 0]
    plan = build_plan(space, planner.name, done, failed, payment)
    return PlanningResult(
        plan=plan,
        timings=first.timings,
        counters=search.counters,
        skipped=tuple(s for u in search.uavs for s in u.skipped),
        runtime=first.runtime,
        rounds=max((len(u.rows) for u in search.uavs), default=0),
        paths=tuple(done),
        failures=tuple(failed),
    )
