"""The one place where input sizes and numeric ranges are bounded (issue 14).

Every entry point (the CLI and the library functions named below) checks its
arguments here *before any work*, so that a size the machine cannot hold or a run
that would not end in reasonable time is refused at once with a message that names
the limit and why it exists, instead of a traceback, an out-of-memory kill or a hang.

Memory limits derive from :func:`memory_budget` (half of this machine's physical
memory, at most 64 GiB; ``UAVHITCH_MEMORY_GB`` overrides it). Time limits derive from
measured rates on the reference machine of ``BENCHMARKS.md`` (2 shared cores);
``benchmarks/bench_limits.py`` re-measures them. The README's "Limits" table lists them.

Numbers that are physically meaningless (a UAV faster than 1,000 m/s, a battery of
more than 10^6 s, times past 10^9 s where float64 loses the verifier's 1e-6 s
resolution) are refused as well.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from uavhitch.errors import InvalidInputError

__all__ = [
    "BYTES_PER_POINT",
    "MAX_CBS_UAVS",
    "MAX_FLIGHT_BUDGET",
    "MAX_MC_DRAWS",
    "MAX_ROUTES",
    "MAX_RUNS",
    "MAX_SEED",
    "MAX_SPEED",
    "MAX_TIME",
    "MAX_TRANSIT_WORK",
    "MAX_UAVS",
    "MIN_ALPHA",
    "check_count",
    "check_number",
    "check_points",
    "check_run_time",
    "check_seed",
    "max_points",
    "memory_budget",
    "time_limits_off",
]

#: Largest UAV speed (m/s): well past any multirotor or fixed-wing delivery UAV.
MAX_SPEED = 1_000.0
#: Largest flight budget T̄ (s): 11.6 days of flight, past any battery.
MAX_FLIGHT_BUDGET = 1e6
#: Largest time stamp or duration (s) a plan may hold: float64 keeps 1e-7 s steps below
#: 1e9 s, finer than the verifier's 1e-6 s tolerance.
MAX_TIME = 1e9
#: Largest fleet: Layer 1 keeps one tour per UAV and Layer 2 plans them in rounds;
#: allocate() at 10^7 UAVs did not finish in an hour.
MAX_UAVS = 100_000
#: Largest number of generated vehicle routes: building grows about quadratically
#: (3,000 routes 2 s, 10,000 routes 32 s on the reference machine).
MAX_ROUTES = 5_000
#: Largest number of stochastic replays (``--simulate`` / ``simulate_plan``): about
#: 23 ms per run for 100 packages on the reference machine, so 10,000 runs ≈ 4 min.
MAX_RUNS = 10_000
#: Largest number of Monte Carlo draws in ``pricing.monte_carlo`` (runs × horizon
#: slots are simulated with float64 arrays of ``runs``): 10^9 draws take minutes.
MAX_MC_DRAWS = 10**9
#: Smallest per-slot vehicle probability alpha of Stage I: below it the pricing
#: recursions lose 1 − alpha to rounding (ZeroDivisionError / OverflowError at 1e-19).
MIN_ALPHA = 1e-15
#: Largest number of feedback rounds (``--improve-rounds``): a round re-plans a few
#: tours, about 0.3 s on 10,000 packages here, so 10^6 rounds are days.
MAX_IMPROVE_ROUNDS = 1_000_000
#: Largest wall-clock budget of the feedback (``--improve-seconds``): a day.
MAX_IMPROVE_SECONDS = 86_400.0
#: Largest seed: numpy accepts any, but result files store seeds as 64-bit integers.
MAX_SEED = 2**63 - 1


#: CBS, the optimal baseline, plans each round jointly and its conflict tree grows
#: exponentially with the UAVs of a round: 30 UAVs finish every round on the bundled
#: city, 100 UAVs × 2,000 packages took 3 min 16 s and passed the limit in 1,663
#: rounds (delivering 319). Refused above this fleet (``UAVHITCH_NO_TIME_LIMITS=1``
#: lifts it).
MAX_CBS_UAVS = 50
#: Layer 1's passage-time estimate and Layer 2's ride searches grow with
#: interchanges × routes × (K + package addresses) (the estimate runs per distinct
#: package position since issue 12; parcels at one address share it). 1,226 × 1,000 ×
#: 505 = 6.2e8 took 3 min 41 s with the one-label-at-a-time estimate, about 35 s
#: since its label searches run whole time buckets and about 25 s of CPU since the
#: static bounds are per target (issue 12, item 5: BENCHMARKS.md, dense transit; 50
#: depots there: 150 s, the estimate runs per depot); refused above 1e9
#: (``UAVHITCH_NO_TIME_LIMITS=1`` lifts it). 100,000 parcels on the 15,492-node
#: ``coquimbo-full`` (15,423 addresses, 134 interchanges, 62 routes, K = 50) are 1.3e8.
MAX_TRANSIT_WORK = 1e9


def time_limits_off() -> bool:
    """Whether ``UAVHITCH_NO_TIME_LIMITS`` lifts the run-time limits (CBS, dense transit)."""
    return os.environ.get("UAVHITCH_NO_TIME_LIMITS", "") not in ("", "0")


def check_run_time(
    *,
    planner: str,
    n_uavs: int,
    n_interchanges: int,
    n_routes: int,
    n_points: int,
    n_addresses: int | None = None,
) -> None:
    """Refuse a planning run that would take many minutes, with a hint (fail fast).

    ``n_points`` is K + M; ``n_addresses`` (K + distinct package positions, default
    ``n_points``) is what the transit work counts.
    """
    if time_limits_off():
        return
    if planner == "cbs" and n_uavs > MAX_CBS_UAVS:
        raise InvalidInputError(
            f"--planner cbs with {n_uavs:,} UAVs: CBS plans each round jointly and stops "
            f"being usable above {MAX_CBS_UAVS} UAVs (100 UAVs: 3 min and most rounds past "
            "its limit); use --planner cabps (within about 1 % of CBS's optimum), or set "
            "UAVHITCH_NO_TIME_LIMITS=1 to try anyway"
        )
    points = n_points if n_addresses is None else n_addresses
    work = float(n_interchanges) * float(n_routes) * float(points)
    if work > MAX_TRANSIT_WORK:
        raise InvalidInputError(
            f"{n_interchanges:,} interchanges × {n_routes:,} routes × {points:,} depots and "
            f"package addresses = {work:.2g} > {MAX_TRANSIT_WORK:.0e}: Layer 1's passage-time "
            "estimate would take minutes (6.2e8 took about 35 s); use fewer interchanges "
            "or routes, or set UAVHITCH_NO_TIME_LIMITS=1 to run anyway"
        )


def memory_budget() -> int:
    """Bytes one computation may use: half of the physical memory, at most 64 GiB.

    ``UAVHITCH_MEMORY_GB`` (a positive number) overrides it.
    """
    env = os.environ.get("UAVHITCH_MEMORY_GB")
    if env:
        try:
            gb = float(env)
        except ValueError:
            gb = math.nan
        if math.isfinite(gb) and gb > 0:
            return int(gb * 2**30)
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        total = 8 * 2**30
    return int(min(total // 2, 64 * 2**30))


#: Bytes per depot or package on the plan path, generously: its row of flights to the
#: interchanges (8 bytes each, for up to about a thousand), its Layer 1 blocks and
#: allocation tables (a few float64 per depot), its plan objects and JSON (a few KiB).
#: No (K + M)² array is kept anywhere (issue 12; tests/test_solver_scale.py).
BYTES_PER_POINT = 16 * 2**10


def max_points() -> int:
    """Largest K + M (depots + packages) that the plan path holds in :func:`memory_budget`."""
    return memory_budget() // BYTES_PER_POINT


def _gib(n_bytes: float) -> str:
    return f"{n_bytes / 2**30:,.1f} GiB"


def check_count(
    name: str, value: Any, *, minimum: int = 0, maximum: int | None = None, why: str = ""
) -> int:
    """An integer in ``[minimum, maximum]``; else :class:`InvalidInputError` naming ``why``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InvalidInputError(f"{name} must be an integer, got {value!r}")
    n = int(value)
    if n < minimum:
        raise InvalidInputError(f"{name} must be >= {minimum:,}, got {n:,}")
    if maximum is not None and n > maximum:
        reason = f" ({why})" if why else ""
        raise InvalidInputError(f"{name} must be <= {maximum:,}{reason}, got {n:,}")
    return n


def check_number(
    name: str,
    value: Any,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    exclusive_minimum: bool = False,
    why: str = "",
) -> float:
    """A finite real number in range; else :class:`InvalidInputError` naming ``why``."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InvalidInputError(f"{name} must be a number, got {value!r}")
    try:
        x = float(value)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        raise InvalidInputError(f"{name} must be a finite number, got {value!r}")
    if minimum is not None and (x <= minimum if exclusive_minimum else x < minimum):
        op = ">" if exclusive_minimum else ">="
        raise InvalidInputError(f"{name} must be {op} {minimum:g}, got {value!r}")
    if maximum is not None and x > maximum:
        reason = f" ({why})" if why else ""
        raise InvalidInputError(f"{name} must be <= {maximum:g}{reason}, got {value!r}")
    return x


def check_seed(value: Any, name: str = "seed") -> int:
    """A seed: an integer in ``[0, 2**63 - 1]``."""
    return check_count(
        name, value, minimum=0, maximum=MAX_SEED, why="seeds are stored as 64-bit integers"
    )


def check_points(n_depots: int, n_packages: int) -> None:
    """Refuse K + M points whose dense matrices would not fit in :func:`memory_budget`."""
    limit = max_points()
    n = n_depots + n_packages
    if n > limit:
        raise InvalidInputError(
            f"{n_depots:,} depots + {n_packages:,} packages need about "
            f"{_gib(float(BYTES_PER_POINT) * n)} on the plan path; the memory limit is "
            f"{_gib(memory_budget())} (half of this machine's memory, or "
            f"UAVHITCH_MEMORY_GB), so at most {limit:,} points"
        )
