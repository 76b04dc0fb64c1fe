"""The ``uavhitch`` command line.

Each subcommand lives in its own module of this package and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a callable
``(args) -> int``. Modules are discovered in name order, so adding a command means
adding one file. Only the CLI attaches logging handlers and prints.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import pkgutil
import sys
from collections.abc import Sequence

from uavhitch._gc import collect_less
from uavhitch._version import __version__
from uavhitch.errors import InvalidInputError, UavHitchError

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every subcommand module of this package."""
    parser = argparse.ArgumentParser(
        prog="uavhitch",
        description="Plan UAV package deliveries with rides on crowdsourced ground vehicles.",
    )
    parser.add_argument("--version", action="version", version=f"uavhitch {__version__}")
    parser.add_argument(
        "-v", "--verbose", action="count", default=0, help="more log output (-v info, -vv debug)"
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the process exit code.

    Errors that uavhitch raises on purpose (bad input, infeasible problems, invalid
    plans) print one clear message and exit with status 2 (bad input) or 1 (other),
    without a traceback. A closed output pipe (``uavhitch ... | head``) ends the
    command quietly with status 141, as a Unix tool killed by SIGPIPE.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    level = {0: logging.WARNING, 1: logging.INFO}.get(args.verbose, logging.DEBUG)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        with collect_less():  # a batch run: the plan's objects live to the end
            code = int(args.func(args))
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return code
    except BrokenPipeError:
        return _broken_pipe()
    except InvalidInputError as exc:
        print(f"uavhitch {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except UavHitchError as exc:
        print(f"uavhitch {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"uavhitch {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"uavhitch {args.command}: interrupted", file=sys.stderr)
        return 130


def _broken_pipe() -> int:
    """The reader of stdout went away (``uavhitch ... | head``): stop quietly.

    Like a Unix tool killed by SIGPIPE: no message, exit status 141 (128 + 13). Stdout
    is pointed at the null device so that the interpreter's final flush cannot fail
    again and print a second error.
    """
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # stdout without a file descriptor
        pass
    return 128 + 13


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
