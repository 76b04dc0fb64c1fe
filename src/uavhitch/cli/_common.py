"""Checks shared by the subcommands (a private module: no command of its own)."""

from __future__ import annotations

from pathlib import Path

from uavhitch.errors import InvalidInputError

__all__ = ["PLOT_SUFFIXES", "check_plot_path"]

#: Figure formats the commands write (matplotlib's raster and vector formats).
PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")


def check_plot_path(path: str | Path | None, option: str = "--plot") -> None:
    """Refuse a figure path before any work is done: a directory or an unknown format."""
    if path is None:
        return
    path = Path(path)
    if path.is_dir():
        raise InvalidInputError(f"{option} {path}: is a directory, give a file name")
    if path.suffix.lower() not in PLOT_SUFFIXES:
        raise InvalidInputError(
            f"{option} {path}: unsupported figure format {path.suffix or '(none)'!r}; "
            f"use one of {', '.join(PLOT_SUFFIXES)}"
        )
