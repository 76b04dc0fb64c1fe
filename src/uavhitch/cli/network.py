"""``uavhitch network``: build a multimodal network, print a summary, draw it."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from uavhitch import _limits as lim
from uavhitch.cli._common import (
    add_transit_arguments,
    check_input_file,
    check_network_arguments,
    check_plot_path,
    transit_kwargs,
)
from uavhitch.network.cities import CITIES

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``network`` subcommand."""
    parser = subparsers.add_parser(
        "network",
        help="build a multimodal network (roads, interchanges, routes) and summarise it",
        description="Build the multimodal network of a bundled city or a road graph file.",
    )
    source = parser.add_mutually_exclusive_group()
    source.add_argument(
        "--city", choices=CITIES, default=None, help="bundled city (default coquimbo)"
    )
    source.add_argument("--graphml", type=Path, help="road graph as GraphML (e.g. from OSMnx)")
    source.add_argument("--osm", type=Path, help="road graph as OSM XML (.osm, .osm.bz2, .osm.gz)")
    parser.add_argument(
        "--interchanges", type=int, default=60, help="interchange points (default 60)"
    )
    parser.add_argument(
        "--routes", type=int, default=60, help="generated road routes L (default 60)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of interchanges and routes")
    add_transit_arguments(parser)
    parser.add_argument("--no-cache", action="store_true", help="do not read or write the cache")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", type=Path, metavar="FILE.png", help="draw the network")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Build, summarise and optionally plot the network."""
    from uavhitch.scenario import build_network

    check_plot_path(args.plot, inputs=(args.graphml, args.osm))
    check_network_arguments(args)
    lim.check_seed(args.seed, "--seed")
    for path in (args.graphml, args.osm):
        check_input_file(path)
    network = build_network(
        args.city or "coquimbo",
        graphml=args.graphml,
        osm=args.osm,
        n_interchanges=args.interchanges,
        n_routes=args.routes,
        seed=args.seed,
        use_cache=not args.no_cache,
        **transit_kwargs(args),
    )
    summary = network.to_dict()
    if args.plot is not None:
        from uavhitch.plotting.network import plot_network

        plot_network(network, args.plot)
        summary["plot"] = str(args.plot)
    if args.json:
        print(json.dumps(summary, sort_keys=True))
    else:
        print(network.summary())
        if args.plot is not None:
            print(f"plot          {args.plot}")
    return 0
