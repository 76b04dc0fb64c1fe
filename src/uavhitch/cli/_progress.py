"""The ``--progress`` bar and the process's peak memory (CLI only: the library never prints)."""

from __future__ import annotations

import resource
import sys
import time
from typing import TextIO

__all__ = ["ProgressBar", "peak_rss_mb"]


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far, in MiB (``getrusage``)."""
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    # Linux reports KiB, macOS bytes
    return float(rss) / (2**20 if sys.platform == "darwin" else 2**10)


class ProgressBar:
    """A one-line bar on a terminal: ``stage [#####.....] 50% 500/1,000``.

    Drawn only when ``stream`` is a terminal (never into a pipe or a log file), at
    most ten times a second; :meth:`close` ends the line.
    """

    def __init__(self, stream: TextIO | None = None, *, width: int = 30) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.width = width
        self._last = 0.0
        self._drawn = False

    def __call__(self, stage: str, done: int, total: int) -> None:
        if not self.enabled or total <= 0:
            return
        now = time.monotonic()
        if done < total and now - self._last < 0.1:
            return
        self._last = now
        frac = min(1.0, done / total)
        fill = round(frac * self.width)
        bar = "#" * fill + "." * (self.width - fill)
        self.stream.write(f"\r{stage:<9} [{bar}] {100 * frac:3.0f}% {done:,}/{total:,}\x1b[K")
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        """End the bar's line (if one was drawn)."""
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False
