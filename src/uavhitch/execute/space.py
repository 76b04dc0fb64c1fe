"""Layer 2's search space rebuilt from a plan file alone (for re-planning during execution).

A plan is self-contained (node positions, W_i, routes with their timetables, speed,
budget and its mode, capacity), so :func:`space_from_plan` gives the
:class:`~uavhitch.planning.SearchSpace` that CABPS re-plans in, without the road
network. Depots, packages and interchanges are indexed in the order of the plan's
``nodes``; :class:`PlanIndex` converts between the two numberings.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from uavhitch.errors import InvalidInputError
from uavhitch.plan import FlyLeg, HoldLeg, Leg, Plan, RideLeg
from uavhitch.planning.search import PathLeg
from uavhitch.planning.space import SearchSpace, SpaceRoute

__all__ = ["PlanIndex", "space_from_plan"]


@dataclass(frozen=True, eq=False)
class PlanIndex:
    """The search space of a plan and the id ↔ index maps."""

    space: SearchSpace
    depots: tuple[str, ...]
    packages: tuple[str, ...]
    interchanges: tuple[str, ...]
    depot_index: dict[str, int] = field(repr=False)
    package_index: dict[str, int] = field(repr=False)

    @cached_property
    def reroute_space(self) -> SearchSpace:
        """The search space with one more point on every interchange, after the packages.

        A search that starts at point :meth:`at_interchange` ``(i)`` starts at
        interchange ``i`` (it reaches it by a flight of 0 s): re-planning from where a
        UAV waits, mid-subtask.
        """
        sp = self.space
        return replace(sp, package_xy=np.vstack([sp.package_xy, sp.interchange_xy]).reshape(-1, 2))

    def at_interchange(self, node: str) -> int:
        """The point of :attr:`reroute_space` that lies on interchange ``node``."""
        return len(self.depots) + len(self.packages) + self.interchanges.index(node)

    def point(self, node: str) -> int:
        """Point index (depots first, then packages) of a depot or package id."""
        if node in self.depot_index:
            return self.depot_index[node]
        return len(self.depots) + self.package_index[node]

    def node_id(self, x: int) -> str:
        """Plan id of a search node (interchanges ``0..I-1``, point ``p`` as ``I + p``)."""
        n_i = len(self.interchanges)
        if x < n_i:
            return self.interchanges[x]
        return self.point_id(x - n_i)

    def point_id(self, p: int) -> str:
        """Plan id of point ``p`` (a point of :attr:`reroute_space` on an interchange:
        that interchange)."""
        k, m = len(self.depots), len(self.packages)
        if p < k:
            return self.depots[p]
        return self.packages[p - k] if p < k + m else self.interchanges[p - k - m]

    def plan_legs(self, legs: tuple[PathLeg, ...]) -> list[Leg]:
        """Convert a search path's legs to plan legs."""
        out: list[Leg] = []
        node: Callable[[int], str] = self.node_id
        for leg in legs:
            if leg.kind == "fly" and node(leg.a) == node(leg.b):
                continue  # from a point on an interchange to it (re-routing)
            if leg.kind == "fly":
                out.append(FlyLeg(node(leg.a), node(leg.b), leg.begin, leg.end))
            elif leg.kind == "hold":
                out.append(HoldLeg(node(leg.a), leg.begin, leg.end))
            else:
                out.append(
                    RideLeg(
                        self.space.routes[leg.route].id,
                        node(leg.a),
                        node(leg.b),
                        leg.board,
                        leg.depart,
                        leg.end,
                    )
                )
        return out


def space_from_plan(plan: Plan) -> PlanIndex:
    """The search space that ``plan`` was made in, recovered from the plan alone.

    Raises
    ------
    InvalidInputError
        An interchange without ``wait``, or a route that is not a valid search route
        (fewer than 2 stops, a repeated stop, times not starting at 0 and increasing).
    """
    depots = [k for k, n in plan.nodes.items() if n.kind == "depot"]
    packages = [k for k, n in plan.nodes.items() if n.kind == "package"]
    inter = [k for k, n in plan.nodes.items() if n.kind == "interchange"]
    i_index = {k: j for j, k in enumerate(inter)}
    waits = []
    for k in inter:
        w = plan.nodes[k].wait
        if w is None:
            raise InvalidInputError(f"interchange {k} has no wait, so it cannot be re-planned")
        waits.append(float(w))
    routes = []
    for rid, r in plan.routes.items():
        try:
            stops = [i_index[s] for s in r.stops]
        except KeyError as exc:
            raise InvalidInputError(
                f"route {rid}: stop {exc.args[0]} is not an interchange"
            ) from None
        t0 = r.times[0] if r.times else 0.0
        routes.append(
            SpaceRoute(
                rid,
                tuple(stops),
                np.asarray(r.times, dtype=float) - t0,
                wait=None if r.wait is None else np.asarray(r.wait, dtype=float),
                departures=None if r.departures is None else np.asarray(r.departures),
                window_s=r.window,
            )
        )

    def xy(ids: list[str]) -> np.ndarray:
        return np.asarray([(plan.nodes[k].x, plan.nodes[k].y) for k in ids], dtype=float).reshape(
            -1, 2
        )

    space = SearchSpace(
        depot_xy=xy(depots),
        package_xy=xy(packages),
        interchange_xy=xy(inter),
        wait=np.asarray(waits, dtype=float),
        routes=tuple(routes),
        uav_speed=plan.params.uav_speed,
        flight_budget=plan.params.flight_budget,
        budget_mode=plan.params.budget_mode,
        capacity=plan.params.capacity,
        n_uavs=max(1, len(plan.uavs)),
    )
    return PlanIndex(
        space=space,
        depots=tuple(depots),
        packages=tuple(packages),
        interchanges=tuple(inter),
        depot_index={k: j for j, k in enumerate(depots)},
        package_index={k: j for j, k in enumerate(packages)},
    )
