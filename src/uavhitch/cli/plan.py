"""``uavhitch plan``: plan a fleet end to end on a city or a scenario file.

Stage I prices rides at every interchange (W_i), Layer 1 allocates the packages to
the UAVs, Layer 2 finds every subtask's path with the chosen planner (all composed by
:func:`uavhitch.solve`), the plan is checked by the independent verifier, written as
JSON and summarised (:meth:`uavhitch.Solution.summary` / ``to_dict``).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path
from typing import Any

from uavhitch._io import check_output_path
from uavhitch.cli._common import (
    add_transit_arguments,
    check_distinct,
    check_input_file,
    check_network_arguments,
    check_plot_path,
    transit_kwargs,
)
from uavhitch.errors import InvalidInputError
from uavhitch.types import BUDGET_MODES

__all__ = ["DEFAULTS", "register", "run"]

logger = logging.getLogger(__name__)

#: The default scenario: Coquimbo – La Serena main roads (about 18 × 28 km), 60
#: interchanges and 60 generated routes plus the real bus line, 5 depots, 100
#: packages, 10 UAVs at 15 m/s with 600 s of flight per battery (300 s = 4.5 km per
#: leg in the paper's per-leg mode): too short to reach most addresses by flying only.
DEFAULTS: dict[str, Any] = {
    "city": "coquimbo",
    "interchanges": 60,
    "routes": 60,
    "depots": 5,
    "packages": 100,
    "uavs": 10,
    "speed": 15.0,
    "flight_budget": 600.0,
    "budget_mode": "per_leg",
    "capacity": 1,
    "planner": "cabps",
    "allocation": "mct",
    "seed": 0,
}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``plan`` subcommand."""
    from uavhitch.network.cities import CITIES

    d = DEFAULTS
    parser = subparsers.add_parser(
        "plan",
        help="plan deliveries end to end (pricing, allocation, path finding, verification)",
        description=(
            "Plan package deliveries for a UAV fleet that hitches rides on ground "
            "vehicles. With no options: a default scenario on the bundled city."
        ),
    )
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--city", choices=CITIES, help=f"bundled city (default {d['city']})")
    source.add_argument("--graphml", type=Path, help="road graph as GraphML (e.g. from OSMnx)")
    source.add_argument("--osm", type=Path, help="road graph as OSM XML (.osm, .osm.bz2, .osm.gz)")
    source.add_argument("--scenario", type=Path, metavar="FILE.toml", help="scenario file")
    net = parser.add_argument_group("network (ignored with --scenario)")
    net.add_argument("--interchanges", type=int, default=d["interchanges"])
    net.add_argument("--routes", type=int, default=d["routes"], help="generated routes L")
    add_transit_arguments(parser)
    fleet = parser.add_argument_group("fleet and packages (ignored with --scenario)")
    fleet.add_argument("--uavs", type=int, default=d["uavs"], help="N")
    fleet.add_argument("--depots", type=int, default=d["depots"], help="K")
    fleet.add_argument("--packages", type=int, default=d["packages"], help="M")
    fleet.add_argument("--speed", type=float, default=d["speed"], help="UAV speed, m/s")
    fleet.add_argument(
        "--flight-budget",
        type=float,
        default=d["flight_budget"],
        help="seconds of flight per battery (T̄)",
    )
    fleet.add_argument(
        "--budget-mode",
        choices=BUDGET_MODES,
        default=d["budget_mode"],
        help="per_leg: T̄/2 each way (the paper); round_trip: T̄ for d→g→d'",
    )
    fleet.add_argument(
        "--capacity", type=int, default=d["capacity"], help="UAVs per interchange at once"
    )
    fleet.add_argument("--seed", type=int, default=d["seed"])
    algo = parser.add_argument_group("algorithms")
    algo.add_argument(
        "--planner",
        default=d["planner"],
        help="direct | single_hop | cabps | cbs (cbs, the optimal baseline, is refused above "
        "50 UAVs: its joint rounds stop finishing; see the README's Limits)",
    )
    algo.add_argument(
        "--allocation", default=d["allocation"], help="Layer 1 method: mct, mct_paper, routing"
    )
    algo.add_argument(
        "--estimate",
        choices=("multimodal", "planner"),
        default="multimodal",
        help="Layer 1 passage times: on the full multimodal network (the paper) or with "
        "the planner's own ride limit (0 for direct, 1 per leg for single_hop)",
    )
    algo.add_argument(
        "--improve-rounds",
        type=int,
        default=0,
        metavar="N",
        help="Layer 1 <-> Layer 2 feedback: up to N rounds of re-allocation around the "
        "interchanges where UAVs queue (0: off, the paper's Algorithm 1; 50 is a good "
        "start); deterministic",
    )
    algo.add_argument(
        "--improve-seconds",
        type=float,
        default=None,
        metavar="S",
        help="wall-clock budget of the feedback (alone: rounds unlimited); the plan then "
        "depends on the machine's speed",
    )
    algo.add_argument(
        "--improve-ride-cp",
        type=float,
        default=0.0,
        metavar="DTIME",
        help="with the feedback: CP-SAT deterministic time for the ride subtasks' "
        "schedule as an exact model after the ride stage's LNS (0: off; 3 takes about "
        "3 minutes of CPU at 10,000 packages); deterministic",
    )
    algo.add_argument(
        "--improve-ride-lns",
        type=float,
        default=0.0,
        metavar="DTIME",
        help="with the feedback: CP-SAT deterministic time for a large-neighbourhood "
        "search around that exact model (a few ride packages re-solved at a time; 0: "
        "off; 25 takes about 5 minutes of CPU at 10,000 packages); deterministic",
    )
    out = parser.add_argument_group("output")
    out.add_argument("--out", type=Path, default=Path("plan.json"), help="plan file")
    out.add_argument("--plot", type=Path, metavar="FILE.png", help="draw city, routes, paths")
    out.add_argument("--json", action="store_true", help="print the summary as JSON")
    out.add_argument(
        "--congestion-bound",
        action="store_true",
        help="also prove a lower bound on the makespan that counts interchange capacity "
        "(uavhitch.congestion: a time-window LP and its integral version; seconds at "
        "10,000 packages) and "
        "report the plan's makespan against it",
    )
    out.add_argument(
        "--congestion-linked",
        action="store_true",
        help="with --congestion-bound (implied): go on with the linked LP, which couples "
        "each package's out and back boardings and keeps a boarding in one piece on a "
        "5 s grid (stronger; minutes at 10,000 packages; per_leg mode)",
    )
    out.add_argument(
        "--congestion-pairs",
        action="store_true",
        help="with --congestion-linked (implied): go on with the pairs model, which "
        "keeps each package's out and back boardings together as one column so that "
        "the link holds exactly (stronger still; per_leg mode)",
    )
    out.add_argument(
        "--progress",
        action="store_true",
        help="draw a progress bar on stderr during the long stages (only on a terminal)",
    )
    out.add_argument(
        "--view",
        nargs="?",
        const="",
        default=None,
        metavar="FILE.html",
        help="write an interactive offline HTML view (default file: --out with .html); "
        "with --simulate, the executed run 0 is drawn beside the plan",
    )
    out.add_argument(
        "--simulate",
        type=int,
        default=0,
        metavar="RUNS",
        help="execute the plan RUNS times with random vehicles and costs (Stage I model)",
    )
    from uavhitch.cli._simulation import add_policy_options

    add_policy_options(out)
    online = parser.add_argument_group("packages released during the day (rolling horizon)")
    online.add_argument(
        "--online",
        action="store_true",
        help="plan packages as they are released, every --step, around the current "
        "commitments; compared with the plan that knows every release in advance",
    )
    online.add_argument(
        "--arrivals",
        metavar="poisson:RATE_PER_H",
        help="release times: package k at the k-th arrival of a Poisson process "
        "(default with --online: the scenario's own release times)",
    )
    online.add_argument(
        "--horizon", default="8h", help="packages released later are reported (default 8h)"
    )
    online.add_argument("--step", default="5min", help="Δ between re-planning steps (5min)")
    parser.set_defaults(func=run)


def _run_online(args: argparse.Namespace, scenario: Any) -> int:
    """``plan --online``: rolling-horizon plan, its offline reference, verification."""
    from uavhitch.online import (
        parse_arrivals,
        parse_duration,
        plan_offline,
        plan_online,
        poisson_releases,
    )
    from uavhitch.plan import write_plan
    from uavhitch.verify import verify_plan

    horizon, step = parse_duration(args.horizon), parse_duration(args.step)
    rate: float | None = None
    if scenario.package_release is not None:  # the scenario's own (checked in run)
        releases = scenario.package_release
    else:
        rate = parse_arrivals(args.arrivals)
        releases = poisson_releases(scenario.n_packages, rate, seed=args.seed)
    on = plan_online(scenario, releases, horizon=horizon, step=step, planner=args.planner)
    off = plan_offline(scenario, releases, horizon=horizon, planner=args.planner)
    violations = verify_plan(on.plan)
    write_plan(on.plan, args.out)
    summary: dict[str, Any] = {
        "city": scenario.network.city,
        "uavs": scenario.n_uavs,
        "packages": scenario.n_packages,
        "arrivals_per_h": rate,
        "releases": "scenario" if rate is None else "poisson",
        "online": on.to_dict(),
        "offline": off.to_dict(),
        "plan_file": str(args.out),
        "violations": violations,
    }
    sims = _simulate_into(summary, on.plan, scenario, args)
    if args.json:
        print(json.dumps(summary, indent=1, allow_nan=False))
    else:
        from uavhitch.cli._simulation import print_results

        o, f = summary["online"], summary["offline"]
        how = "as the scenario gives" if rate is None else f"at {rate:g}/h"
        print(
            f"online      {scenario.n_uavs} UAVs, {scenario.n_packages} packages released "
            f"{how}, horizon {horizon:.0f} s, step {step:.0f} s"
        )
        for label, r in (("online", o), ("offline", f)):
            print(
                f"  {label:<9} delivered {r['delivered']}, failed {r['failed']}"
                f" ({r['released_after_horizon']} released after the horizon);"
                f" release → delivery mean {r['mean_release_to_delivery_s']:,.0f} s,"
                f" p95 {r['p95_release_to_delivery_s']:,.0f} s; makespan"
                f" {r['makespan_s']:,.0f} s; utilisation {r['utilisation']:.0%}"
            )
        bound = o["lower_bound_mean_release_to_delivery_s"]
        print(
            f"  bound     mean release → delivery >= {bound:,.0f} s;"
            f" steps {o['steps']}, slowest {o['step_compute_s_max'] * 1e3:.0f} ms"
        )
        print(f"verified    {'valid' if not violations else f'{len(violations)} violations'}")
        print(f"plan        {args.out}")
        if sims:
            print_results(sims)
    if any(r.invalid_runs for r in sims.values()) or violations:
        for v in violations[:20]:
            print(f"violation: {v}", file=sys.stderr)
        return 1
    return 0


def _check_releases(args: argparse.Namespace, scenario: Any) -> None:
    """Release times come from one place, and only ``--online`` plans with them."""
    given = scenario.package_release is not None
    if args.online and given and args.arrivals is not None:
        raise InvalidInputError(
            "--arrivals: the scenario gives its packages' release times; drop --arrivals "
            "to use them, or remove them from the scenario to draw Poisson arrivals"
        )
    if args.online and not given and args.arrivals is None:
        raise InvalidInputError(
            f"--online: {args.scenario} gives no release times (a 'release' column in its "
            "packages CSV, or release = [...] in [packages]); give them or --arrivals "
            "poisson:RATE_PER_H"
        )
    if given and not args.online:
        raise InvalidInputError(
            f"{args.scenario}: its packages have release times; plan it with --online "
            "(the report includes the plan that knows every release in advance)"
        )


def _check_args(args: argparse.Namespace) -> None:
    """Every number in range, every size within the limits of :mod:`uavhitch._limits`."""
    if args.scenario is not None:
        defaults = {
            "gtfs": None,
            "gtfs_date": None,
            "gtfs_window": None,
            "gtfs_route_types": "bus,trolleybus",
            "max_bus_snap_m": 500.0,
            "no_bus": False,
            "bus_times": "road",
            "bus_wait": "timetable",
        }
        given = [
            f"--{name.replace('_', '-')}"
            for name, default in defaults.items()
            if getattr(args, name) != default
        ]
        if given:
            raise InvalidInputError(
                f"{', '.join(given)} cannot be combined with --scenario; set them in the "
                "scenario file's [network] table (gtfs, gtfs_date, gtfs_window, "
                "gtfs_route_types, max_bus_snap_m, bus, bus_times, bus_wait)"
            )
    from uavhitch import _limits as lim

    check_network_arguments(args)
    lim.check_count("--uavs", args.uavs, minimum=1, maximum=lim.MAX_UAVS, why="one tour per UAV")
    lim.check_count("--depots", args.depots, minimum=1)
    lim.check_count("--packages", args.packages, minimum=1)
    lim.check_points(args.depots, args.packages)
    lim.check_number(
        "--speed",
        args.speed,
        minimum=0.0,
        exclusive_minimum=True,
        maximum=lim.MAX_SPEED,
        why="m/s; no UAV flies faster",
    )
    lim.check_number(
        "--flight-budget",
        args.flight_budget,
        minimum=0.0,
        exclusive_minimum=True,
        maximum=lim.MAX_FLIGHT_BUDGET,
        why="s of flight per battery: 11.6 days",
    )
    lim.check_count("--capacity", args.capacity, minimum=1, maximum=2**31 - 1)
    lim.check_seed(args.seed, "--seed")
    lim.check_count(
        "--improve-rounds",
        args.improve_rounds,
        minimum=0,
        maximum=lim.MAX_IMPROVE_ROUNDS,
        why="each round re-plans a few tours; on 10,000 packages a round takes about 0.3 s",
    )
    lim.check_number(
        "--improve-ride-cp",
        args.improve_ride_cp,
        minimum=0.0,
        maximum=lim.MAX_IMPROVE_SECONDS,
        why="deterministic time units: about a minute of CPU each at 10,000 packages",
    )
    lim.check_number(
        "--improve-ride-lns",
        args.improve_ride_lns,
        minimum=0.0,
        maximum=lim.MAX_IMPROVE_SECONDS,
        why="deterministic time units: about 10-14 s of CPU each at 10,000 packages",
    )
    if args.improve_seconds is not None:
        lim.check_number(
            "--improve-seconds",
            args.improve_seconds,
            minimum=0.0,
            exclusive_minimum=True,
            maximum=lim.MAX_IMPROVE_SECONDS,
            why="a day",
        )
    lim.check_count(
        "--simulate",
        args.simulate,
        minimum=0,
        maximum=lim.MAX_RUNS,
        why="about 23 ms per run for 100 packages here: 10,000 runs take 4 minutes",
    )
    for path in (args.graphml, args.osm, args.scenario):
        check_input_file(path)


def _check_outputs(args: argparse.Namespace) -> None:
    """Refuse every output path before any computation (exit 2, nothing written)."""
    inputs = [args.graphml, args.osm, args.scenario, *_scenario_inputs(args.scenario)]
    check_output_path(args.out, option="--out", inputs=inputs)
    check_plot_path(args.plot, inputs=inputs)
    if args.executed_out is not None:
        check_output_path(args.executed_out, option="--executed-out", inputs=inputs)
    view = _view_path(args)
    if view is not None:
        check_output_path(
            view, option="--view", inputs=inputs, suffixes=(".html", ".htm"), what="page"
        )
    check_distinct(
        [
            ("--out", args.out),
            ("--plot", args.plot),
            ("--executed-out", args.executed_out),
            ("--view", view),
        ]
    )


def _view_path(args: argparse.Namespace) -> Path | None:
    """Where ``--view`` writes: its file, or ``--out`` with ``.html``; None without it."""
    if args.view is None:
        return None
    return Path(args.view) if args.view else args.out.with_suffix(".html")


def _scenario_inputs(path: Path | None) -> list[Path]:
    """The files a scenario file names (road graph, CSV of addresses), if readable.

    Only to refuse an output that would overwrite one of them; a scenario that cannot
    be read here is reported by the scenario loader itself.
    """
    import tomllib

    if path is None:
        return []
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return []
    found: list[Path] = []
    for table, key in (
        ("network", "graphml"),
        ("network", "osm"),
        ("network", "gtfs"),
        ("depots", "csv"),
        ("packages", "csv"),
    ):
        section = data.get(table)
        value = section.get(key) if isinstance(section, dict) else None
        if isinstance(value, str):
            file = Path(value)
            found.append(file if file.is_absolute() else path.parent / file)
    return found


def _scenario(args: argparse.Namespace) -> Any:
    from uavhitch.scenario import UavParams, build_network, load_scenario, make_scenario

    if args.scenario is not None:
        return load_scenario(args.scenario)
    network = build_network(
        args.city or DEFAULTS["city"],
        graphml=args.graphml,
        osm=args.osm,
        n_interchanges=args.interchanges,
        n_routes=args.routes,
        seed=args.seed,
        **transit_kwargs(args),
    )
    return make_scenario(
        network,
        n_depots=args.depots,
        n_packages=args.packages,
        n_uavs=args.uavs,
        uav=UavParams(
            speed=args.speed, flight_budget=args.flight_budget, budget_mode=args.budget_mode
        ),
        capacity=args.capacity,
        seed=args.seed,
    )


def _n_addresses(scenario: Any) -> int:
    """Distinct package positions (parcels at one address share Layer 1's numbers)."""
    import numpy as np

    xy = np.asarray(scenario.package_xy, dtype=np.float64).reshape(-1, 2)
    return int(np.unique(xy, axis=0).shape[0]) if xy.size else 0


def run(args: argparse.Namespace) -> int:
    """Plan (:func:`uavhitch.solve`), verify, write and summarise."""
    from uavhitch.plan import write_plan
    from uavhitch.planning import PLANNERS
    from uavhitch.solver import solve
    from uavhitch.verify import verify_plan

    _check_args(args)
    _check_outputs(args)
    if args.simulate:
        from uavhitch.cli._simulation import policies_of

        policies_of(args)  # unknown policies fail before any work
    if args.online:
        from uavhitch.online import parse_arrivals, parse_duration

        if args.arrivals is None and args.scenario is None:
            raise InvalidInputError(
                "--online needs --arrivals poisson:RATE_PER_H, or a --scenario whose "
                "packages have release times"
            )
        if args.arrivals is not None:
            parse_arrivals(args.arrivals)
        parse_duration(args.horizon)
        parse_duration(args.step)
    elif args.arrivals is not None:
        raise InvalidInputError("--arrivals needs --online")
    if args.online and (args.congestion_bound or args.congestion_linked or args.congestion_pairs):
        raise InvalidInputError("--congestion-bound cannot be combined with --online")
    if args.planner not in PLANNERS:
        raise InvalidInputError(
            f"unknown planner {args.planner!r}; known: {', '.join(sorted(PLANNERS))}"
        )
    t0 = time.perf_counter()
    scenario = _scenario(args)
    from uavhitch._limits import check_run_time

    check_run_time(
        planner=args.planner,
        n_uavs=scenario.n_uavs,
        n_interchanges=len(scenario.network.interchange_nodes),
        n_routes=len(scenario.network.routes),
        n_points=scenario.n_depots + scenario.n_packages,
        n_addresses=scenario.n_depots + _n_addresses(scenario),
    )
    _check_releases(args, scenario)
    if args.online:
        return _run_online(args, scenario)
    t1 = time.perf_counter()
    from uavhitch.cli._progress import ProgressBar, peak_rss_mb

    bar = ProgressBar() if args.progress else None
    try:
        solution = solve(
            scenario,
            planner=args.planner,
            allocation=args.allocation,
            estimate=args.estimate,
            improve_rounds=args.improve_rounds,
            improve_seconds=args.improve_seconds,
            improve_ride_cp=args.improve_ride_cp,
            improve_ride_lns=args.improve_ride_lns,
            progress=bar,
        )
    finally:
        if bar is not None:
            bar.close()
    violations = verify_plan(solution.plan)
    write_plan(solution.plan, args.out)
    summary = solution.to_dict()
    stages = summary["compute_s"]
    summary["compute_s"] = {
        "scenario": t1 - t0,
        **{k: v for k, v in stages.items() if k != "total"},
        "solve": stages["total"],
        "total": time.perf_counter() - t0,
    }
    want_bound = args.congestion_bound or args.congestion_linked or args.congestion_pairs
    bound = (
        solution.congestion_bound(linked=args.congestion_linked, pairs=args.congestion_pairs)
        if want_bound
        else None
    )
    if bound is not None:
        makespan = float(summary["makespan_s"])
        summary["congestion_lower_bound_s"] = bound.bound_s
        summary["makespan_over_congestion_bound"] = (
            makespan / bound.bound_s if bound.bound_s > 0 else None
        )
        summary["congestion_bound"] = bound.to_dict()
        summary["compute_s"]["congestion_bound"] = bound.seconds
        summary["compute_s"]["total"] = time.perf_counter() - t0
    summary["plan_file"] = str(args.out)
    summary["violations"] = violations
    summary["peak_rss_mb"] = round(peak_rss_mb(), 1)
    if args.plot is not None:
        from uavhitch.plotting.plan import plot_plan

        plot_plan(
            solution.plan,
            args.plot,
            road=scenario.network.road,
            title=f"{scenario.network.city}: {solution.plan.planner}",
        )
        summary["plot_file"] = str(args.plot)
    sims = _simulate_into(summary, solution.plan, scenario, args)
    if args.simulate and args.executed_out is not None:
        summary["executed_file"] = str(args.executed_out)
    view = _view_path(args)
    if view is not None:
        from uavhitch.viewer import write_view

        executed = next(iter(sims.values())).executed if sims else None
        write_view(solution.plan, view, compare=executed)
        summary["view_file"] = str(view)
    if args.json:
        print(json.dumps(summary, indent=1, allow_nan=False))
    else:
        from uavhitch.cli._simulation import print_results

        n_bad = len(violations)
        print(solution.summary())
        if bound is not None:
            ratio = summary["makespan_over_congestion_bound"]
            print(f"bound       {bound.summary()}; makespan {_ratio(ratio)} it")
        print(f"verified    {'valid' if n_bad == 0 else f'{n_bad} violations'}")
        print(f"memory      peak RSS {summary['peak_rss_mb']:,.1f} MB")
        print(f"plan        {args.out}")
        if view is not None:
            print(f"view        {view}")
        if sims:
            print_results(sims)
    invalid_runs = sum(r.invalid_runs or 0 for r in sims.values())
    if invalid_runs:
        print(f"violation: {invalid_runs} executed runs break the plan format", file=sys.stderr)
        return 1
    if violations:
        for v in violations[:20]:
            print(f"violation: {v}", file=sys.stderr)
        return 1
    return 0


def _ratio(value: float | None) -> str:
    return "n/a ×" if value is None else f"{value:.3f} ×"


def _simulate_into(
    summary: dict[str, Any], plan: Any, scenario: Any, args: argparse.Namespace
) -> dict[str, Any]:
    """Run ``--simulate`` under every ``--policy`` and add the report to ``summary``."""
    if not args.simulate:
        return {}
    from uavhitch.cli._simulation import paired_report, run_policies
    from uavhitch.simulate import alpha_by_interchange

    sims = run_policies(
        plan,
        args,
        runs=args.simulate,
        seed=args.seed,
        alpha=alpha_by_interchange(scenario),
        pricing=scenario.pricing,
    )
    summary["simulation"] = next(iter(sims.values())).to_dict()
    if len(sims) > 1:
        summary["simulations"] = {k: r.to_dict() for k, r in sims.items()}
        summary["paired"] = paired_report(sims)
    return sims
