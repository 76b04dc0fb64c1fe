"""A lower bound on the optimal makespan that accounts for interchange capacity.

Layer 1's lower bound (:mod:`uavhitch.allocation.bounds`: the flow bound ``total / N``
and the longest round trip) ignores the capacity C̄ of the interchanges, so where many
packages can only be reached with a ride it says little: the plans queue at a few
interchanges, and nobody knows how far they are from the optimum. This module proves
more, with a time-window LP relaxation binary-searched on the makespan ``T``.

Forced boardings
----------------
A leg is *forced* to board when no flight-only way exists: in ``per_leg`` mode the out
leg of package ``g`` boards at least once iff ``min_d fly(d, g) > T̄/2`` (a straight
flight is the shortest flight-only way), likewise the back leg (flights are symmetric,
so a package forces both or neither); in ``round_trip`` mode a package with
``min_d fly(d, g) + min_d' fly(g, d') > T̄`` boards at least once on one of its legs
(one demand whose options are the boardings of both legs). Only the packages that the
plan must deliver count (by default those with a finite round trip in Layer 1's
estimate: the others fail in every plan).

The first boarding of a leg
---------------------------
The first boarding of a forced leg is reached by pure flight: from a depot at
``t >= 0`` (out leg), from the package (back leg). For each candidate interchange
``i`` and wait class ``w`` (the waits of the routes that board at ``i``: ``W_i`` for
crowdsourced routes, the timetable wait of a scheduled route at that stop), the option
has

* the earliest time ``a`` the UAV can be at ``i``: out, ``min_d fly(d, i)``; back, a
  lower bound on the arrival at ``g`` (``min_d dg[d, g]`` of Layer 1's estimate, the
  exact uncongested shortest time within the leg budget: a lower bound on any real
  out leg, holds only add) plus ``fly(g, i)``;
* a lower bound ``rem`` on the time from departing ``i`` to the end of the round trip,
  the larger of two: (a) the least vehicle time of a ride of the class from ``i`` to a
  stop ``k``, plus the static shortest time from ``k`` (flights and rides with their
  waits, no budgets: ``SearchSpace.time_bound``) to ``g`` and Layer 1's least back leg
  (out), or to the nearest depot (back); (b) the budget-aware shortest time from ``i``
  (Layer 1's exact estimate run from ``i`` with the flight left after the least flight
  to ``i``; for the back leg on a grid of 16 budgets, each rounded up) less the class's
  wait (the estimate charges a ride at most its route's wait plus its vehicle time);
* the flight budget as a filter: the flight to ``i`` plus the least flight from the
  ride's end ``k`` to the leg's end (rides free, ``SearchSpace.flight_bound``) must fit
  the leg's budget (``round_trip``: the battery less the least flight of the other
  leg), with the verifier's tolerance on the budget (``1e-6`` relative).

A boarding occupies ``i`` during ``[board, depart)`` with ``depart - board >= w``
(plan rule 6), so ``[board, board + w)`` lies inside the window ``[a, T - rem]``.

The LP
------
For a given ``T``, with the breakpoints of every interchange's timeline at all window
ends there: variables ``x[leg, option, k] >= 0``, the fraction of the leg's first
boarding done at the option's interchange in its elementary interval ``k``;
``sum x = 1`` per forced leg; per interchange and interval
``sum w x <= C̄ len_k``; per variable ``w x <= len_k`` (one UAV). Any plan with
makespan ``<= T`` gives a feasible point (the part of each first boarding's occupancy
in each interval, over ``w``), so an infeasible LP proves that no such plan exists. The
LP is solved as a maximum fractional assignment (``maximise sum x`` with ``sum x <= 1``
per leg, by HiGHS through :func:`scipy.optimize.linprog`); infeasibility is accepted
only with a verified certificate: HiGHS's dual values, clipped to a dual-feasible point
whose objective (an upper bound on ``sum x`` by weak duality, recomputed here in
floating point) is below the number of forced legs. Legs with the same options are
merged (a multiplicity instead of copies). The search runs from the smallest ``T`` at
which every forced leg has a usable window up to a feasible ``T`` (``upper``, or
doubling) and returns the largest ``T`` proven infeasible, to ``tol`` seconds; the
bound is ``max(Layer 1's bound, that T)``.

The integral stage
------------------
The LP may split a leg's boarding over several interchanges. From the LP's bound on,
a MILP (HiGHS, :func:`scipy.optimize.milp`) gives each option an integer ``y`` (the
legs of a merged demand that board first there, summing to the demand's legs) under
every interchange's interval conditions: for every window start ``s`` and end ``e``
there, ``sum w y <= C̄ (e - s)`` over the options whose windows lie in ``[s, e]`` (their
boardings lie in it: at most C̄ at once), and for C̄ >= 2 also ``sum y <= C̄ floor((e -
s) / w_min)`` (occupancy intervals with at most C̄ at once split into C̄ chains of
disjoint ones, each with at most ``floor((e - s) / w)`` of them). Any plan gives an
integer point, so an infeasible MILP is a proof (trusted to HiGHS, with the right-hand
sides widened by ``1e-7`` relative against its tolerances); a MILP that hits its time
limit proves nothing. The same binary search runs from the LP's bound.

The linked LP (``linked``, off by default; ``per_leg`` mode)
------------------------------------------------------------
The models above treat a package's two legs apart: its back leg may board as early as
if its out leg had never queued. The linked LP couples them and keeps each first
boarding in one piece, on a time grid of ``linked_grid`` = δ seconds. Variables
``x[leg, option, g] >= 0``: the leg's first boarding at the option's interchange starts
in ``[g δ, (g + 1) δ)``, for ``floor(lo / δ) <= g <= floor((T - w - rem) / δ)``; and
``a_p`` in ``[0, T]``, package ``p``'s arrival. Rows:

* ``sum x <= 1`` per leg, and the LP maximises ``sum x`` (every leg at 1: feasible);
* capacity: at every interchange and grid point ``g``, the boardings there that start
  in ``(g - s, g]`` grid steps, ``s = floor(w / δ)`` (``w`` less the verifier's
  tolerance), at most C̄: each of them has started before ``(g + 1) δ`` and lasts to
  at least ``(g + 1) δ`` (it started at or after its own grid point and occupies at
  least ``s δ``), so they all hold the interchange at one instant;
* the out link ``sum (g δ + w + on) x <= a_p`` over the out leg's options: the UAV
  departs the interchange at least ``w`` after boarding, then needs at least ``on``
  (the out leg's part of ``rem``, before Layer 1's back leg is added) to reach the
  package;
* the back link ``a_p <= sum (g δ - fly) x + δ`` over the back leg's options: the back
  leg starts at the package after ``a_p`` and flies straight (``fly``) to its first
  boarding, which starts before ``(g + 1) δ``.

Any plan with makespan ``<= T`` gives an integer point (its first boardings' grid
starts and its arrivals), so an infeasible LP proves that none exists. It is solved by
HiGHS with a checked certificate: with HiGHS's duals clipped to ``y >= 0``, weak
duality gives ``sum x <= b.y + ub.max(c - A^T y, 0)``, recomputed here; below the legs'
count it proves the bound. Binary-searched from the bounds above up to ``upper`` (or
doubling). The grid costs at most δ on each back link.

Pairs (``pairs``, off by default; ``per_leg`` mode)
----------------------------------------------------
The linked LP keeps the link between a package's legs only on average: a leg may split
its first boarding into an early and a late part, and the out leg's early part pays
for the back leg's early part. The *pairs* model (a Dantzig–Wolfe reformulation of the
same rows) makes the link exact within each column: a column is one package's pair of
first boardings, an out option and grid start and a back one that some arrival ``a``
in ``[0, T]`` allows together (``g δ + w + on <= a <= g' δ - fly + δ``); the master
keeps the capacity rows and ``sum λ <= 1`` per package, and maximises the packages
served. Any plan with makespan ``<= T`` gives an integer point (each package's pair of
first boardings). Columns are generated (OR-Tools GLOP, which keeps its basis as
columns are added): for the master's duals ``y >= 0`` on the capacity rows, each
package's cheapest compatible pairs (their ``y``-cost) are found exactly, a prefix
minimum over its out options sorted by their time. The same pricing gives the
certificate: for any ``y >= 0``, Lagrangian relaxation of the capacity rows bounds the
packages served by ``b.y + sum_p max(0, 1 - v_p(y))`` (``v_p``: the package's least
``y``-cost), recomputed here; below the package count it proves that no plan ends by
``T``. A package may still be split over several pairs. Binary-searched from the linked
LP's bound up to ``upper``. At 10,000 packages on a 10 s grid the linked LP proves
nothing at 1,750 s where the pairs prove 1,775 s (BENCHMARKS.md, "Session 10").

What is relaxed (all keep the bound valid): later boardings of a leg, waits
before boarding and holds, the budget beyond the filters above, the sequence of a
UAV's subtasks (their windows are those of a UAV that does nothing else), the
contiguity of a boarding (both models let it be preempted in time; the LP also splits
it over interchanges).
The bound holds for plans that satisfy the rules of docs/plan-format.md; the
verifier's tolerances (``1e-6``) on waits and overlaps can move it by microseconds.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from uavhitch.errors import InvalidInputError
from uavhitch.passage import PassageTimes
from uavhitch.planning.space import SearchSpace

__all__ = ["SOLVERS", "CongestionBound", "congestion_bound"]

logger = logging.getLogger(__name__)

#: Relative and absolute tolerance on the flight budget (the verifier's defaults): a
#: leg whose flight exceeds the budget by less is accepted by ``uavhitch verify``.
_BUDGET_TOL = 1e-6
#: A maximum assignment short of the forced legs by less than this (relative) counts
#: as feasible.
_FEASIBLE_RTOL = 1e-9
#: Most variables (option, interval) of the LP; beyond, the windows are widened to a
#: grid (a relaxation) until they fit.
_MAX_VARIABLES = 4_000_000
#: Scale of the max-flow capacities (integers): ``2**20`` units per forced leg.
_SCALE = 1 << 20
#: The LP solvers: OR-Tools max flow (default) and HiGHS.
SOLVERS = ("flow", "lp")
#: Packages handled at once when the options are built.
_CHUNK = 256


@dataclass(frozen=True)
class CongestionBound:
    """Result of :func:`congestion_bound`.

    Attributes
    ----------
    bound_s
        The lower bound on the optimal makespan: ``max(layer1_bound_s, lp_bound_s)``.
    layer1_bound_s
        Layer 1's lower bound (flow bound and longest round trip) it was combined with.
    lp_bound_s
        The largest makespan the capacity LP proved infeasible (0 without forced legs).
    lp_feasible_s
        The smallest makespan tried at which the LP was feasible (``lp_bound_s`` +
        at most ``tol``; ``inf`` if none was tried): the relaxation proves nothing above it.
    integral_bound_s
        The largest makespan the integral assignment (each forced leg boards first at
        one interchange; :func:`congestion_bound`'s ``integral``) proved infeasible, at
        least ``lp_bound_s`` (equal to it when not run).
    forced_legs
        Forced demands: legs in ``per_leg`` mode, packages in ``round_trip`` mode.
    forced_packages
        Packages with a forced boarding.
    demand
        Per interchange (index), the forced demands that may make their first boarding
        there (at any makespan).
    load
        Per interchange, the LP's boardings (fractional) at ``lp_feasible_s``.
    binding
        Interchanges whose capacity appears in the infeasibility certificate at
        ``lp_bound_s``, most binding first.
    lp_solves
        LPs solved.
    seconds
        Wall-clock seconds of the whole computation.
    linked_bound_s
        The largest makespan the linked LP (:func:`congestion_bound`'s ``linked``)
        proved infeasible, at least ``max(lp_bound_s, integral_bound_s)`` (equal to it
        when not run).
    pairs_bound_s
        The largest makespan the pairs model (:func:`congestion_bound`'s ``pairs``)
        proved infeasible, at least ``linked_bound_s`` (equal to it when not run).
    """

    bound_s: float
    layer1_bound_s: float
    lp_bound_s: float
    lp_feasible_s: float
    integral_bound_s: float
    forced_legs: int
    forced_packages: int
    demand: Mapping[int, int] = field(default_factory=dict)
    load: Mapping[int, float] = field(default_factory=dict)
    binding: tuple[int, ...] = ()
    lp_solves: int = 0
    seconds: float = 0.0
    linked_bound_s: float = 0.0
    pairs_bound_s: float = 0.0

    def to_dict(self) -> dict[str, object]:
        """JSON-ready numbers (interchanges as ``"i<index>"``)."""
        return {
            "bound_s": self.bound_s,
            "layer1_bound_s": self.layer1_bound_s,
            "lp_bound_s": self.lp_bound_s,
            "lp_feasible_s": self.lp_feasible_s if math.isfinite(self.lp_feasible_s) else None,
            "integral_bound_s": self.integral_bound_s,
            "linked_bound_s": self.linked_bound_s,
            "pairs_bound_s": self.pairs_bound_s,
            "forced_legs": self.forced_legs,
            "forced_packages": self.forced_packages,
            "demand": {f"i{i}": n for i, n in self.demand.items()},
            "load": {f"i{i}": round(v, 6) for i, v in self.load.items()},
            "binding": [f"i{i}" for i in self.binding],
            "lp_solves": self.lp_solves,
            "seconds": self.seconds,
        }

    def summary(self) -> str:
        """One line: the bound and where it comes from."""
        best = max(self.lp_bound_s, self.integral_bound_s, self.linked_bound_s, self.pairs_bound_s)
        lp = best > self.layer1_bound_s
        where = f", binding {', '.join(f'i{i}' for i in self.binding[:6])}" if lp else ""
        return (
            f"congestion lower bound {self.bound_s:,.1f} s (from "
            f"{'the capacity LP' if lp else 'Layer 1'}; Layer 1 {self.layer1_bound_s:,.1f} s,"
            f" the capacity LP {self.lp_bound_s:,.1f} s, integral"
            f" {self.integral_bound_s:,.1f} s"
            + (
                f", linked {self.linked_bound_s:,.1f} s"
                if self.linked_bound_s > max(self.lp_bound_s, self.integral_bound_s)
                else ""
            )
            + (
                f", pairs {self.pairs_bound_s:,.1f} s"
                if self.pairs_bound_s > self.linked_bound_s
                else ""
            )
            + f": {self.forced_legs} forced boardings"
            f" of {self.forced_packages} packages{where}; {self.lp_solves} LPs,"
            f" {self.seconds:.2f} s)"
        )


@dataclass(frozen=True)
class _Options:
    """Every (demand, first-boarding option), demands merged by identical options."""

    demand: np.ndarray  # (O,) merged demand index
    inter: np.ndarray  # (O,) interchange
    wait: np.ndarray  # (O,) occupancy w > 0
    lo: np.ndarray  # (O,) earliest boarding
    rem: np.ndarray  # (O,) least time from departing to the end of the round trip
    mult: np.ndarray  # (D,) legs per merged demand
    n_legs: int
    n_packages: int
    demand_per_inter: dict[int, int]


@dataclass(frozen=True)
class _Windows:
    """Per forced package (rows) and wait class (columns): the first boarding's window
    on each leg and the least times around it (``inf``: not an option)."""

    pkgs: np.ndarray  # (P,) forced packages
    inter: np.ndarray  # (C,) interchange of each wait class
    wait: np.ndarray  # (C,) its occupancy w
    lo_out: np.ndarray  # (P, C) earliest first boarding of the out leg
    rem_out: np.ndarray  # (P, C) least time from departing to the end of the round trip
    to_pkg: np.ndarray  # (P, C) least time from departing to the package (out leg)
    lo_back: np.ndarray  # (P, C) earliest first boarding of the back leg
    rem_back: np.ndarray  # (P, C) least time from departing to a depot (back leg)
    fly_back: np.ndarray  # (P, C) flight from the package to the class's interchange
    arrive: np.ndarray  # (P,) least arrival at the package (Layer 1's estimate)
    per_leg: bool


def _limit(budget: float) -> float:
    return budget + _BUDGET_TOL * max(1.0, budget)


def _check_number(name: str, value: object, *, positive: bool = False) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float, np.integer, np.floating))
        or not math.isfinite(float(value))
        or float(value) < 0
        or (positive and float(value) <= 0)
    ):
        need = "> 0" if positive else ">= 0"
        raise InvalidInputError(f"{name} must be a finite number {need}, got {value!r}")
    return float(value)


def congestion_bound(
    space: SearchSpace,
    times: PassageTimes | None = None,
    *,
    packages: Sequence[int] | np.ndarray | None = None,
    layer1_bound: float | None = None,
    upper: float | None = None,
    tol: float = 1.0,
    solver: str = "flow",
    integral: bool = True,
    milp_seconds: float = 10.0,
    budget_aware: bool = True,
    linked: bool = False,
    linked_grid: float = 5.0,
    pairs: bool = False,
) -> CongestionBound:
    """A lower bound on the makespan of every plan that delivers ``packages``.

    Parameters
    ----------
    space
        The search space (positions, waits, routes, budget, capacity C̄, fleet N).
    times
        Uncongested shortest passage times that are *lower bounds* on real legs:
        :func:`uavhitch.planning.passage_times` of ``space`` (its default leg budget:
        T̄/2 per leg, the whole T̄ in ``round_trip`` mode). Do not pass
        :func:`uavhitch.solver.passage_times` in ``round_trip`` mode (its half-battery
        legs are not lower bounds). ``None``: computed here.
    packages
        Package indices that the plans must deliver (distinct). ``None``: every package
        with a finite round trip in ``times`` (the others fail in every plan).
    layer1_bound
        Layer 1's lower bound for these packages (``Allocation.lower_bound`` of an
        allocation on valid lower-bound times); ``None``: computed here
        (:func:`uavhitch.allocation.allocate` on ``times``).
    upper
        A makespan at which the search starts its upper end (e.g. a plan's makespan);
        ``None``: found by doubling.
    tol
        Seconds: the binary search stops when the infeasible and feasible makespans
        are this close.
    solver
        ``"flow"`` (default): the LP as a maximum flow (OR-Tools, exact integers; each
        interchange's options occupy it for its least wait, which is the LP itself
        unless routes of different waits board there); ``"lp"``: the LP with each
        option's own wait, by HiGHS (slower: minutes at 10,000 packages).
    integral
        Then go on from the LP's bound with the integral assignment: each forced leg
        makes its first boarding at *one* interchange (integer ``y``), with every
        interchange's interval conditions ``sum w y <= C̄ (e - s)`` over the options whose
        windows lie in ``[s, e]`` (and, for C̄ >= 2, ``sum y <= C̄ floor((e - s) / w)``),
        a MILP solved by HiGHS (:func:`scipy.optimize.milp`), binary-searched the same
        way. Skipped (with a log line) when it would have more than ``2e6`` nonzeros.
    milp_seconds
        Time limit of one MILP (s); a MILP that ends without an answer proves nothing
        (the search treats it as feasible).
    budget_aware
        Strengthen ``rem`` with Layer 1's estimate run from every candidate interchange
        (one label search each); skipped, with a log line, when (candidates + depots) x
        ride edges exceeds ``2e6`` (dense transit), leaving the static bounds.
    linked
        Then go on with the *linked* LP (``per_leg`` mode; off by default): the first
        boardings of a package's out and back legs coupled through its arrival, each
        boarding non-preemptive on a time grid (module docstring, "The linked LP"),
        binary-searched from the largest bound so far (Layer 1's included) up to
        ``upper``. HiGHS, tens of seconds per LP at 10,000 packages; a makespan whose
        LP would have more than ``4e5`` variables or ``8e6`` nonzeros is left unproven
        (the search goes lower).
    linked_grid
        The linked LP's time grid, seconds (> 0): finer is stronger and larger.
    pairs
        Then go on with the *pairs* model (implies ``linked``; ``per_leg`` mode; off by
        default): the linked LP's Dantzig–Wolfe reformulation, each package's two first
        boardings one column whose link holds exactly (module docstring, "Pairs"), by
        column generation with a checked Lagrangian certificate, binary-searched from
        the linked LP's bound up to ``upper``, on the same grid. Seconds per makespan
        at 10,000 packages; a model that does not converge in 2,000 rounds proves
        nothing at that makespan.

    Returns
    -------
    CongestionBound

    Raises
    ------
    InvalidInputError
        A ``tol``, ``upper`` or ``layer1_bound`` that is not a finite number (``tol``
        > 0, the others >= 0), ``upper`` below ``layer1_bound``, ``times`` of other
        dimensions than ``space``, bad package indices.

    Examples
    --------
    Three packages beyond the reach of flight alone, each served only through one
    interchange that holds one UAV at a time (wait 100 s): the three boardings queue.

    >>> import numpy as np
    >>> from uavhitch.planning import SearchSpace, SpaceRoute
    >>> space = SearchSpace(
    ...     depot_xy=[[0.0, 0.0]], package_xy=[[900.0, 0.0]] * 3,
    ...     interchange_xy=[[100.0, 0.0], [800.0, 0.0]], wait=[100.0, 100.0],
    ...     routes=[SpaceRoute("r", (0, 1), np.array([0.0, 70.0])),
    ...             SpaceRoute("s", (1, 0), np.array([0.0, 70.0]))],
    ...     uav_speed=10.0, flight_budget=40.0, n_uavs=3)
    >>> b = congestion_bound(space, tol=0.01)
    >>> b.forced_legs, round(b.bound_s, 1)
    (6, 580.0)
    """
    t0 = time.perf_counter()
    if solver not in SOLVERS:
        raise InvalidInputError(f"solver must be one of {', '.join(SOLVERS)}, got {solver!r}")
    tol = _check_number("tol", tol, positive=True)
    milp_seconds = _check_number("milp_seconds", milp_seconds, positive=True)
    linked_grid = _check_number("linked_grid", linked_grid, positive=True)
    linked = bool(linked or pairs)
    if upper is not None:
        upper = _check_number("upper", upper)
    if layer1_bound is not None:
        layer1_bound = _check_number("layer1_bound", layer1_bound)
    if upper is not None and layer1_bound is not None and upper < layer1_bound:
        raise InvalidInputError(
            f"upper = {upper} s is below layer1_bound = {layer1_bound} s: a plan's makespan "
            "cannot be below a lower bound (wrong plan or wrong bound?)"
        )
    k, m = space.n_depots, space.n_packages
    if times is None:
        from uavhitch.planning.estimate import passage_times

        times = passage_times(space)
    elif not isinstance(times, PassageTimes):
        raise InvalidInputError(f"times must be a PassageTimes, got {type(times).__name__}")
    elif times.dg.shape != (k, m) or times.gd.shape != (m, k):
        raise InvalidInputError(
            f"times are for {times.n_depots} depots and {times.n_packages} packages, the space "
            f"has {k} and {m}"
        )
    arrive = times.dg.min(axis=0) if k else np.full(m, math.inf)
    back = times.gd.min(axis=1) if k else np.full(m, math.inf)
    if packages is None:
        must = np.flatnonzero(np.isfinite(arrive) & np.isfinite(back))
    else:
        must = _check_packages(packages, m)
        bad = must[~(np.isfinite(arrive[must]) & np.isfinite(back[must]))]
        if bad.size:
            raise InvalidInputError(
                f"package {int(bad[0])} has no finite round trip in times: no plan delivers it"
            )
    if layer1_bound is None:
        layer1_bound = _layer1_bound(space, times, must)
    win = _windows(space, arrive, back, must, budget_aware=budget_aware)
    opts = _merge(win)
    logger.info(
        "congestion bound: %d forced demands of %d packages, %d options (%d merged demands)",
        opts.n_legs,
        opts.n_packages,
        opts.lo.size,
        opts.mult.size,
    )
    lp = _LP(opts, space.capacity, solver)
    if opts.mult.size == 0:
        return CongestionBound(
            bound_s=float(layer1_bound),
            layer1_bound_s=float(layer1_bound),
            lp_bound_s=0.0,
            lp_feasible_s=math.inf,
            integral_bound_s=0.0,
            forced_legs=0,
            forced_packages=0,
            seconds=time.perf_counter() - t0,
        )
    # below t_min some demand has no usable window at all
    t_min = _least_makespan(opts)
    lo_t = t_min
    cert: tuple[int, ...] = ()
    first = lp.solve(t_min)
    if first.feasible:
        hi_t, hi_res = t_min, first
    else:
        lo_t, cert = t_min, first.binding
        hi_t = max(upper if upper is not None else 0.0, float(layer1_bound), t_min + tol)
        hi_res = lp.solve(hi_t)
        while not hi_res.feasible:
            if upper is not None and hi_t == upper:
                logger.warning(
                    "congestion bound: the LP is infeasible at upper = %.3f s (a plan that "
                    "does not deliver these packages?); searching higher",
                    upper,
                )
            if hi_res.proven:
                lo_t, cert = hi_t, hi_res.binding
            hi_t = 2.0 * hi_t
            hi_res = lp.solve(hi_t)
        while hi_t - lo_t > tol:
            mid = 0.5 * (lo_t + hi_t)
            res = lp.solve(mid)
            if res.feasible:
                hi_t, hi_res = mid, res
            elif res.proven:
                lo_t, cert = mid, res.binding
            else:  # the solver says no, the certificate does not confirm it: treat as yes
                logger.warning("congestion bound: unconfirmed infeasibility at %.3f s", mid)
                hi_t, hi_res = mid, res
    int_t = lo_t
    if integral:
        int_t, n_milp = _integral_search(opts, space.capacity, lo_t, hi_t, tol, milp_seconds)
        lp.solves += n_milp
    link_t = max(lo_t, int_t)
    if linked and win is not None and win.per_leg:
        # only makespans above every bound so far are worth proving
        start = max(link_t, float(layer1_bound))
        top = max(upper if upper is not None else 0.0, hi_t, start + tol)
        found, n_lin = _linked_search(win, space.capacity, start, top, tol, linked_grid)
        link_t = found if found > start else link_t
        lp.solves += n_lin
    elif linked:
        logger.info("congestion bound: the linked LP needs per_leg mode; skipped")
    pair_t = link_t
    if pairs and win is not None and win.per_leg:
        start = max(link_t, float(layer1_bound))
        top = max(upper if upper is not None else 0.0, hi_t, start + tol)
        found, n_pairs = _linked_search(
            win, space.capacity, start, top, tol, linked_grid, infeasible=_pairs_infeasible
        )
        pair_t = found if found > start else link_t
        lp.solves += n_pairs
    bound = max(float(layer1_bound), lo_t, int_t, link_t, pair_t)
    out = CongestionBound(
        bound_s=bound,
        layer1_bound_s=float(layer1_bound),
        lp_bound_s=lo_t,
        lp_feasible_s=hi_t,
        integral_bound_s=int_t,
        linked_bound_s=link_t,
        pairs_bound_s=pair_t,
        forced_legs=opts.n_legs,
        forced_packages=opts.n_packages,
        demand=dict(sorted(opts.demand_per_inter.items())),
        load=hi_res.load,
        binding=tuple(cert),
        lp_solves=lp.solves,
        seconds=time.perf_counter() - t0,
    )
    logger.info("%s", out.summary())
    return out


def _check_packages(packages: Sequence[int] | np.ndarray, m: int) -> np.ndarray:
    arr = np.asarray(packages)
    if arr.size == 0:
        return np.zeros(0, dtype=np.int64)
    if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.integer):
        raise InvalidInputError("packages must be a 1-D sequence of package indices (integers)")
    arr = arr.astype(np.int64)
    if (arr < 0).any() or (arr >= m).any():
        raise InvalidInputError(
            f"package indices must lie in [0, {m}), got {arr.min()}..{arr.max()}"
        )
    if np.unique(arr).size != arr.size:
        raise InvalidInputError("packages must be distinct")
    return np.sort(arr)


def _layer1_bound(space: SearchSpace, times: PassageTimes, must: np.ndarray) -> float:
    """Layer 1's lower bound on ``times`` for the packages ``must`` (0 if none)."""
    if must.size == 0:
        return 0.0
    from uavhitch.allocation import allocate

    k = space.n_depots
    alloc = allocate(times, list(range(k)), (k + must).tolist(), space.n_uavs)
    if alloc.unreachable:  # packages Layer 1 cannot serve: no bound is claimed for them
        trips = times.dg.min(axis=0)[must] + times.gd.min(axis=1)[must]
        return float(trips.max())
    return float(alloc.lower_bound)


def _ride_pairs(space: SearchSpace) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every ride of every route: (from, to, vehicle time, wait at the boarding stop)."""
    parts = []
    for r in space.routes:
        stops = np.asarray(r.stops, dtype=np.int64)
        pa, pb = np.triu_indices(stops.size, 1)
        w = r.wait if r.wait is not None else space.wait[stops]
        parts.append((stops[pa], stops[pb], r.times[pb] - r.times[pa], np.asarray(w)[pa]))
    if not parts:
        z = np.zeros(0)
        return z.astype(np.int64), z.astype(np.int64), z, z
    f, t, dt, w = (np.concatenate(c) for c in zip(*parts, strict=True))
    return f, t, dt.astype(float), w.astype(float)


def _windows(
    space: SearchSpace,
    arrive: np.ndarray,
    back: np.ndarray,
    must: np.ndarray,
    *,
    budget_aware: bool = True,
) -> _Windows | None:
    """Every forced package's first-boarding windows per wait class (module docstring);
    ``None`` when nothing can board."""
    k = space.n_depots
    n_i = space.n_interchanges
    e_from, e_to, e_dt, e_wait = _ride_pairs(space)
    if must.size == 0 or n_i == 0 or e_from.size == 0:
        return None
    # wait classes: one per (boarding interchange, wait); a zero wait occupies nothing
    keep = e_wait > 0
    e_from, e_to, e_dt, e_wait = e_from[keep], e_to[keep], e_dt[keep], e_wait[keep]
    if e_from.size == 0:
        return None
    cls_key, e_cls = np.unique(np.stack([e_from, e_wait], axis=1), axis=0, return_inverse=True)
    e_cls = e_cls.reshape(-1)
    c_inter = cls_key[:, 0].astype(np.int64)
    c_wait = cls_key[:, 1]
    n_c = c_inter.size
    per_leg = space.budget_mode == "per_leg"
    whole = space.flight_budget
    fd = space.fly_pi[:k].min(axis=0)  # (I,) least flight from a depot
    # static bounds per goal (SearchSpace.time_bound / flight_bound: min over x of the
    # all-pairs lb_time_ii / lb_flight_ii [i, x] + finish[x], without the all-pairs)
    lbt_dep = space.time_bound(fd)  # (I,) static time to the nearest depot
    lbf_dep = space.flight_bound(fd)  # (I,) least flight to a depot, rides free
    # straight flight from each package to its nearest depot
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(space.depot_xy).query(space.package_xy[must])
    near = np.asarray(dist, dtype=float) / space.uav_speed
    lim_forced = _limit(whole / 2.0) if per_leg else _limit(whole)
    forced_pkgs = must[(near > lim_forced) if per_leg else (2.0 * near > lim_forced)]
    lim_leg = _limit(whole / 2.0) if per_leg else _limit(whole)
    n_f = forced_pkgs.size
    # pass 1, static bounds (no budget but the flight filters), per package and class
    rem_out = np.full((n_f, n_c), math.inf)
    rem_back = np.full((n_f, n_c), math.inf)
    fly_back = np.zeros((n_f, n_c))  # flight from the package to the class's interchange
    b_back = np.full(n_f, lim_leg)
    chunk = _CHUNK
    for c0 in range(0, n_f, chunk):
        rows = slice(c0, c0 + chunk)
        g = forced_pkgs[rows]
        fg = space.fly_pi[k + g]  # (P, I) flights package <-> interchange
        lbt_g = np.stack([space.time_bound(row) for row in fg])  # (P, I) static time i -> g
        lbf_g = np.stack([space.flight_bound(row) for row in fg])  # (P, I) least flight
        near_g = near[np.searchsorted(must, g)]
        if per_leg:
            b_out = np.full(g.size, lim_leg)
        else:
            f_out = np.minimum(near_g, (fd[None, :] + lbf_g).min(axis=1))
            f_back = np.minimum(near_g, (fg + lbf_dep[None, :]).min(axis=1))
            b_out = lim_leg - f_back
            b_back[rows] = lim_leg - f_out
        # out: depot -> i by flight, ride e from i to e_to, then on to g
        ok = fd[e_from][None, :] + lbf_g[:, e_to] <= b_out[:, None]
        val = np.where(ok, e_dt[None, :] + lbt_g[:, e_to], math.inf)
        part = np.full((g.size, n_c), math.inf)
        np.minimum.at(part.T, e_cls, val.T)
        rem_out[rows] = part
        # back: g -> i by flight, ride e, then on to the nearest depot
        ok = fg[:, e_from] + lbf_dep[e_to][None, :] <= b_back[rows][:, None]
        val = np.where(ok, (e_dt + lbt_dep[e_to])[None, :], math.inf)
        part = np.full((g.size, n_c), math.inf)
        np.minimum.at(part.T, e_cls, val.T)
        rem_back[rows] = part
        fly_back[rows] = fg[:, c_inter]
    # pass 2, budget-aware times from the interchanges that are options (Layer 1's exact
    # estimate from there), less the wait at the boarding: the larger bound holds
    out_at = np.unique(c_inter[np.isfinite(rem_out).any(axis=0)])
    bucket = np.ceil((b_back[:, None] - fly_back) / (lim_leg / _BUDGET_STEPS)).astype(np.int64)
    bucket = np.minimum(bucket, _BUDGET_STEPS)
    levels = np.unique(bucket[np.isfinite(rem_back) & (bucket >= 1)])
    work = (out_at.size + space.n_depots) * max(1, space.ride_to.size)
    if budget_aware and work > _MAX_AWARE_WORK:
        logger.info(
            "congestion bound: %d candidate interchanges x %d ride edges: the budget-aware "
            "times are skipped (static bounds only; valid, weaker)",
            out_at.size,
            space.ride_to.size,
        )
        budget_aware = False
    if budget_aware:
        t_out, t_back = _from_interchanges(space, forced_pkgs, fd, lim_leg, out_at, levels)
    else:
        t_out = np.full((n_i, n_f), -math.inf)
        t_back = np.full((_BUDGET_STEPS + 1, n_i), -math.inf)
    to_pkg = np.maximum(rem_out, t_out[c_inter].T - c_wait[None, :])
    rem_out = to_pkg + back[forced_pkgs][:, None]
    exact = np.where(
        bucket >= 1, t_back[np.maximum(bucket, 0), c_inter[None, :]] - c_wait[None, :], math.inf
    )
    rem_back = np.maximum(rem_back, exact)
    lo_out = np.broadcast_to(fd[c_inter][None, :], rem_out.shape)
    lo_back = arrive[forced_pkgs][:, None] + fly_back
    return _Windows(
        pkgs=forced_pkgs,
        inter=c_inter,
        wait=c_wait,
        lo_out=np.ascontiguousarray(lo_out),
        rem_out=rem_out,
        to_pkg=to_pkg,
        lo_back=lo_back,
        rem_back=rem_back,
        fly_back=fly_back,
        arrive=arrive[forced_pkgs],
        per_leg=per_leg,
    )


def _merge(win: _Windows | None) -> _Options:
    """The forced demands of ``win`` and their options, demands with the same options
    merged."""
    empty = _Options(
        *(np.zeros(0, dtype=np.int64),) * 2,
        *(np.zeros(0),) * 3,
        np.zeros(0, dtype=np.int64),
        0,
        0,
        {},
    )
    if win is None:
        return empty
    forced_pkgs, c_inter, c_wait, per_leg = win.pkgs, win.inter, win.wait, win.per_leg
    lo_out, rem_out, lo_back, rem_back = win.lo_out, win.rem_out, win.lo_back, win.rem_back
    n_f = forced_pkgs.size
    sides = [(lo_out, rem_out), (lo_back, rem_back)]
    d_list: list[int] = []
    o_dem: list[np.ndarray] = []
    o_cls: list[np.ndarray] = []
    o_lo: list[np.ndarray] = []
    o_rem: list[np.ndarray] = []
    n_dem = 0
    groups = [sides] if not per_leg else [[sides[0]], [sides[1]]]
    for p in range(n_f):
        for group in groups:
            cls_all, lo_all, rem_all = [], [], []
            for lo_s, rem_s in group:
                sel = np.flatnonzero(np.isfinite(rem_s[p]))
                cls_all.append(sel)
                lo_all.append(lo_s[p, sel])
                rem_all.append(rem_s[p, sel])
            cls_cat = np.concatenate(cls_all)
            if cls_cat.size == 0:
                # a leg with a finite estimate always has an option (a defect if not):
                # dropping the demand keeps the bound valid
                logger.warning("congestion bound: package %d has no boarding option", p)
                continue
            o_dem.append(np.full(cls_cat.size, n_dem, dtype=np.int64))
            o_cls.append(cls_cat)
            o_lo.append(np.concatenate(lo_all))
            o_rem.append(np.concatenate(rem_all))
            d_list.append(int(forced_pkgs[p]))
            n_dem += 1
    if n_dem == 0:
        return empty
    dem = np.concatenate(o_dem)
    cls = np.concatenate(o_cls)
    lo = np.concatenate(o_lo)
    rem = np.concatenate(o_rem)
    # merge demands with identical options (same interchange, wait class, times)
    starts = np.searchsorted(dem, np.arange(n_dem + 1))
    index: dict[bytes, int] = {}
    new_id = np.empty(n_dem, dtype=np.int64)
    first_of: list[int] = []
    for d in range(n_dem):
        a, z = int(starts[d]), int(starts[d + 1])
        key = cls[a:z].tobytes() + lo[a:z].tobytes() + rem[a:z].tobytes()
        j = index.setdefault(key, len(index))
        if j == len(first_of):
            first_of.append(d)
        new_id[d] = j
    mult = np.bincount(new_id, minlength=len(first_of)).astype(np.int64)
    take = np.isin(dem, np.asarray(first_of))
    merged_dem = new_id[dem[take]]
    per_inter: dict[int, int] = {}
    inter_all = c_inter[cls]
    for i in np.unique(inter_all).tolist():
        per_inter[int(i)] = int(np.unique(dem[inter_all == i]).size)
    return _Options(
        demand=merged_dem,
        inter=c_inter[cls[take]],
        wait=c_wait[cls[take]],
        lo=lo[take],
        rem=rem[take],
        mult=mult,
        n_legs=n_dem,
        n_packages=int(np.unique(np.asarray(d_list)).size),
        demand_per_inter=per_inter,
    )


#: Most (candidate interchanges + depots) x ride edges for which the budget-aware times
#: are computed (one label search per candidate interchange; 10,000 packages on
#: ``coquimbo-full``: 164 x 2,130; dense transit, 1,226 x 21,007, would take an hour).
_MAX_AWARE_WORK = 2_000_000
#: Flight budgets of the budget-aware ways from the interchanges, on a grid of this many
#: steps of the leg budget (each rounded up: a larger budget, a lower bound).
_BUDGET_STEPS = 16


def _from_interchanges(
    space: SearchSpace,
    pkgs: np.ndarray,
    fd: np.ndarray,
    lim_leg: float,
    out_at: np.ndarray,
    levels: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Budget-aware shortest times from the interchanges (Layer 1's exact estimate).

    ``t_out[i, p]``: from a UAV at interchange ``i`` (of ``out_at``) that has flown
    ``fd[i]`` (the least flight from a depot) to package ``pkgs[p]``, within the rest of
    the leg budget ``lim_leg``; ``t_back[b, i]``: from ``i`` to the nearest depot with
    ``b / _BUDGET_STEPS`` of the leg budget left (``b`` in ``levels``; budgets rounded up
    to that grid: more flight, never a longer way). Lower bounds on the time from ``i``
    of every way that first boards at ``i``, once the caller subtracts the wait of the
    boarding (the estimate charges each ride at most its route's wait plus its vehicle
    time); ``inf`` (nothing proven: the caller's static bound stays) where not computed.
    """
    from uavhitch.planning.estimate import passage_times, passage_times_for

    n_i = space.n_interchanges

    def sub(depots: np.ndarray, packages: np.ndarray) -> SearchSpace:
        return dataclasses.replace(space, depot_xy=depots, package_xy=packages, n_uavs=1)

    t_out = np.full((n_i, pkgs.size), -math.inf)
    t_back = np.full((_BUDGET_STEPS + 1, n_i), -math.inf)
    packages = space.package_xy[pkgs]
    for i in out_at.tolist():
        if lim_leg - fd[i] > 0:
            one = sub(space.interchange_xy[i : i + 1], packages)
            t_out[i] = passage_times(one, leg_budget=float(lim_leg - fd[i])).dg[0]
    if levels.size:
        budgets = [lim_leg * int(b) / _BUDGET_STEPS for b in levels.tolist()]
        every = sub(space.depot_xy, space.interchange_xy)
        for b, times in zip(levels.tolist(), passage_times_for(every, budgets), strict=True):
            t_back[b] = times.gd.min(axis=1)
    return t_out, t_back


#: Most nonzeros of the integral model's interval rows, and most options (else the
#: integral stage is skipped: the LP's bound stands).
_MAX_MILP_NONZEROS = 2_000_000
_MAX_MILP_OPTIONS = 50_000


def _integral_search(
    opts: _Options, capacity: int, lo_t: float, hi_t: float, tol: float, seconds: float
) -> tuple[float, int]:
    """Binary search with the integral model from ``lo_t`` (proven) upwards.

    Returns the largest makespan proven infeasible (``lo_t`` at least) and the number of
    MILPs solved. The upper end starts at the LP's feasible makespan and doubles its
    distance from ``lo_t`` until the MILP is feasible (or proves nothing).
    """
    solves = 0
    step = max(hi_t - lo_t, tol)
    top = lo_t + step
    while True:
        solves += 1
        verdict = _integral_infeasible(opts, capacity, top, seconds)
        if verdict is not True:
            break
        lo_t, step = top, 2.0 * step
        top = lo_t + step
    lo_t, more = _bisect(lambda t: _integral_infeasible(opts, capacity, t, seconds), lo_t, top, tol)
    return lo_t, solves + more


def _bisect(
    infeasible: Callable[[float], bool | None], lo_t: float, hi_t: float, tol: float
) -> tuple[float, int]:
    """Bisection between ``lo_t`` (proven infeasible) and ``hi_t`` (not proven) down to
    ``tol``: the largest makespan ``infeasible`` proves (``True``; ``False`` or ``None``
    prove nothing), and the number of calls."""
    solves = 0
    while hi_t - lo_t > tol:
        mid = 0.5 * (lo_t + hi_t)
        solves += 1
        if infeasible(mid) is True:
            lo_t = mid
        else:
            hi_t = mid
    return lo_t, solves


def _integral_infeasible(opts: _Options, capacity: int, t: float, seconds: float) -> bool | None:
    """Whether the integral model at makespan ``t`` is infeasible (``None``: unknown)."""
    from scipy.optimize import Bounds, LinearConstraint, milp

    hi = t - opts.rem
    use = np.flatnonzero(hi - opts.lo >= opts.wait)
    dem = opts.demand[use]
    if np.unique(dem).size < opts.mult.size:
        return True
    inter, w, lo, hi = opts.inter[use], opts.wait[use], opts.lo[use], hi[use]
    mult = opts.mult[dem].astype(float)
    cap = float(capacity)
    if use.size > _MAX_MILP_OPTIONS:
        logger.info("congestion bound: %d options: the integral model is skipped", use.size)
        return None
    rows: list[np.ndarray] = []
    coef: list[np.ndarray] = []
    rhs: list[float] = []
    nnz = 0
    for i in np.unique(inter).tolist():
        at = np.flatnonzero(inter == i)
        at = at[np.argsort(hi[at], kind="stable")]  # by window end
        for s_ in np.unique(lo[at]).tolist():
            after = at[lo[at] >= s_]  # still by window end
            h = hi[after]
            last = np.flatnonzero(np.r_[h[1:] != h[:-1], True])  # last option of each end
            ends = h[last]
            room = cap * (ends - s_)
            load = np.cumsum(w[after] * mult[after])[last]
            emit = np.flatnonzero((ends > s_) & (load > room * (1.0 + 1e-9)))
            if capacity >= 2:
                least = np.minimum.accumulate(w[after])[last]
                count = cap * np.floor((ends - s_) / least * (1 + 1e-9) + 1e-9)
                over = np.flatnonzero((ends > s_) & (np.cumsum(mult[after])[last] > count))
            else:
                over = np.zeros(0, dtype=np.int64)
            for q in emit.tolist():  # sum w y <= C (e - s), widened against tolerances
                inside = after[: last[q] + 1]
                rows.append(inside)
                coef.append(w[inside])
                rhs.append(float(room[q]) * (1.0 + 1e-7) + 1e-6)
                nnz += inside.size
            for q in over.tolist():  # sum y <= C floor((e - s) / w_min)
                inside = after[: last[q] + 1]
                rows.append(inside)
                coef.append(np.ones(inside.size))
                rhs.append(float(count[q]) + 1e-6)
                nnz += inside.size
            if nnz > _MAX_MILP_NONZEROS:
                logger.info("congestion bound: the integral model is too large; skipped")
                return None
    n = use.size
    cons = [
        LinearConstraint(
            sp.csr_matrix((np.ones(n), (dem, np.arange(n))), shape=(opts.mult.size, n)),
            opts.mult.astype(float),
            opts.mult.astype(float),
        )
    ]
    if rows:
        r = np.concatenate([np.full(x.size, k, dtype=np.int64) for k, x in enumerate(rows)])
        a = sp.csr_matrix((np.concatenate(coef), (r, np.concatenate(rows))), shape=(len(rows), n))
        cons.append(LinearConstraint(a, -np.inf, np.asarray(rhs)))
    res = milp(
        np.zeros(n),
        constraints=cons,
        integrality=np.ones(n),
        bounds=Bounds(np.zeros(n), mult),
        options={"time_limit": seconds},
    )
    logger.debug(
        "congestion MILP at T = %.3f s: %d options, %d rows: %s", t, n, len(rows), res.message
    )
    if res.status == 2:  # infeasible
        return True
    if res.status == 0:
        return False
    return None


def _least_makespan(opts: _Options) -> float:
    """The least ``T`` at which every demand has a usable window (below it, none)."""
    need = opts.lo + opts.wait + opts.rem
    best = np.full(opts.mult.size, math.inf)
    np.minimum.at(best, opts.demand, need)
    return float(best.max())


@dataclass(frozen=True)
class _Result:
    feasible: bool
    proven: bool  # infeasibility proven (flow: exact integers; LP: a checked certificate)
    load: dict[int, float]
    binding: tuple[int, ...]


@dataclass(frozen=True)
class _Model:
    """The LP's variables at one makespan: (option, elementary interval) pairs."""

    owner: np.ndarray  # (V,) option (index into the usable options)
    j: np.ndarray  # (V,) elementary interval
    dem: np.ndarray  # (U,) merged demand of each usable option
    inter: np.ndarray  # (U,) interchange of each usable option
    wait: np.ndarray  # (U,) occupancy of each usable option
    length: np.ndarray  # (J,) interval lengths (0 at each interchange's last breakpoint)
    inter_of: np.ndarray  # (J,) interchange of each interval
    w_of: np.ndarray  # (J,) occupancy at the interval's interchange (least wait there)


class _LP:
    """The capacity LP of the module docstring at a given makespan ``T``.

    ``solver="flow"``: the LP is a bipartite transportation problem once every option
    at an interchange occupies it equally long; with each interchange's least wait as
    the occupancy of all its options (equal to the LP when no interchange has routes
    of different waits, a relaxation otherwise) it is a maximum flow, source → demand
    (capacity: its legs) → (interchange, interval) (``legs · len / w``) → sink
    (``C̄ · len / w``), solved by OR-Tools' ``SimpleMaxFlow`` on integers (capacities
    scaled by ``2**20`` and rounded *up*: a relaxation, so a flow short of the demand is
    an exact proof). ``solver="lp"``: the LP itself with each option's own wait, by
    HiGHS (:func:`scipy.optimize.linprog`), infeasibility accepted with a checked dual
    certificate.
    """

    def __init__(self, opts: _Options, capacity: int, solver: str) -> None:
        self.o = opts
        self.cap = float(capacity)
        self.solver = solver
        self.solves = 0
        if solver == "flow" and opts.wait.size:
            least = np.full(int(opts.inter.max()) + 1, math.inf)
            np.minimum.at(least, opts.inter, opts.wait)
            self.wait = least[opts.inter]
        else:
            self.wait = opts.wait

    def model(self, t: float) -> _Model | None:
        """The variables at ``t``; ``None`` when a demand has no usable window."""
        o = self.o
        hi = t - o.rem
        use = np.flatnonzero(hi - o.lo >= self.wait)
        if np.unique(o.demand[use]).size < o.mult.size:
            return None
        inter, lo, hi = o.inter[use], o.lo[use], hi[use]
        grid = 0.0
        while True:
            if grid > 0:  # windows widened to a grid: a relaxation, fewer intervals
                lo_g, hi_g = np.floor(lo / grid) * grid, np.ceil(hi / grid) * grid
            else:
                lo_g, hi_g = lo, hi
            bi, bt, j0, j1 = _breakpoints(inter, lo_g, hi_g)
            total = int((j1 - j0).sum())
            span_t = float(hi.max() - lo.min())
            if total <= _MAX_VARIABLES or grid > span_t:  # (then at most 2 per window)
                break
            grid = span_t / 4096.0 if grid == 0 else 2.0 * grid
            logger.debug(
                "congestion LP at T = %.3f s: %d variables: widening the windows to %.1f s",
                t,
                total,
                grid,
            )
        if grid > 0:
            logger.info("congestion LP at T = %.3f s: windows widened to a %.1f s grid", t, grid)
        length = np.zeros(bi.size)  # interval j = [bt[j], bt[j + 1]) (same interchange)
        same = bi[1:] == bi[:-1]
        length[:-1] = np.where(same, bt[1:] - bt[:-1], 0.0)
        span = j1 - j0
        owner = np.repeat(np.arange(use.size), span)
        offs = np.arange(int(span.sum())) - np.repeat(np.cumsum(span) - span, span)
        wait = self.wait[use]
        least = np.full(int(bi.max()) + 1, math.inf)
        np.minimum.at(least, inter, wait)
        return _Model(owner, j0[owner] + offs, o.demand[use], inter, wait, length, bi, least[bi])

    def solve(self, t: float) -> _Result:
        self.solves += 1
        mdl = self.model(t)
        if mdl is None:
            return _Result(False, True, {}, ())
        return self._flow(t, mdl) if self.solver == "flow" else self._highs(t, mdl)

    def _flow(self, t: float, mdl: _Model) -> _Result:
        from ortools.graph.python import max_flow

        o = self.o
        n_dem, n_int = o.mult.size, mdl.length.size
        total = int(o.mult.sum()) * _SCALE
        big = total + 1  # more than any flow: a larger capacity changes nothing
        # one arc per (demand, interval): options of a demand at one interchange share
        # intervals (their union is what the demand may use there)
        pair = mdl.dem[mdl.owner] * n_int + mdl.j
        key = mdl.dem * (int(mdl.inter.max()) + 1) + mdl.inter
        if np.unique(key).size < key.size:  # a demand with two options at one interchange
            pair = np.unique(pair)
        p_dem, p_j = np.divmod(pair, n_int)
        w = mdl.w_of

        def up(x: np.ndarray) -> np.ndarray:
            return np.minimum(np.ceil(x * _SCALE), big).astype(np.int64)

        # nodes: source, sink, demands, intervals
        src, snk = 0, 1
        dem_node = 2 + np.arange(n_dem)
        int_node = 2 + n_dem + np.arange(n_int)
        ints = np.flatnonzero(mdl.length > 0)
        tails = np.concatenate([np.full(n_dem, src), dem_node[p_dem], int_node[ints]])
        heads = np.concatenate([dem_node, int_node[p_j], np.full(ints.size, snk)])
        caps = np.concatenate(
            [
                o.mult.astype(np.int64) * _SCALE,
                up(o.mult[p_dem] * mdl.length[p_j] / w[p_j]),
                up(self.cap * mdl.length[ints] / w[ints]),
            ]
        )
        smf = max_flow.SimpleMaxFlow()
        smf.add_arcs_with_capacity(tails, heads, caps)
        status = smf.solve(src, snk)
        if status != smf.OPTIMAL:  # never expected (capacities fit in 64 bits)
            logger.warning("congestion max flow at T = %.3f s: status %s", t, status)
            return _Result(True, False, {}, ())
        flows = np.asarray(smf.flows(np.arange(n_dem, n_dem + pair.size)), dtype=float)
        per_i = np.bincount(mdl.inter_of[p_j], weights=flows / _SCALE)
        load = {int(i): float(per_i[i]) for i in np.flatnonzero(per_i > 1e-9)}
        value = int(smf.optimal_flow())
        logger.debug(
            "congestion max flow at T = %.3f s: %d arcs, %d of %d", t, caps.size, value, total
        )
        if value >= total:
            return _Result(True, False, load, ())
        # the interchanges of the min cut's arcs (beyond the demands) are the binding ones
        side = np.zeros(2 + n_dem + n_int, dtype=bool)
        side[np.asarray(smf.get_source_side_min_cut(), dtype=np.int64)] = True
        cut = side[tails] & ~side[heads] & (tails >= 2 + n_dem)
        node_inter = np.concatenate([np.full(2 + n_dem, -1), mdl.inter_of])
        where = node_inter[tails[cut]]
        contrib = np.bincount(where, weights=caps[cut].astype(float))
        binding = tuple(int(i) for i in np.argsort(-contrib, kind="stable") if contrib[i] > 0)
        return _Result(False, True, load, binding)

    def _highs(self, t: float, mdl: _Model) -> _Result:
        o = self.o
        n_dem, n_int = o.mult.size, mdl.length.size
        total = float(o.mult.sum())
        owner, j = mdl.owner, mdl.j
        dem = mdl.dem[owner]
        n_var = j.size
        wv = mdl.wait[owner]
        ub = o.mult[dem] * mdl.length[j] / wv
        var = np.arange(n_var)
        rows = np.concatenate([dem, n_dem + j])
        cols = np.concatenate([var, var])
        vals = np.concatenate([np.ones(n_var), wv])
        a_ub = sp.csr_matrix((vals, (rows, cols)), shape=(n_dem + n_int, n_var))
        b_ub = np.concatenate([o.mult.astype(float), self.cap * mdl.length])
        from scipy.optimize import linprog  # imported here: plans without the bound skip it

        res = linprog(
            -np.ones(n_var),
            A_ub=a_ub,
            b_ub=b_ub,
            bounds=np.stack([np.zeros(n_var), ub], axis=1),
            method="highs",
        )
        if res.status != 0:  # never expected (x = 0 is feasible, the objective bounded)
            logger.warning("congestion LP at T = %.3f s: %s", t, res.message)
            return _Result(True, False, {}, ())
        x = np.asarray(res.x)
        per_i = np.bincount(mdl.inter[owner], weights=x)
        load = {int(i): float(per_i[i]) for i in np.flatnonzero(per_i > 1e-9)}
        if -float(res.fun) >= total * (1.0 - _FEASIBLE_RTOL):
            return _Result(True, False, load, ())
        # certificate: HiGHS's duals clipped to >= 0 and completed on the bounds, a
        # dual-feasible point: sum x <= b.y + ub.s with s = max(0, 1 - A^T y)
        y = np.maximum(-np.asarray(res.ineqlin.marginals), 0.0)
        s = np.maximum(1.0 - a_ub.T @ y, 0.0)
        dual = float(np.dot(b_ub, y) + np.dot(ub, s))
        proven = dual < total * (1.0 - _FEASIBLE_RTOL)
        logger.debug(
            "congestion LP at T = %.3f s: %d variables, max %.6f of %.0f (dual %.6f)",
            t,
            n_var,
            -res.fun,
            total,
            dual,
        )
        per_row = b_ub * y
        contrib = np.bincount(mdl.inter_of, weights=per_row[n_dem:])
        binding = tuple(
            int(i) for i in np.argsort(-contrib, kind="stable") if contrib[i] > 1e-9 * total
        )
        return _Result(False, proven, load, binding)


def _breakpoints(
    inter: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Breakpoints ``(bi, bt)`` per interchange (the window ends there, sorted by
    interchange then time) and each window's first and end breakpoint ``j0``, ``j1``."""
    pts_i = np.concatenate([inter, inter])
    pts_t = np.concatenate([lo, hi])
    order = np.lexsort((pts_t, pts_i))
    pi, pt = pts_i[order], pts_t[order]
    first = np.ones(pi.size, dtype=bool)
    first[1:] = (pi[1:] != pi[:-1]) | (pt[1:] != pt[:-1])
    bi, bt = pi[first], pt[first]
    return bi, bt, _locate(bi, bt, inter, lo), _locate(bi, bt, inter, hi)


def _locate(bi: np.ndarray, bt: np.ndarray, inter: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Index of each ``(inter, t)`` among the breakpoints ``(bi, bt)`` (sorted, present)."""
    start = np.searchsorted(bi, inter, side="left")
    end = np.searchsorted(bi, inter, side="right")
    out = np.empty(inter.size, dtype=np.int64)
    for i in np.unique(inter).tolist():
        sel = np.flatnonzero(inter == i)
        a, z = int(start[sel[0]]), int(end[sel[0]])
        out[sel] = a + np.searchsorted(bt[a:z], t[sel])
    return out


#: Most variables (option, grid start) of the linked LP, and most nonzeros of its
#: capacity rows (about variables x occupancy steps); beyond, that makespan is left
#: unproven (10,000 packages on ``coquimbo-full`` near 1,800 s: 126,000 and 2.5 M).
_MAX_LINKED_VARIABLES = 400_000
_MAX_LINKED_NONZEROS = 8_000_000


def _linked_model(
    win: _Windows, capacity: int, t: float, grid: float
) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray, np.ndarray, int] | None:
    """The linked time-indexed LP at makespan ``t`` (:func:`congestion_bound`'s
    ``linked``) as ``max c.x`` s.t. ``A x <= b``, ``0 <= x <= ub``: returns ``(A, b, c,
    ub, legs)``; ``None`` when a leg has no usable window (infeasible at once) or the
    model is too large (``legs = -1``: nothing proven)."""
    n_p = win.pkgs.size
    var_opt: list[np.ndarray] = []
    var_g: list[np.ndarray] = []
    o_leg: list[int] = []
    o_inter: list[int] = []
    o_wait: list[float] = []
    o_gain: list[float] = []  # out: w + time on to the package; back: -flight to i
    total = nnz = 0
    for p in range(n_p):
        for side in (0, 1):
            lo_s = win.lo_out if side == 0 else win.lo_back
            rem_s = win.rem_out if side == 0 else win.rem_back
            cls = np.flatnonzero(np.isfinite(rem_s[p]))
            w = win.wait[cls]
            g0 = np.floor(lo_s[p, cls] / grid).astype(np.int64)
            # the window's end, by the same floor (a little wider: a relaxation)
            g1 = np.floor((t - w - rem_s[p, cls]) / grid * (1 + 1e-12) + 1e-9).astype(np.int64)
            ok = np.flatnonzero(g1 >= g0)
            if ok.size == 0:
                return None
            leg = 2 * p + side
            gain = w + win.to_pkg[p, cls] if side == 0 else -win.fly_back[p, cls]
            for q in ok.tolist():
                var_opt.append(np.full(int(g1[q] - g0[q] + 1), len(o_leg), dtype=np.int64))
                var_g.append(np.arange(int(g0[q]), int(g1[q]) + 1, dtype=np.int64))
                o_leg.append(leg)
                o_inter.append(int(win.inter[cls[q]]))
                o_wait.append(float(w[q]))
                o_gain.append(float(gain[q]))
                total += int(g1[q] - g0[q] + 1)
                nnz += int(g1[q] - g0[q] + 1) * (1 + max(0, int(w[q] / grid)))
            if total > _MAX_LINKED_VARIABLES or nnz > _MAX_LINKED_NONZEROS:
                return sp.csr_matrix((0, 0)), np.zeros(0), np.zeros(0), np.zeros(0), -1
    opt = np.concatenate(var_opt)
    g = np.concatenate(var_g)
    leg_of = np.asarray(o_leg, dtype=np.int64)[opt]
    inter = np.asarray(o_inter, dtype=np.int64)[opt]
    # whole grid steps of each occupancy, less the verifier's tolerance on waits
    occ = np.asarray(o_wait)
    span = np.floor((occ - _BUDGET_TOL * np.maximum(1.0, occ)) / grid).astype(np.int64)[opt]
    gain = np.asarray(o_gain)[opt]
    n_x = opt.size
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    rhs: list[np.ndarray] = []
    n_rows = 0
    # one first boarding per leg: sum x <= 1 (the objective asks for all of them)
    rows.append(leg_of)
    cols.append(np.arange(n_x))
    vals.append(np.ones(n_x))
    rhs.append(np.ones(2 * n_p))
    n_rows = 2 * n_p
    # capacity: the boardings that started in (g - span, g] all hold the interchange
    # just before (g + 1) grid: at most C of them
    by = np.lexsort((g, inter))
    for i in np.unique(inter).tolist():
        sel = by[inter[by] == i]
        gs, sp_ = g[sel], span[sel]
        for point in np.unique(gs).tolist():
            live = sel[(gs <= point) & (gs + sp_ > point)]
            if live.size <= capacity:
                continue
            rows.append(np.full(live.size, n_rows, dtype=np.int64))
            cols.append(live)
            vals.append(np.ones(live.size))
            rhs.append(np.array([float(capacity)]))
            n_rows += 1
    # links per package, arrival a_p (column n_x + p):
    #   out: sum (g grid + w + on) x - a_p <= 0;  back: a_p - sum (g grid - fly) x <= grid
    start = g * grid
    side = leg_of % 2
    pkg = leg_of // 2
    out = np.flatnonzero(side == 0)
    back = np.flatnonzero(side == 1)
    arr = n_x + np.arange(n_p)
    rows += [n_rows + pkg[out], n_rows + np.arange(n_p)]
    cols += [out, arr]
    vals += [start[out] + gain[out], -np.ones(n_p)]
    rhs.append(np.zeros(n_p))
    n_rows += n_p
    rows += [n_rows + pkg[back], n_rows + np.arange(n_p)]
    cols += [back, arr]
    vals += [-(start[back] + gain[back]), np.ones(n_p)]
    rhs.append(np.full(n_p, grid))
    n_rows += n_p
    a = sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(n_rows, n_x + n_p),
    )
    c = np.concatenate([np.ones(n_x), np.zeros(n_p)])
    ub = np.concatenate([np.ones(n_x), np.full(n_p, float(t))])
    return a, np.concatenate(rhs), c, ub, 2 * n_p


def _linked_infeasible(win: _Windows, capacity: int, t: float, grid: float) -> bool | None:
    """Whether the linked LP proves that no plan ends by ``t`` (``None``: too large)."""
    from scipy.optimize import linprog

    built = _linked_model(win, capacity, t, grid)
    if built is None:
        return True
    a, b, c, ub, legs = built
    if legs < 0:
        logger.info("congestion bound: the linked LP is too large at %.1f s; skipped", t)
        return None
    res = linprog(-c, A_ub=a, b_ub=b, bounds=np.stack([np.zeros(ub.size), ub], axis=1))
    if res.status != 0:  # never expected (x = 0 is feasible, the objective bounded)
        logger.warning("congestion linked LP at T = %.3f s: %s", t, res.message)
        return False
    if -float(res.fun) >= legs * (1.0 - _FEASIBLE_RTOL):
        return False
    # a certificate: any y >= 0 gives c.x <= b.y + ub.max(c - A^T y, 0) (weak duality,
    # recomputed here): HiGHS's duals clipped to >= 0
    y = np.maximum(-np.asarray(res.ineqlin.marginals), 0.0)
    dual = float(np.dot(b, y) + np.dot(ub, np.maximum(c - a.T @ y, 0.0)))
    logger.debug(
        "congestion linked LP at T = %.3f s: %d variables, max %.6f of %d (dual %.6f)",
        t,
        c.size,
        -res.fun,
        legs,
        dual,
    )
    return dual < legs * (1.0 - _FEASIBLE_RTOL)


def _linked_search(
    win: _Windows,
    capacity: int,
    lo_t: float,
    hi_t: float,
    tol: float,
    grid: float,
    infeasible: Callable[[_Windows, int, float, float], bool | None] | None = None,
) -> tuple[float, int]:
    """Binary search with the linked LP (or ``infeasible``: the pairs model) between
    ``lo_t`` (proven) and ``hi_t``: the largest makespan it proves infeasible (``lo_t``
    at least) and the LPs solved."""
    test = infeasible or _linked_infeasible
    solves = 1
    while test(win, capacity, hi_t, grid) is True:  # (then no such plan)
        lo_t, hi_t = hi_t, 2.0 * hi_t
        solves += 1
    lo_t, more = _bisect(lambda t: test(win, capacity, t, grid), lo_t, hi_t, tol)
    return lo_t, solves + more


#: Column-generation rounds of one pairs model before it gives up (proves nothing).
_PAIRS_ROUNDS = 2000
#: The cheapest pairs of each package that may join the master in one round.
_PAIRS_PER_ROUND = 5


class _Pairs:
    """The linked model at one makespan regrouped per package for the pairs master:
    its capacity rows, and per package its out columns (sorted by the earliest arrival
    they allow) and back columns (with the latest arrival they allow)."""

    def __init__(
        self, a: sp.csr_matrix, b: np.ndarray, n_x: int, legs: int, t: float, grid: float
    ) -> None:
        self.n_p = n_p = legs // 2
        a = a.tocsc()
        n_cap = a.shape[0] - 4 * n_p  # rows: legs, capacity, out links, back links
        self.cap = a[2 * n_p : 2 * n_p + n_cap, :n_x].tocsc()
        self.cap_t = self.cap.T.tocsr()
        self.b = b[2 * n_p : 2 * n_p + n_cap]
        leg_of = np.asarray(a[: 2 * n_p, :n_x].argmax(axis=0)).ravel()
        pkg = leg_of // 2
        out = np.flatnonzero(leg_of % 2 == 0)
        back = np.flatnonzero(leg_of % 2 == 1)
        when = np.zeros(n_x)
        when[out] = np.asarray(a[2 * n_p + n_cap + pkg[out], out]).ravel()
        when[back] = grid - np.asarray(a[3 * n_p + n_cap + pkg[back], back]).ravel()
        self.when = when
        self.outs: list[np.ndarray] = []
        self.backs: list[np.ndarray] = []
        for p in range(n_p):
            o = out[(pkg[out] == p) & (when[out] <= t)]  # an arrival a <= T
            self.outs.append(o[np.argsort(when[o], kind="stable")])
            self.backs.append(back[(pkg[back] == p) & (when[back] >= 0.0)])  # a >= 0

    def price(self, cost: np.ndarray, p: int, k: int) -> list[tuple[float, int, int]]:
        """Package ``p``'s ``k`` cheapest compatible pairs under the column costs
        ``cost``: ``(cost, out column, back column)``, cheapest first."""
        outs, backs = self.outs[p], self.backs[p]
        if outs.size == 0 or backs.size == 0:
            return []
        co = cost[outs]
        low = np.minimum.accumulate(co)
        first_low = np.r_[True, co[1:] < low[:-1]]
        arg = np.maximum.accumulate(np.where(first_low, np.arange(co.size), 0))
        pos = np.searchsorted(self.when[outs], self.when[backs], side="right") - 1
        total = np.where(pos >= 0, cost[backs] + low[np.maximum(pos, 0)], np.inf)
        pick = np.argsort(total, kind="stable")[:k]
        return [
            (float(total[n]), int(outs[arg[pos[n]]]), int(backs[n]))
            for n in pick.tolist()
            if np.isfinite(total[n])
        ]


def _pairs_infeasible(win: _Windows, capacity: int, t: float, grid: float) -> bool | None:
    """Whether the pairs model (module docstring, "Pairs") proves that no plan ends by
    ``t`` (``None``: too large, or no answer within :data:`_PAIRS_ROUNDS` rounds)."""
    from ortools.linear_solver import pywraplp

    built = _linked_model(win, capacity, t, grid)
    if built is None:
        return True
    a, b, c, _, legs = built
    if legs < 0:
        logger.info("congestion bound: the pairs model is too large at %.1f s; skipped", t)
        return None
    pr = _Pairs(a, b, int(c.sum()), legs, t, grid)
    n_p, n_cap = pr.n_p, pr.b.size
    lp = pywraplp.Solver.CreateSolver("GLOP")
    inf = lp.infinity()
    objective = lp.Objective()
    objective.SetMaximization()
    served = [lp.Constraint(-inf, 1.0) for _ in range(n_p)]
    rows: dict[int, pywraplp.Constraint] = {}  # capacity rows, made when first touched
    seen: set[tuple[int, int, int]] = set()

    def add(p: int, o: int, k: int) -> None:
        seen.add((p, o, k))
        v = lp.NumVar(0.0, inf, "")
        objective.SetCoefficient(v, 1.0)
        served[p].SetCoefficient(v, 1.0)
        col = pr.cap[:, o] + pr.cap[:, k]
        for r, val in zip(col.indices.tolist(), col.data.tolist(), strict=True):
            if r not in rows:
                rows[r] = lp.Constraint(-inf, float(pr.b[r]))
            rows[r].SetCoefficient(v, val)

    for p in range(n_p):
        for _, o, k in pr.price(np.zeros(pr.cap.shape[1]), p, 3):
            add(p, o, k)
    for rnd in range(_PAIRS_ROUNDS):
        if lp.Solve() != pywraplp.Solver.OPTIMAL:  # never expected (0 is feasible)
            logger.warning("congestion pairs LP at T = %.3f s: no optimum", t)
            return None
        if objective.Value() >= n_p * (1.0 - _FEASIBLE_RTOL):
            return False  # these columns already serve every package
        y = np.zeros(n_cap)
        for r, row in rows.items():
            y[r] = max(0.0, row.dual_value())  # rows never touched: y = 0
        u = [max(0.0, row.dual_value()) for row in served]
        cost = pr.cap_t @ y
        # the certificate, for any y >= 0: served <= b.y + sum_p max(0, 1 - v_p(y))
        bound = float(np.dot(pr.b, y))
        added = 0
        for p in range(n_p):
            found = pr.price(cost, p, _PAIRS_PER_ROUND)
            bound += max(0.0, 1.0 - found[0][0]) if found else 0.0
            for val, o, k in found:
                if 1.0 - u[p] - val > 1e-9 and (p, o, k) not in seen:
                    add(p, o, k)
                    added += 1
        if bound < n_p * (1.0 - _FEASIBLE_RTOL):
            logger.debug(
                "congestion pairs at T = %.3f s: proven (%.6f of %d, round %d, %d columns)",
                t,
                bound,
                n_p,
                rnd,
                len(seen),
            )
            return True
        if added == 0:  # optimal over every column, the certificate not below: no proof
            return False
    logger.info("congestion bound: the pairs model did not converge at %.1f s", t)
    return None
