"""Writing output files safely: atomically, and never over an input.

Every file uavhitch writes (plans, figures, scenario files, result tables, exports)
goes through :func:`atomic_write` or :func:`atomic_open`: the content is written to a
temporary file in the target's own folder, flushed to disk (``fsync``), and renamed
over the target in one step (``os.replace``). A write that fails midway (disk full,
file-size limit, an exception while rendering, a kill) leaves the previous file intact
and no temporary file behind. Special files (``/dev/null``, a named pipe, a terminal)
are written in place, since they cannot be renamed over.

:func:`check_output_path` is the check every command runs on each output path *before
any computation*: it refuses a folder, a path that is also an input of the same
command, an unsupported suffix, and a folder where nothing can be written (tried by
creating and removing a temporary file, which also works for root and on read-only
file systems).
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any, Literal

from uavhitch.errors import InvalidInputError

__all__ = ["atomic_open", "atomic_savefig", "atomic_write", "check_output_dir", "check_output_path"]


def _target(path: str | os.PathLike[str]) -> Path:
    """The real file a write to ``path`` lands in (symbolic links followed)."""
    return Path(os.path.realpath(os.fspath(path)))


def _is_special(path: Path) -> bool:
    try:
        mode = path.stat().st_mode
    except OSError:
        return False
    return not stat.S_ISREG(mode) and not stat.S_ISDIR(mode)


@contextlib.contextmanager
def atomic_open(
    path: str | os.PathLike[str], mode: Literal["w", "wb"] = "w", *, encoding: str = "utf-8"
) -> Iterator[IO[Any]]:
    """Open ``path`` for writing so that it is replaced in one step on success.

    Parameters
    ----------
    path
        The file to write. Its folder is created if missing. A symbolic link is
        followed (the file it points to is replaced, the link kept).
    mode
        ``"w"`` (text) or ``"wb"`` (bytes).
    encoding
        Text encoding in mode ``"w"``.

    Yields
    ------
    IO
        A file object on a temporary file in the same folder. When the ``with`` block
        ends without an exception the file is flushed, ``fsync``-ed and renamed over
        ``path``; otherwise it is removed and ``path`` is left as it was.

    Raises
    ------
    OSError
        When the folder cannot be created or written; ``path`` is then unchanged.
    """
    if mode not in ("w", "wb"):
        raise InvalidInputError(f"atomic_open mode must be 'w' or 'wb', got {mode!r}")
    target = _target(path)
    if _is_special(target):  # /dev/null, a FIFO, a terminal: cannot be renamed over
        with open(target, mode, encoding=None if mode == "wb" else encoding) as handle:
            yield handle
        return
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, mode, encoding=None if mode == "wb" else encoding) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        with contextlib.suppress(OSError):  # keep the permissions of the file replaced
            os.chmod(tmp, stat.S_IMODE(target.stat().st_mode))
        if not target.exists():
            os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(target.parent)


def atomic_write(
    path: str | os.PathLike[str], data: str | bytes, *, encoding: str = "utf-8"
) -> None:
    """Write ``data`` (text or bytes) to ``path`` atomically (see :func:`atomic_open`).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> atomic_write(folder / "a.txt", "hello\\n")
    >>> (folder / "a.txt").read_text()
    'hello\\n'
    """
    if isinstance(data, bytes):
        with atomic_open(path, "wb") as handle:
            handle.write(data)
    else:
        with atomic_open(path, "w", encoding=encoding) as handle:
            handle.write(data)


def atomic_savefig(fig: Any, path: str | os.PathLike[str], **kwargs: Any) -> None:
    """Save a matplotlib figure atomically; the format is taken from the suffix."""
    fmt = kwargs.pop("format", None) or Path(path).suffix.lstrip(".").lower() or None
    with atomic_open(path, "wb") as handle:
        fig.savefig(handle, format=fmt, **kwargs)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync_dir(folder: Path) -> None:
    """Make the rename durable (POSIX); silently skipped where folders cannot be opened."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _same_file(a: Path, b: Path) -> bool:
    if _target(a) == _target(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def _probe_folder(folder: Path, label: str) -> None:
    """Refuse ``folder`` unless a file can be created in it (or in its nearest ancestor)."""
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise InvalidInputError(f"{label}: {probe} is a file, not a folder")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".uavhitch-probe.", dir=probe)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise InvalidInputError(f"{label}: cannot write in {probe} ({reason})") from None
    os.close(fd)
    os.unlink(tmp)


def check_output_path(
    path: str | os.PathLike[str] | None,
    *,
    option: str,
    inputs: Iterable[str | os.PathLike[str] | None] = (),
    suffixes: Iterable[str] | None = None,
    what: str = "file",
) -> Path | None:
    """Refuse an output path that cannot or must not be written, before any work.

    Parameters
    ----------
    path
        The output file; ``None`` (no such output) is returned unchanged.
    option
        How the user gave it (``"--out"``), used in the message.
    inputs
        The files the same command reads; writing over one of them is refused.
    suffixes
        Allowed suffixes (lower case, with the dot); ``None`` allows any.
    what
        What the file is (``"figure"``), used in the message on a wrong suffix.

    Returns
    -------
    Path or None
        ``path`` as a :class:`~pathlib.Path`.

    Raises
    ------
    InvalidInputError
        The path is a folder, an input of the command, has a suffix not in
        ``suffixes``, is a read-only file, or its folder cannot be written.
    """
    if path is None:
        return None
    out = Path(path)
    label = f"{option} {out}"
    if out.is_dir():
        raise InvalidInputError(f"{label}: is a directory, give a file name")
    for source in inputs:
        if source is not None and _same_file(out, Path(source)):
            raise InvalidInputError(
                f"{label}: is also an input of this command ({source}); "
                "writing it would destroy the input, give another file name"
            )
    if suffixes is not None:
        allowed = tuple(suffixes)
        if out.suffix.lower() not in allowed:
            raise InvalidInputError(
                f"{label}: unsupported {what} format {out.suffix or '(none)'!r}; "
                f"use one of {', '.join(allowed)}"
            )
    target = _target(out)
    if _is_special(target):
        return out
    if target.exists() and not os.access(target, os.W_OK):
        raise InvalidInputError(f"{label}: the file is read-only")
    _probe_folder(target.parent, label)
    return out


def check_output_dir(
    path: str | os.PathLike[str] | None,
    *,
    option: str,
    inputs: Iterable[str | os.PathLike[str] | None] = (),
) -> Path | None:
    """Refuse an output folder that is a file, an input, or cannot be written in."""
    if path is None:
        return None
    out = Path(path)
    label = f"{option} {out}"
    if out.exists() and not out.is_dir():
        raise InvalidInputError(f"{label}: is a file, not a folder")
    for source in inputs:
        if source is not None and _same_file(out, Path(source)):
            raise InvalidInputError(f"{label}: is also an input of this command ({source})")
    _probe_folder(out, label)
    return out
