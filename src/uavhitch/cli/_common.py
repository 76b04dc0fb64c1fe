"""Checks shared by the subcommands (a private module: no command of its own)."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from uavhitch._io import check_output_path
from uavhitch.errors import InvalidInputError

__all__ = ["PLOT_SUFFIXES", "check_distinct", "check_input_file", "check_plot_path"]

#: Figure formats the commands write (matplotlib's raster and vector formats).
PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")


def check_plot_path(
    path: str | Path | None,
    option: str = "--plot",
    *,
    inputs: Iterable[str | os.PathLike[str] | None] = (),
) -> None:
    """Refuse a figure path before any work is done.

    A directory, an unknown format, an input of the same command, a read-only file or
    a folder that cannot be written is refused (:func:`uavhitch._io.check_output_path`).
    """
    check_output_path(path, option=option, inputs=inputs, suffixes=PLOT_SUFFIXES, what="figure")


def check_input_file(path: Path | None) -> None:
    """Refuse an input that is missing or a directory, naming it."""
    if path is not None and not path.is_file():
        what = "is a directory, not a file" if path.is_dir() else "no such file"
        raise InvalidInputError(f"{path}: {what}")


def check_distinct(outputs: Iterable[tuple[str, Path | None]]) -> None:
    """Refuse two outputs of one command that are the same file."""
    seen: dict[str, str] = {}
    for option, path in outputs:
        if path is None:
            continue
        key = os.path.realpath(path)
        if key in seen:
            raise InvalidInputError(
                f"{option} {path}: the same file as {seen[key]}; give each output its own name"
            )
        seen[key] = f"{option} {path}"
