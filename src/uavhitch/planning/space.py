"""The multimodal search graph G_S of Section V (Definition 5.1) as numpy arrays.

Points (depots first, then packages) and interchanges live in one plane (metres).

* Flight edges join every pair of points / interchanges: straight-line distance over
  the UAV speed, consuming that much flight time (Definition cases (i) and (iii)).
  Flights between interchanges and from points to interchanges are dense arrays
  (``(I, I)`` and ``(K+M, I)``); flights between two points are computed on demand
  (:meth:`SearchSpace.fly_points`), never as a ``(K+M, K+M)`` matrix, so that the
  space of a city-day (100,000 packages) stays a few hundred megabytes.
* Ride edges join a stop ``a`` of a route to every later stop ``b`` of the same route
  (case (ii)): passage time ``W_a + times[b] - times[a]``, flight 0. For the search
  only the fastest route between two interchanges matters (the wait depends on the
  boarding interchange only), so the space keeps, per ordered interchange pair, the
  smallest vehicle time and the first route (in route order) achieving it.

A :class:`SearchSpace` is built from plain arrays (``SearchSpace(...)``) or from a
:class:`uavhitch.scenario.Scenario` (:meth:`SearchSpace.from_scenario`, the only place
that touches the scenario's attributes). Static lower bounds used by the searches
(time and flight from any interchange to any point, ignoring occupancy and budgets)
are computed per target point, on first use, and cached: a Dijkstra over the
interchanges joined by rides faster than the straight flight (time) and over the
strongly connected components of the ride graph (flight, rides free), never the
former two all-pairs Dijkstras over the complete ``I × I`` flight graph (8-12 s at
1,226 interchanges; :attr:`SearchSpace.lb_time_ii` still gives them, on demand).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, dijkstra

from uavhitch.errors import InvalidInputError
from uavhitch.types import BUDGET_MODES, BudgetMode

if TYPE_CHECKING:  # the scenario layer lies below planning; only its type is needed
    from uavhitch.scenario import Scenario

__all__ = ["SearchSpace", "SpaceRoute"]


@dataclass(frozen=True, eq=False)
class SpaceRoute:
    """An interchange route: stop indices in driving order and vehicle times (s).

    A scheduled route (GTFS timetable) also carries ``wait``, the expected wait at
    each stop (used instead of the interchange's W_i when boarding it), and the
    timetable it came from (``departures`` from the first stop and ``window_s``),
    which the plan file carries so that the verifier can recompute ``wait``.
    """

    id: str
    stops: tuple[int, ...]
    times: np.ndarray
    wait: np.ndarray | None = None
    departures: np.ndarray | None = None
    window_s: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "stops", tuple(int(s) for s in self.stops))
        times = np.asarray(self.times, dtype=float).reshape(-1)
        object.__setattr__(self, "times", times)
        if self.wait is not None:
            wait = np.asarray(self.wait, dtype=float).reshape(-1)
            if wait.size != len(self.stops) or not np.isfinite(wait).all() or (wait < 0).any():
                raise InvalidInputError(
                    f"route {self.id}: wait needs one finite value >= 0 per stop"
                )
            object.__setattr__(self, "wait", wait)
        if self.departures is not None:
            object.__setattr__(
                self, "departures", np.asarray(self.departures, dtype=float).reshape(-1)
            )
        if not isinstance(self.id, str) or not self.id:
            raise InvalidInputError(f"route id must be a non-empty string, got {self.id!r}")
        if len(self.stops) < 2:
            raise InvalidInputError(f"route {self.id}: needs at least 2 stops")
        if len(set(self.stops)) != len(self.stops):
            raise InvalidInputError(f"route {self.id}: repeated stop")
        if times.size != len(self.stops):
            raise InvalidInputError(
                f"route {self.id}: {times.size} times for {len(self.stops)} stops"
            )
        if not np.isfinite(times).all() or times[0] != 0.0 or (np.diff(times) <= 0).any():
            raise InvalidInputError(
                f"route {self.id}: times must be finite, start at 0 and increase"
            )


#: Largest number of dense flight-time entries (about 4 GiB of float64): the
#: ``(K+M, I)`` point-to-interchange and ``(I, I)`` interchange matrices.
_MAX_DENSE = 512 * 2**20


@dataclass(frozen=True, eq=False)
class SearchSpace:
    """Everything Layer 2 needs: positions, waits, routes, UAV and interchange limits.

    Parameters
    ----------
    depot_xy, package_xy, interchange_xy
        ``(K, 2)``, ``(M, 2)``, ``(I, 2)`` projected coordinates (m).
    wait
        ``(I,)`` expected waiting time W_i (s) for a vehicle at each interchange.
    routes
        Interchange routes (stops index ``interchange_xy``).
    uav_speed
        m/s, > 0.
    flight_budget
        T̄: seconds of flight on one battery, > 0.
    budget_mode
        ``"per_leg"`` (the paper: T̄/2 each way) or ``"round_trip"`` (T̄ for d→g→d').
    capacity
        C̄ >= 1 UAVs waiting at one interchange at once.
    n_uavs
        Fleet size (used by the pipeline when no allocation is given).
    """

    depot_xy: np.ndarray
    package_xy: np.ndarray
    interchange_xy: np.ndarray
    wait: np.ndarray
    routes: tuple[SpaceRoute, ...]
    uav_speed: float
    flight_budget: float
    budget_mode: BudgetMode = "per_leg"
    capacity: int = 1
    n_uavs: int = 1
    _cache: dict[Any, Any] = field(default_factory=dict, init=False, repr=False)
    points_xy: np.ndarray = field(init=False, repr=False)
    """(K+M, 2) depots then packages"""
    fly_ii: np.ndarray = field(init=False, repr=False)
    """(I, I) flight times between interchanges"""
    fly_pi: np.ndarray = field(init=False, repr=False)
    """(K+M, I) flight times point → interchange"""
    near_fly: np.ndarray = field(init=False, repr=False)
    """(K+M,) flight time from each point to its nearest interchange (inf if none)"""
    min_ride: float = field(init=False, repr=False)
    """least ``W_a + vehicle time`` of any ride edge (inf if none)"""
    ride_from: np.ndarray = field(init=False, repr=False)
    """(E,) boarding interchange of each ride edge (sorted)"""
    ride_to: np.ndarray = field(init=False, repr=False)
    """(E,) alighting interchange"""
    ride_dt: np.ndarray = field(init=False, repr=False)
    """(E,) vehicle time (s)"""
    ride_wait: np.ndarray = field(init=False, repr=False)
    """(E,) wait before the ride: the route's timetable wait, else W of the boarding stop"""
    uniform_wait: np.ndarray = field(init=False, repr=False)
    """(I,) whether every ride edge from the interchange waits its W_i (no timetable)"""
    ride_route: np.ndarray = field(init=False, repr=False)
    """(E,) route index"""
    ride_pos: np.ndarray = field(init=False, repr=False)
    """(E, 2) stop positions on the route"""
    ride_start: np.ndarray = field(init=False, repr=False)
    """(I+1,) CSR offsets of ride edges per boarding interchange"""
    rev_to: np.ndarray = field(init=False, repr=False)
    """(E,) reversed ride edges grouped by alighting stop: the boarding stop"""
    rev_cost: np.ndarray = field(init=False, repr=False)
    """(E,) reversed ride edges: wait at the boarding stop + vehicle time"""
    rev_start: np.ndarray = field(init=False, repr=False)
    """(I+1,) CSR offsets of the reversed ride edges per alighting stop"""

    def __post_init__(self) -> None:
        problems: list[str] = []

        def xy(name: str, value: Any) -> np.ndarray:
            arr = np.asarray(value, dtype=float)
            if arr.size == 0:
                arr = arr.reshape(0, 2)
            if arr.ndim != 2 or arr.shape[1] != 2:
                problems.append(f"{name} must have shape (n, 2), got {arr.shape}")
                return np.zeros((0, 2))
            if not np.isfinite(arr).all():
                problems.append(f"{name} has NaN or infinite coordinates")
            return arr

        depots = xy("depot_xy", self.depot_xy)
        packages = xy("package_xy", self.package_xy)
        inter = xy("interchange_xy", self.interchange_xy)
        wait = np.asarray(self.wait, dtype=float).reshape(-1)
        if wait.size != inter.shape[0]:
            problems.append(f"wait has {wait.size} values for {inter.shape[0]} interchanges")
        elif not np.isfinite(wait).all() or (wait < 0).any():
            problems.append("wait must be finite and >= 0")
        if depots.shape[0] < 1:
            problems.append("at least one depot is needed")
        for name in ("uav_speed", "flight_budget"):
            v = getattr(self, name)
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, float))
                or not math.isfinite(v)
                or v <= 0
            ):
                problems.append(f"{name} must be a finite number > 0, got {v!r}")
        if self.budget_mode not in BUDGET_MODES:
            problems.append(
                f"budget_mode must be 'per_leg' or 'round_trip', got {self.budget_mode!r}"
            )
        for name in ("capacity", "n_uavs"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                problems.append(f"{name} must be an integer >= 1, got {v!r}")
        routes: list[SpaceRoute] = []
        for r in self.routes:
            try:
                route = (
                    r
                    if isinstance(r, SpaceRoute)
                    else SpaceRoute(str(r.id), tuple(r.stops), r.times)
                )
            except InvalidInputError as exc:
                problems.append(str(exc))
                continue
            bad = [s for s in route.stops if not 0 <= s < inter.shape[0]]
            if bad:
                problems.append(f"route {route.id}: stop index {bad[0]} out of range")
            routes.append(route)
        ids = [r.id for r in routes]
        if len(set(ids)) != len(ids):
            problems.append("route ids must be unique")
        n_points = depots.shape[0] + packages.shape[0]
        n_i = inter.shape[0]
        if not problems and n_points * n_i + n_i * n_i > _MAX_DENSE:
            # fly_pi and fly_ii are dense float64 matrices (point-to-point flights are not)
            gib = 8.0 * (n_points * n_i + n_i * n_i) / 2**30
            problems.append(
                f"{n_points:,} depots and packages with {n_i:,} interchanges would need "
                f"about {gib:,.0f} GiB of point-to-interchange flight times; plan at most "
                f"about {_MAX_DENSE // max(1, n_i) - n_i:,} points with this many interchanges"
            )
        if problems:
            raise InvalidInputError("invalid search space: " + "; ".join(problems))
        object.__setattr__(self, "depot_xy", depots)
        object.__setattr__(self, "package_xy", packages)
        object.__setattr__(self, "interchange_xy", inter)
        object.__setattr__(self, "wait", wait)
        object.__setattr__(self, "routes", tuple(routes))
        object.__setattr__(self, "uav_speed", float(self.uav_speed))
        object.__setattr__(self, "flight_budget", float(self.flight_budget))
        object.__setattr__(self, "capacity", int(self.capacity))
        object.__setattr__(self, "n_uavs", int(self.n_uavs))
        self._build()

    # ------------------------------------------------------------ constructors
    @classmethod
    def from_scenario(cls, scenario: Scenario) -> SearchSpace:
        """Build the space of a :class:`uavhitch.scenario.Scenario`.

        This is the only function of Layer 2 that reads the scenario's attributes.
        """
        net = scenario.network
        return cls(
            depot_xy=np.asarray(scenario.depot_xy, dtype=float),
            package_xy=np.asarray(scenario.package_xy, dtype=float),
            interchange_xy=np.asarray(net.interchange_xy, dtype=float),
            wait=np.asarray(net.wait, dtype=float),
            routes=tuple(
                SpaceRoute(
                    str(r.id),
                    tuple(r.stops),
                    np.asarray(r.times),
                    wait=getattr(r, "stop_wait", None),
                    departures=getattr(r, "departures", None),
                    window_s=getattr(r, "window_s", None),
                )
                for r in net.routes
            ),
            uav_speed=float(scenario.uav.speed),
            flight_budget=float(scenario.uav.flight_budget),
            budget_mode=scenario.uav.budget_mode,
            capacity=int(scenario.capacity),
            n_uavs=int(scenario.n_uavs),
        )

    # ------------------------------------------------------------------ sizes
    @property
    def n_depots(self) -> int:
        return int(self.depot_xy.shape[0])

    @property
    def n_packages(self) -> int:
        return int(self.package_xy.shape[0])

    @property
    def n_interchanges(self) -> int:
        return int(self.interchange_xy.shape[0])

    @property
    def n_points(self) -> int:
        """Depots and packages: point ``p < K`` is depot ``p``, else package ``p - K``."""
        return self.n_depots + self.n_packages

    def depot_point(self, d: int) -> int:
        return d

    def package_point(self, g: int) -> int:
        return self.n_depots + g

    def leg_budgets(self) -> tuple[float, float]:
        """Flight allowed (to the package, back) in per-leg mode: T̄/2 each."""
        return self.flight_budget / 2.0, self.flight_budget / 2.0

    # ------------------------------------------------------------ derived data
    def _build(self) -> None:
        v = self.uav_speed
        pts = np.vstack([self.depot_xy, self.package_xy]) if self.n_points else np.zeros((0, 2))
        inter = self.interchange_xy
        n_i = inter.shape[0]
        object.__setattr__(self, "points_xy", pts)
        object.__setattr__(self, "fly_ii", _dist(inter, inter) / v)
        object.__setattr__(self, "fly_pi", _dist(pts, inter) / v)
        object.__setattr__(
            self,
            "near_fly",
            self.fly_pi.min(axis=1) if n_i else np.full(pts.shape[0], math.inf),
        )
        # fastest ride per ordered interchange pair, wait included (first route wins ties)
        e_from, e_to, e_dt, e_wait, e_route, e_pa, e_pb = _fastest_rides(self.routes, self.wait)
        keys = e_from.size > 0
        object.__setattr__(self, "ride_from", e_from)
        object.__setattr__(self, "ride_to", e_to)
        object.__setattr__(self, "ride_dt", e_dt)
        object.__setattr__(self, "ride_wait", e_wait)
        uniform = np.ones(n_i, dtype=bool)
        if keys:
            uniform[e_from[e_wait != self.wait[e_from]]] = False
        object.__setattr__(self, "uniform_wait", uniform)
        object.__setattr__(self, "ride_route", e_route)
        object.__setattr__(
            self, "ride_pos", np.stack([e_pa, e_pb], axis=1) if keys else np.zeros((0, 2), np.int64)
        )
        object.__setattr__(self, "min_ride", float((e_wait + e_dt).min()) if keys else math.inf)
        starts = np.searchsorted(e_from, np.arange(n_i + 1))
        object.__setattr__(self, "ride_start", starts)
        rev = np.lexsort((e_from, e_to))
        object.__setattr__(self, "rev_to", e_from[rev])
        object.__setattr__(self, "rev_cost", (e_wait + e_dt)[rev] if keys else e_dt)
        object.__setattr__(self, "rev_start", np.searchsorted(e_to[rev], np.arange(n_i + 1)))

    @property
    def lb_time_ii(self) -> np.ndarray:
        """``(I, I)`` static shortest times between interchanges (flights + rides with waits).

        All pairs, computed on first use (two seconds and 12 MB at 1,226 interchanges);
        the searches do not use it (they use :meth:`lb_to_point`, per target), it is
        kept for analysis and for the tests that check the per-target bounds against it.
        """
        hit = self._cache.get("lb_time_ii")
        if hit is None:
            hit = self._cache["lb_time_ii"] = self._all_pairs(self.ride_dt + self.ride_wait)
        return hit

    @property
    def lb_flight_ii(self) -> np.ndarray:
        """``(I, I)`` least flight between interchanges (rides free); all pairs, on first
        use, as :attr:`lb_time_ii` (not used by the searches)."""
        hit = self._cache.get("lb_flight_ii")
        if hit is None:
            hit = self._cache["lb_flight_ii"] = self._all_pairs(np.zeros(self.ride_dt.size))
        return hit

    def _all_pairs(self, ride_cost: np.ndarray) -> np.ndarray:
        # flights between every pair (the diagonal and co-located pairs are explicit
        # zeros, which csgraph keeps), each lowered to the fastest ride between them
        if not self.n_interchanges:
            return np.zeros((0, 0))
        graph = _complete_csr(self.fly_ii, self.ride_from, self.ride_to, ride_cost)
        return dijkstra(graph, directed=True)

    def _bounds(self) -> _StaticBounds:
        hit = self._cache.get("bounds")
        if hit is None:
            hit = self._cache["bounds"] = _StaticBounds(self)
        return hit

    def flight_bound(self, finish: np.ndarray, *, reverse: bool = False) -> np.ndarray:
        """Least flight from every interchange to a goal, rides free (a static bound).

        ``finish[x]`` is the flight from interchange ``x`` to the goal (e.g. a column of
        :attr:`fly_pi`, or the flight to the nearest of several points); the result at
        ``i`` is the least ``flight(i ⇝ x) + finish[x]`` over every interchange ``x`` and
        every way ``i ⇝ x`` of flights and rides, rides counting 0. ``reverse``: in the
        reversed graph (rides backwards: from the goal to every interchange).

        Computed per call on the condensation of the ride graph (rides are free, so an
        interchange reaches its whole strongly connected component and every component
        downstream at no flight; between components the closest pair of interchanges
        flies): a Dijkstra over components, not interchanges. Equal to
        ``min_x lb_flight_ii[i, x] + finish[x]`` up to rounding (tested).
        """
        return self._bounds().flight(np.asarray(finish, dtype=float), reverse)

    def time_bound(self, finish: np.ndarray, *, reverse: bool = False) -> np.ndarray:
        """Shortest static time from every interchange to a goal (flights and rides with
        their waits, no occupancy, no budget).

        ``finish[x]``: the flight time from interchange ``x`` to the goal; it must obey
        the triangle inequality with the flights (``finish[i] <= fly_ii[i, x] +
        finish[x]``), as a flight to a point or to the nearest of several points does.
        ``reverse``: in the reversed graph.

        Only the rides faster than the straight flight between their two stops can
        shorten a way (any other ride is replaced by that flight, and consecutive
        flights by one), so a Dijkstra runs over the interchanges those rides join, and
        every interchange then flies to the best of them or straight to the goal. Equal
        to ``min_x lb_time_ii[i, x] + finish[x]`` up to rounding (tested).
        """
        return self._bounds().time(np.asarray(finish, dtype=float), reverse)

    def weighted_time_bound(self, finish: np.ndarray, *, flight_weight: float) -> np.ndarray:
        """Least ``time + flight_weight * flight`` from every interchange to a goal (static:
        flights and rides with their waits, no occupancy, no budget).

        ``finish[x]``: the flight time from interchange ``x`` to the goal, as in
        :meth:`time_bound`, which is this bound at ``flight_weight = 0``. A way whose
        flight stays within ``room`` takes at least ``bound - flight_weight * room``
        (a Lagrangian bound on the budget: the A* heuristic of far legs,
        :class:`uavhitch.planning.search._MultimodalSearch`). Computed as
        :meth:`time_bound`, with flights weighing ``1 + flight_weight``: only the rides
        faster than that between their stops can shorten a way. Cached per weight.
        """
        key = ("weighted", float(flight_weight))
        hit = self._cache.get(key)
        if hit is None:
            hit = self._cache[key] = _WeightedBounds(self, float(flight_weight))
        return hit.time(np.asarray(finish, dtype=float))

    def rides_from(self, i: int) -> slice:
        """Slice of the ride-edge arrays whose boarding interchange is ``i``."""
        return slice(int(self.ride_start[i]), int(self.ride_start[i + 1]))

    def time_bounds_to_points(
        self,
        points: np.ndarray,
        *,
        reverse: bool = False,
        max_work: float = 2e9,
        max_entries: int = 4 * 2**20,
    ) -> np.ndarray | None:
        """``(I, len(points))``: :meth:`time_bound` to each point of ``points`` at once.

        The same ways as :meth:`time_bound` (up to rounding), vectorised over the
        points: ``interchanges × points × N`` operations, ``N`` the interchanges that
        rides faster than flight join. ``None`` when that exceeds ``max_work`` or the
        matrix would have more than ``max_entries`` entries (32 MiB: a few such arrays
        are made).
        """
        pts = np.asarray(points, dtype=np.int64).reshape(-1)
        if self.n_interchanges * pts.size > max_entries:
            return None
        finish = self.fly_pi[pts].T  # (I, P): flight from each interchange to each point
        if not self.n_interchanges or pts.size == 0:
            return np.array(finish, dtype=float)
        return self._bounds().time_many(finish, reverse, max_work)

    def lb_to_point(self, p: int, *, reverse: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Static ``(time, flight)`` lower bounds from every interchange to point ``p``.

        Exact shortest time (and least flight, rides free) ignoring occupancy and
        budgets; used as the A* heuristic (consistent: real edges are never faster)
        and for flight pruning. ``reverse``: in the reversed graph, i.e. the bounds
        from ``p`` to every interchange.
        """
        key = ("lb", p, reverse)
        hit = self._cache.get(key)
        if hit is None:
            col = self.fly_pi[p]
            flight = self.flight_bound(col, reverse=reverse) if self.n_interchanges else np.zeros(0)
            hit = self._cache[key] = (self._lb_time_to_point(p, reverse), flight)
        return hit

    def _lb_time_to_point(self, p: int, reverse: bool) -> np.ndarray:
        """The time half of :meth:`lb_to_point` (cached on its own: the straight-leg test
        :meth:`ride_way_bound` needs only it, for many points never searched)."""
        key = ("lb_time", p, reverse)
        hit = self._cache.get(key)
        if hit is None:
            hit = self._cache[key] = (
                self.time_bound(self.fly_pi[p], reverse=reverse)
                if self.n_interchanges
                else np.zeros(0)
            )
        return hit

    def lb_point_to_point(self, p: int, q: int, *, reverse: bool = False) -> tuple[float, float]:
        """Static ``(time, flight)`` lower bounds from point ``p`` to point ``q``."""
        if reverse:
            p, q = q, p
        ht, hf = self.lb_to_point(q)
        row = self.fly_pi[p]
        direct = self.fly_point(p, q)
        if not self.n_interchanges:
            return direct, direct
        return min(direct, float((row + ht).min())), min(direct, float((row + hf).min()))

    def fly_points(self, p: int, targets: np.ndarray) -> np.ndarray:
        """Flight times (s) from point ``p`` to the points ``targets`` (computed on demand).

        Bit for bit the entries a dense point-to-point matrix would hold (the same
        float operations as :func:`_dist`), and symmetric: ``fly(p, q) == fly(q, p)``.
        """
        idx = np.asarray(targets, dtype=np.int64).reshape(-1)
        return _dist(self.points_xy[p : p + 1], self.points_xy[idx])[0] / self.uav_speed

    def fly_point(self, p: int, q: int) -> float:
        """Flight time (s) from point ``p`` to point ``q``.

        The float operations of :func:`_dist` (difference, squares, their sum, a
        correctly rounded square root, the division) on Python floats: the same bits
        as :meth:`fly_points`, without numpy's per-call cost.
        """
        xy = self._cache.get("xy_list")
        if xy is None:
            xy = self._cache["xy_list"] = self.points_xy.tolist()
        (xa, ya), (xb, yb) = xy[p], xy[q]
        dx, dy = xa - xb, ya - yb
        return math.sqrt(dx * dx + dy * dy) / self.uav_speed

    def ride_lower_bound(self, p: int, q: int) -> float:
        """A lower bound on the time of any ``p`` → ``q`` way that takes a ride.

        Such a way flies to an interchange, rides at least once (waiting ``W_a`` at
        the boarding stop) and flies from an interchange to ``q``; holds only add to
        it. ``inf`` when the space has no ride. Used to recognise in O(1) a subtask
        that the straight flight serves best (:func:`uavhitch.planning._subtask.search_subtask`).
        """
        near = self._cache.get("near_fly_list")
        if near is None:  # Python floats: the same sums, without numpy's per-item cost
            near = self._cache["near_fly_list"] = self.near_fly.tolist()
        return near[p] + self.min_ride + near[q]

    def ride_way_bound(self, p: int, q: int) -> float:
        """A tighter lower bound than :meth:`ride_lower_bound` on the time of any ``p`` →
        ``q`` way that takes a ride, in O(ride edges).

        Such a way flies from ``p`` to the boarding interchange ``a`` of its first ride
        ``a → b`` (at least ``fly_pi[p, a]``), waits and rides (at least ``W + vehicle
        time`` of the edge) and goes on from ``b`` at least as long as the static time
        bound from ``b`` to ``q`` (:meth:`lb_to_point`'s time, cached per ``q``); the bound is
        the least such sum over the ride edges. ``inf`` when the space has no ride.
        """
        if not self.ride_to.size:
            return math.inf
        cost = self._cache.get("ride_cost")
        if cost is None:
            cost = self._cache["ride_cost"] = self.ride_wait + self.ride_dt
        ht = self._lb_time_to_point(q, False)
        return float((self.fly_pi[p, self.ride_from] + cost + ht[self.ride_to]).min())

    def rides_into(self, i: int) -> slice:
        """Slice of the reversed ride arrays (``rev_*``) whose alighting stop is ``i``."""
        return slice(int(self.rev_start[i]), int(self.rev_start[i + 1]))


def _fastest_rides(
    routes: Sequence[SpaceRoute], wait: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The ride-edge table: per ordered stop pair, the fastest ride (wait included).

    Every route gives one candidate per pair of stop positions ``a < b`` (arrays of
    ``stops * (stops - 1) / 2`` entries per route, never interchanges × interchanges):
    wait ``W`` (the route's timetable wait at ``a``, else ``wait`` of the boarding
    interchange), vehicle time ``times[b] - times[a]``. Per pair of interchanges the
    least ``W + vehicle time`` is kept, the first route (then the first position pair)
    winning ties. Returns ``(from, to, dt, wait, route, pos_a, pos_b)`` sorted by
    ``(from, to)``.
    """
    parts: list[tuple[np.ndarray, ...]] = []
    for ri, r in enumerate(routes):
        n = len(r.stops)
        pa, pb = np.triu_indices(n, 1)  # a, then b, ascending: the order of a double loop
        stops = np.asarray(r.stops, dtype=np.int64)
        w_stop = r.wait if r.wait is not None else wait[stops]
        dt = r.times[pb] - r.times[pa]
        w = w_stop[pa]
        parts.append((stops[pa], stops[pb], dt, w, np.full(pa.size, ri, dtype=np.int64), pa, pb))
    if not parts:
        empty_i, empty_f = np.zeros(0, dtype=np.int64), np.zeros(0)
        return empty_i, empty_i, empty_f, empty_f, empty_i, empty_i, empty_i
    e_from, e_to, e_dt, e_wait, e_route, e_pa, e_pb = (
        np.concatenate(c) for c in zip(*parts, strict=True)
    )
    total = e_wait + e_dt
    # by pair, then total, then order of appearance (route, then position pair)
    order = np.lexsort((np.arange(total.size), total, e_to, e_from))
    first = np.ones(order.size, dtype=bool)
    f_s, t_s = e_from[order], e_to[order]
    first[1:] = (f_s[1:] != f_s[:-1]) | (t_s[1:] != t_s[:-1])
    keep = order[first]
    return (
        e_from[keep],
        e_to[keep],
        e_dt[keep].astype(float),
        e_wait[keep].astype(float),
        e_route[keep],
        e_pa[keep].astype(np.int64),
        e_pb[keep].astype(np.int64),
    )


def _dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean distances between the rows of ``a`` and ``b``.

    ``scipy.spatial.distance.cdist``: per pair the same float operations as
    ``sqrt(((a - b) ** 2).sum())`` on two coordinates (tested bit for bit), without the
    ``(len(a), len(b), 2)`` temporary (100,000 points × 134 interchanges: 8 s -> 0.3 s).
    """
    if a.shape[0] == 0 or b.shape[0] == 0:
        return np.zeros((a.shape[0], b.shape[0]))
    from scipy.spatial.distance import cdist

    return cdist(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))


def _complete_csr(
    dense: np.ndarray, rows: np.ndarray, cols: np.ndarray, values: np.ndarray
) -> sp.csr_matrix:
    """The complete graph ``dense`` (every entry an edge, zeros included) as CSR, with
    the entries ``(rows, cols)`` (distinct pairs) lowered to ``values`` where smaller."""
    n = dense.shape[0]
    data = dense.copy()
    if rows.size:
        data[rows, cols] = np.minimum(data[rows, cols], values)
    indices = np.tile(np.arange(n, dtype=np.int32), n)
    indptr = np.arange(0, n * n + 1, n, dtype=np.int64)
    return sp.csr_matrix((data.ravel(), indices, indptr), shape=(n, n))


def _time_graph(space: SearchSpace, fly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The interchanges joined by a ride faster than ``fly`` between its stops, and the
    dense graph over them: ``fly`` between every two, lowered by those rides."""
    e_from, e_to = space.ride_from, space.ride_to
    ride_time = space.ride_dt + space.ride_wait
    useful = ride_time < fly[e_from, e_to] if e_from.size else np.zeros(0, dtype=bool)
    nodes = np.unique(np.concatenate([e_from[useful], e_to[useful]]))
    local = np.full(space.n_interchanges, -1, dtype=np.int64)
    local[nodes] = np.arange(nodes.size)
    dense = fly[np.ix_(nodes, nodes)]
    if useful.any():
        a, b = local[e_from[useful]], local[e_to[useful]]
        dense[a, b] = np.minimum(dense[a, b], ride_time[useful])
    return nodes, dense


class _StaticBounds:
    """The small graphs behind :meth:`SearchSpace.time_bound` and
    :meth:`SearchSpace.flight_bound` (built once per space, on first use).

    Each is a complete graph in CSR form with one extra node 0, the goal: its edges to
    the other nodes carry a call's ``finish`` values, written in place before the
    Dijkstra from node 0 runs on the transposed direction (distances *to* the goal).
    """

    def __init__(self, space: SearchSpace) -> None:
        n_i = space.n_interchanges
        fly = space.fly_ii
        e_from, e_to = space.ride_from, space.ride_to
        # time: the rides faster than flying between their stops, over the stops they join
        nodes, dense = _time_graph(space, fly)
        self.t_nodes = nodes
        self.t_fly = fly[:, nodes]
        self.t_dense = dense
        self.t_pairs: np.ndarray | None = None
        # reverse=False: distances to the goal in the graph = from it in the transpose
        self.t_graph = {False: _goal_csr(dense.T), True: _goal_csr(dense)}
        # flight: rides free, so the strongly connected components of the ride graph
        if e_from.size:
            rides = sp.csr_matrix((np.ones(e_from.size), (e_from, e_to)), shape=(n_i, n_i))
            n_c, comp = connected_components(rides, directed=True, connection="strong")
        else:
            n_c, comp = n_i, np.arange(n_i)
        comp = np.asarray(comp, dtype=np.int64)
        order = np.argsort(comp, kind="stable")
        cut = np.searchsorted(comp[order], np.arange(n_c))
        closest = np.minimum.reduceat(fly[order], cut, axis=0)[:, order] if n_i else fly
        closest = np.minimum.reduceat(closest, cut, axis=1) if n_i else closest
        if e_from.size:  # a ride from one component to another: free
            closest[comp[e_from], comp[e_to]] = 0.0
        self.f_comp, self.f_order, self.f_cut = comp, order, cut
        self.f_graph = {False: _goal_csr(closest.T), True: _goal_csr(closest)}

    @staticmethod
    def _to_goal(graph: sp.csr_matrix, finish: np.ndarray) -> np.ndarray:
        graph.data[: finish.size] = finish  # node 0's edges: the first row
        return dijkstra(graph, directed=True, indices=0)[1:]

    def time(self, finish: np.ndarray, reverse: bool) -> np.ndarray:
        if self.t_nodes.size == 0:
            return finish.copy()
        via = self._to_goal(self.t_graph[reverse], finish[self.t_nodes])
        return np.minimum(finish, (self.t_fly + via[None, :]).min(axis=1))

    def time_many(self, finish: np.ndarray, reverse: bool, max_work: float) -> np.ndarray | None:
        """:meth:`time` for each column of ``finish`` (``(I, P)``)."""
        n = self.t_nodes.size
        if n == 0:
            return np.array(finish, dtype=float)
        if float(n) * finish.size > max_work:
            return None
        if self.t_pairs is None:  # shortest times among the N interchanges
            self.t_pairs = dijkstra(
                _complete_csr(self.t_dense, *(np.zeros(0, np.int64),) * 2, np.zeros(0)),
                directed=True,
            )
        pairs = self.t_pairs.T if reverse else self.t_pairs
        end = finish[self.t_nodes]  # (N, P)
        via = end.copy()  # from each of the N to each point: rides, then one flight
        for b in range(n):
            np.minimum(via, pairs[:, b, None] + end[b][None, :], out=via)
        out = np.array(finish, dtype=float)
        for a in range(n):
            np.minimum(out, self.t_fly[:, a, None] + via[a][None, :], out=out)
        return out

    def flight(self, finish: np.ndarray, reverse: bool) -> np.ndarray:
        if finish.size == 0:
            return finish.copy()
        per_comp = np.minimum.reduceat(finish[self.f_order], self.f_cut)
        return self._to_goal(self.f_graph[reverse], per_comp)[self.f_comp]


class _WeightedBounds:
    """The graph of :meth:`SearchSpace.weighted_time_bound` for one flight weight: the
    time graph of :class:`_StaticBounds` with flights weighing ``1 + weight``."""

    def __init__(self, space: SearchSpace, weight: float) -> None:
        self.scale = 1.0 + weight
        fly = space.fly_ii * self.scale
        nodes, dense = _time_graph(space, fly)
        self.nodes = nodes
        self.fly = fly[:, nodes]
        self.graph = _goal_csr(dense.T)

    def time(self, finish: np.ndarray) -> np.ndarray:
        end = finish * self.scale
        if self.nodes.size == 0:
            return end
        via = _StaticBounds._to_goal(self.graph, end[self.nodes])
        return np.minimum(end, (self.fly + via[None, :]).min(axis=1))


def _goal_csr(dense: np.ndarray) -> sp.csr_matrix:
    """The complete graph ``dense`` (every entry an edge, zeros included) on nodes
    ``1..n``, and node 0 with an edge to each of them (weights set per call)."""
    n = dense.shape[0]
    data = np.concatenate([np.zeros(n), dense.ravel()])
    indices = np.concatenate(
        [np.arange(1, n + 1, dtype=np.int32), np.tile(np.arange(1, n + 1, dtype=np.int32), n)]
    )
    indptr = np.concatenate([[0], n + n * np.arange(n + 1, dtype=np.int64)])
    return sp.csr_matrix((data, indices, indptr), shape=(n + 1, n + 1))


def route_positions(routes: Sequence[SpaceRoute]) -> list[dict[int, int]]:
    """Per route, a map stop interchange → position (used to check ride legs)."""
    return [{s: k for k, s in enumerate(r.stops)} for r in routes]
