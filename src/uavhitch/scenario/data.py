"""Scenario data: a multimodal network, depots, packages and a UAV fleet, checked once.

:class:`Scenario` is immutable and validates itself, reporting every problem at once;
:class:`UavParams` describes one UAV type.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavhitch._limits import MAX_FLIGHT_BUDGET, MAX_SPEED, MAX_TIME
from uavhitch.errors import InvalidScenarioError
from uavhitch.network import MultimodalNetwork
from uavhitch.pricing import PricingParams
from uavhitch.scenario._problems import Problems
from uavhitch.types import BUDGET_MODES, BudgetMode

__all__ = ["BudgetMode", "Scenario", "UavParams"]


def _positive(field: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InvalidScenarioError(f"{field}: must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number) or number <= 0:
        raise InvalidScenarioError(f"{field}: must be a finite number > 0, got {value!r}")
    return number


def _integer(field: str, value: object, *, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InvalidScenarioError(f"{field}: must be an integer, got {value!r}")
    if int(value) < minimum:
        raise InvalidScenarioError(f"{field}: must be >= {minimum}, got {value!r}")
    return int(value)


#: Largest fleet a scenario accepts (per-UAV state is kept in memory).
_MAX_UAVS = 100_000


def _fleet_size(value: object) -> int:
    n = _integer("fleet.n_uavs", value, minimum=1)
    if n > _MAX_UAVS:
        raise InvalidScenarioError(
            f"fleet.n_uavs: at most {_MAX_UAVS:,} UAVs are supported, got {n:,}"
        )
    return n


@dataclass(frozen=True)
class UavParams:
    """One UAV type.

    Attributes
    ----------
    speed
        Flight speed (m/s), > 0.
    flight_budget
        Seconds of flight on one battery (T̄), > 0.
    budget_mode
        ``"per_leg"`` (the paper: T̄/2 for d→g and for g→d') or ``"round_trip"``
        (one T̄ for d→g→d').
    """

    speed: float = 15.0
    flight_budget: float = 1200.0
    budget_mode: BudgetMode = "per_leg"

    def __post_init__(self) -> None:
        problems = Problems()
        speed = problems.check(_positive, "uav.speed", self.speed)
        budget = problems.check(_positive, "uav.flight_budget", self.flight_budget)
        if speed is not None and speed > MAX_SPEED:
            problems.add(
                f"uav.speed: must be <= {MAX_SPEED:,.0f} m/s (no UAV flies faster), got {speed:g}"
            )
        if budget is not None and budget > MAX_FLIGHT_BUDGET:
            problems.add(
                f"uav.flight_budget: must be <= {MAX_FLIGHT_BUDGET:,.0f} s (11.6 days of "
                f"flight; plan times must stay below {MAX_TIME:g} s), got {budget:g}"
            )
        if self.budget_mode not in BUDGET_MODES:
            problems.add(
                f"uav.budget_mode: must be 'per_leg' or 'round_trip', got {self.budget_mode!r}"
            )
        problems.raise_if_any(source="uav")
        object.__setattr__(self, "speed", speed)
        object.__setattr__(self, "flight_budget", budget)


@dataclass(frozen=True, eq=False)
class Scenario:
    """A delivery problem on a multimodal network.

    Attributes
    ----------
    network
        The multimodal network (its ``wait`` follows ``pricing``).
    depot_nodes, depot_xy
        K depots: road node ids and positions (m).
    package_nodes, package_xy
        M packages: the road nodes they snap to, and where the UAV must fly (m).
    n_uavs
        N >= 1.
    uav
        UAV parameters.
    capacity
        C̄ >= 1: UAVs that may wait at one interchange at once.
    pricing
        Stage I parameters of ``network.wait``.
    seed
        Seed of the placement (and of later random steps).
    package_release
        ``None``, or ``(M,)`` release times: package ``g`` is ready at the depots
        ``package_release[g]`` seconds after the plan's start (finite, >= 0; see
        :mod:`uavhitch.scenario.release`). Used by :func:`uavhitch.online.plan_online`
        (``uavhitch plan --online``); :func:`uavhitch.solve` plans every package at
        t = 0.
    """

    network: MultimodalNetwork
    depot_nodes: tuple
    depot_xy: np.ndarray
    package_nodes: tuple
    package_xy: np.ndarray
    n_uavs: int
    uav: UavParams
    capacity: int
    pricing: PricingParams
    seed: int
    package_release: np.ndarray | None = None

    def __post_init__(self) -> None:
        problems = Problems()
        if self.package_release is not None:
            release = self._check_release(problems)
            object.__setattr__(self, "package_release", release)
        object.__setattr__(self, "depot_nodes", tuple(self.depot_nodes))
        object.__setattr__(self, "package_nodes", tuple(self.package_nodes))
        for name, nodes in (("depot", self.depot_nodes), ("package", self.package_nodes)):
            xy = np.array(getattr(self, f"{name}_xy"), dtype=np.float64)
            if xy.shape != (len(nodes), 2) or not np.all(np.isfinite(xy)):
                problems.add(
                    f"{name}s.xy: need {len(nodes)} finite (x, y) rows, got shape {xy.shape}"
                )
            missing = [n for n in nodes if n not in self.network.road]
            if missing:
                problems.add(f"{name}s.nodes: not road nodes: {missing[:5]}")
            xy.setflags(write=False)
            object.__setattr__(self, f"{name}_xy", xy)
        if not self.depot_nodes:
            problems.add("depots: at least one depot is needed")
        seen: dict[object, int] = {}
        repeated = []
        for n in self.depot_nodes:
            seen[n] = seen.get(n, 0) + 1
            if seen[n] == 2:
                repeated.append(n)
        if repeated:
            problems.add(
                f"depots.nodes: {len(repeated)} road node(s) given more than once "
                f"(first: {repeated[:5]}); each depot must be a distinct node"
            )
        # a package may snap to a depot's road node from its own address, but one at
        # the very point of a depot is no delivery (allocate refuses it too)
        dxy, pxy = self.depot_xy, self.package_xy
        if dxy.ndim == 2 and pxy.ndim == 2 and dxy.shape[1:] == pxy.shape[1:] == (2,):
            at_depot = {tuple(r) for r in dxy.tolist()}
            both = [
                self.package_nodes[i]
                for i, r in enumerate(pxy.tolist())
                if tuple(r) in at_depot and i < len(self.package_nodes)
            ]
            if both:
                problems.add(
                    f"packages: {len(both)} package(s) at the position of a depot "
                    f"(first nodes: {both[:5]}); a package at a depot needs no UAV"
                )
        if not self.package_nodes:
            problems.add("packages: at least one package is needed")
        n_uavs = problems.check(_fleet_size, self.n_uavs)
        capacity = problems.check(_integer, "fleet.capacity", self.capacity, minimum=1)
        seed = problems.check(_integer, "seed", self.seed, minimum=0)
        if not isinstance(self.uav, UavParams):
            problems.add("uav: must be a UavParams")
        if not isinstance(self.pricing, PricingParams):
            problems.add("pricing: must be a PricingParams")
        problems.raise_if_any(source="scenario")
        object.__setattr__(self, "n_uavs", n_uavs)
        object.__setattr__(self, "capacity", capacity)
        object.__setattr__(self, "seed", seed)

    def _check_release(self, problems: Problems) -> np.ndarray | None:
        try:
            release = np.array(self.package_release, dtype=np.float64)
        except (TypeError, ValueError):
            problems.add("packages.release: must be numbers of seconds")
            return None
        m = len(self.package_nodes)
        if release.shape != (m,):
            problems.add(f"packages.release: need {m} release times, got shape {release.shape}")
            return None
        bad = np.flatnonzero(~np.isfinite(release) | (release < 0) | (release > MAX_TIME))
        for i in bad[:20].tolist():
            problems.add(
                f"packages.release[{i}]: must be finite, >= 0 and <= {MAX_TIME:g} s, "
                f"got {float(release[i])!r}"
            )
        if bad.size > 20:
            problems.add(f"packages.release: {bad.size - 20} more bad release times")
        release.setflags(write=False)
        return release

    @property
    def n_depots(self) -> int:
        """K."""
        return len(self.depot_nodes)

    @property
    def n_packages(self) -> int:
        """M."""
        return len(self.package_nodes)

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready summary: the network's (``MultimodalNetwork.to_dict``) and the fleet.

        With release times, ``released_s`` is ``[first, last]`` (s).
        """
        out: dict[str, object] = {
            **self.network.to_dict(),
            "depots": self.n_depots,
            "packages": self.n_packages,
            "n_uavs": self.n_uavs,
            "capacity": self.capacity,
            "uav_speed": self.uav.speed,
            "flight_budget": self.uav.flight_budget,
            "budget_mode": self.uav.budget_mode,
            "seed": self.seed,
        }
        if self.package_release is not None:
            out["released_s"] = [
                float(np.min(self.package_release)),
                float(np.max(self.package_release)),
            ]
        return out

    def summary(self) -> str:
        """Readable lines: the network's summary, then the fleet and the packages."""
        uav = self.uav
        return "\n".join(
            [
                self.network.summary(),
                f"fleet         {self.n_uavs} UAVs, {self.n_depots} depots, "
                f"{self.n_packages} packages, capacity {self.capacity} per interchange",
                f"uav           {uav.speed:g} m/s, {uav.flight_budget:g} s of flight "
                f"({uav.budget_mode}), seed {self.seed}",
            ]
            + (
                []
                if self.package_release is None
                else [
                    f"released     packages from {np.min(self.package_release):.0f} s "
                    f"to {np.max(self.package_release):.0f} s after the start"
                ]
            )
        )
