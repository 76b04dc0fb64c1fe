"""The append-only results file of a sweep, and summary tables and figures over it.

A sweep writes one JSON object per finished run, one per line (JSON Lines), to
``<out>/<experiment>/results.jsonl``. Each row is written with a single ``write`` call
on a file opened in append mode, then flushed and ``fsync``'d, so a sweep that is
killed loses at most the run in flight. A row that was being written when the process
died is a *torn* last line (no final newline, or not valid JSON): :class:`ResultsFile`
detects it when it opens the file, logs a warning and truncates the file back to the
last complete row. A corrupt line anywhere else is not something this writer can
produce; it is reported as an error, never skipped.

Rows are keyed by experiment + setting + run index (:func:`run_key`). A failed or
timed-out run is a finished run: it is kept, counted in the rates and never dropped
from the averages (see :func:`summarize`).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import logging
import math
import os
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, TypeAlias

from uavhitch._io import atomic_savefig, atomic_write
from uavhitch.errors import InvalidInputError

__all__ = [
    "RESULTS_FILENAME",
    "STATUSES",
    "MetricSummary",
    "ResultsFile",
    "RunRecord",
    "SettingSummary",
    "canonical_json",
    "iter_by",
    "load_results",
    "markdown_table",
    "run_key",
    "saved_figure",
    "setting_id",
    "summarize",
    "write_table",
]

logger = logging.getLogger(__name__)

RESULTS_FILENAME = "results.jsonl"
Status: TypeAlias = Literal["ok", "failed", "timeout"]
STATUSES: tuple[Status, ...] = ("ok", "failed", "timeout")

_ROW_FIELDS = (
    "experiment",
    "setting",
    "run",
    "seed",
    "status",
    "metrics",
    "error",
    "compute_seconds",
    "time_limit",
    "uavhitch_version",
    "finished_at",
)


def canonical_json(value: Any) -> str:
    """Serialise ``value`` to one canonical JSON string (sorted keys, no spaces).

    Two equal settings give the same string whatever the order of their keys, so the
    string can be hashed into keys and seeds. NaN and infinities are refused.
    """
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def setting_id(setting: Mapping[str, Any]) -> str:
    """A short stable identifier of a setting: 16 hex digits of its SHA-256."""
    return hashlib.sha256(canonical_json(dict(setting)).encode()).hexdigest()[:16]


def run_key(experiment: str, setting: Mapping[str, Any], run: int) -> str:
    """The key that identifies one run: ``"<experiment>/<setting id>/<run index>"``."""
    return f"{experiment}/{setting_id(setting)}/{run}"


@dataclass(frozen=True)
class RunRecord:
    """One finished run: one row of the results file.

    ``metrics`` is empty unless ``status == "ok"``; ``error`` names the exception (or
    the time limit) unless the run succeeded.
    """

    experiment: str
    setting: Mapping[str, Any]
    run: int
    seed: int
    status: Status
    metrics: Mapping[str, Any] = field(default_factory=dict)
    error: str | None = None
    compute_seconds: float = 0.0
    time_limit: float | None = None
    uavhitch_version: str = ""
    finished_at: str = ""

    def __post_init__(self) -> None:
        problems = []
        if not isinstance(self.experiment, str) or not self.experiment:
            problems.append("experiment must be a non-empty string")
        if not isinstance(self.setting, Mapping):
            problems.append("setting must be a mapping")
        if isinstance(self.run, bool) or not isinstance(self.run, int) or self.run < 0:
            problems.append(f"run must be an integer >= 0, got {self.run!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            problems.append(f"seed must be an integer >= 0, got {self.seed!r}")
        if self.status not in STATUSES:
            problems.append(f"status must be one of {STATUSES}, got {self.status!r}")
        if not isinstance(self.metrics, Mapping):
            problems.append("metrics must be a mapping")
        if self.status != "ok" and not self.error:
            problems.append(f"a {self.status!r} run needs an error message")
        if not isinstance(self.compute_seconds, int | float) or not math.isfinite(
            self.compute_seconds
        ):
            problems.append("compute_seconds must be a finite number")
        if problems:
            raise InvalidInputError("invalid run record: " + "; ".join(problems))

    @property
    def key(self) -> str:
        """The run's key (:func:`run_key`)."""
        return run_key(self.experiment, self.setting, self.run)

    def to_dict(self) -> dict[str, Any]:
        """The row as a plain dict, in the file's field order."""
        return {
            "experiment": self.experiment,
            "setting": dict(self.setting),
            "run": self.run,
            "seed": self.seed,
            "status": self.status,
            "metrics": dict(self.metrics),
            "error": self.error,
            "compute_seconds": self.compute_seconds,
            "time_limit": self.time_limit,
            "uavhitch_version": self.uavhitch_version,
            "finished_at": self.finished_at,
        }

    def to_json_line(self) -> str:
        """One line of JSON, ending with a newline."""
        return json.dumps(self.to_dict(), separators=(",", ":"), allow_nan=False) + "\n"

    @classmethod
    def from_dict(cls, row: Mapping[str, Any]) -> RunRecord:
        """Build a record from a parsed row; :class:`InvalidInputError` if malformed."""
        if not isinstance(row, Mapping):
            raise InvalidInputError("a results row must be a JSON object")
        missing = [f for f in ("experiment", "setting", "run", "seed", "status") if f not in row]
        if missing:
            raise InvalidInputError(f"results row lacks field(s) {', '.join(missing)}")
        unknown = sorted(set(row) - set(_ROW_FIELDS))
        if unknown:
            raise InvalidInputError(f"results row has unknown field(s) {', '.join(unknown)}")
        return cls(
            experiment=row["experiment"],
            setting=row["setting"],
            run=row["run"],
            seed=row["seed"],
            status=row["status"],
            metrics=row.get("metrics") or {},
            error=row.get("error"),
            compute_seconds=float(row.get("compute_seconds", 0.0)),
            time_limit=row.get("time_limit"),
            uavhitch_version=row.get("uavhitch_version", ""),
            finished_at=row.get("finished_at", ""),
        )


def _parse_lines(data: bytes, path: Path) -> tuple[list[RunRecord], int]:
    """Parse the file's bytes; return the records and the length of the valid prefix.

    The last line is torn when it lacks its newline or does not parse; any other
    line that does not parse raises :class:`InvalidInputError` naming its number.
    """
    records: list[RunRecord] = []
    lines = data.split(b"\n")
    # ``lines[-1]`` is what follows the last newline: empty for a clean file.
    complete, tail = lines[:-1], lines[-1]
    good_end = 0
    for number, raw in enumerate(complete, start=1):
        is_last = number == len(complete) and not tail
        if not raw.strip():
            good_end += len(raw) + 1
            continue
        try:
            record = RunRecord.from_dict(json.loads(raw))
        except (ValueError, TypeError) as exc:
            if is_last:
                logger.warning("%s: last line %d is torn (%s); ignoring it", path, number, exc)
                return records, good_end
            raise InvalidInputError(f"{path}: line {number} is not a valid row: {exc}") from exc
        records.append(record)
        good_end += len(raw) + 1
    if tail:
        logger.warning(
            "%s: last line %d is torn (%d bytes without a newline); ignoring it",
            path,
            len(complete) + 1,
            len(tail),
        )
    return records, good_end


def load_results(path: str | os.PathLike[str]) -> list[RunRecord]:
    """Read every complete row of a results file, in file order.

    A torn last line is ignored (not repaired: the file is not touched). Later rows
    with the key of an earlier one are kept; :meth:`ResultsFile.latest` keeps the last.

    Raises
    ------
    InvalidInputError
        A line other than the last is not a valid row.
    """
    p = Path(path)
    if not p.exists():
        return []
    records, _ = _parse_lines(p.read_bytes(), p)
    return records


class ResultsFile:
    """An append-only results file, opened for one sweep.

    Opening reads the rows already there and repairs a torn last line by truncating
    the file to its last complete row. :meth:`append` writes one row with a single
    ``write``, then flushes and ``fsync``'s. On POSIX an exclusive lock (``flock``)
    keeps a second sweep from writing to the same file at the same time.

    Parameters
    ----------
    path
        The ``.jsonl`` file; created (with its folder) if missing.
    lock_timeout
        Seconds to wait for the lock held by another process.
    """

    def __init__(self, path: str | os.PathLike[str], *, lock_timeout: float = 5.0) -> None:
        self.path = Path(path)
        self._lock_timeout = float(lock_timeout)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd: int | None = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_APPEND, 0o644)
        try:
            self._lock()
            data = self._read_all()
            records, good_end = _parse_lines(data, self.path)
            if good_end < len(data):
                os.ftruncate(self._fd, good_end)
                os.fsync(self._fd)
                logger.warning(
                    "%s: truncated %d torn byte(s) after row %d",
                    self.path,
                    len(data) - good_end,
                    len(records),
                )
        except BaseException:
            self.close()
            raise
        self._records = records
        self._latest: dict[str, RunRecord] = {}
        for record in records:
            self._latest[record.key] = record

    def _lock(self) -> None:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return
        if self._fd is None:  # pragma: no cover - defensive
            return
        # Workers of a sweep that was just killed may hold the lock for a moment more
        # (they die with it, asynchronously): retry for a few seconds.
        deadline = time.monotonic() + self._lock_timeout
        while True:
            try:
                fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                return
            except BlockingIOError as exc:
                if time.monotonic() >= deadline:
                    raise InvalidInputError(
                        f"{self.path} is in use by another sweep; wait for it or use another --out"
                    ) from exc
                time.sleep(0.05)

    def _read_all(self) -> bytes:
        fd = self._fd
        if fd is None:  # pragma: no cover - defensive
            raise InvalidInputError(f"{self.path} is closed")
        os.lseek(fd, 0, os.SEEK_SET)
        chunks = []
        while chunk := os.read(fd, 1 << 20):
            chunks.append(chunk)
        return b"".join(chunks)

    @property
    def records(self) -> list[RunRecord]:
        """Every row in file order (including rows appended since opening)."""
        return list(self._records)

    def latest(self) -> dict[str, RunRecord]:
        """The last row of every key."""
        return dict(self._latest)

    def __contains__(self, key: object) -> bool:
        return key in self._latest

    def __len__(self) -> int:
        return len(self._records)

    def append(self, record: RunRecord) -> None:
        """Append one row durably (single write, flush, fsync)."""
        if self._fd is None:
            raise InvalidInputError(f"{self.path} is closed")
        data = record.to_json_line().encode()
        written = os.write(self._fd, data)
        if written != len(data):  # pragma: no cover - disk full or similar
            raise OSError(f"{self.path}: short write ({written} of {len(data)} bytes)")
        os.fsync(self._fd)
        self._records.append(record)
        self._latest[record.key] = record

    def close(self) -> None:
        """Close the file (releases the lock); safe to call twice."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> ResultsFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --------------------------------------------------------------------------- summaries


@dataclass(frozen=True)
class MetricSummary:
    """One metric over the successful runs of a setting."""

    n: int
    mean: float
    std: float
    min: float
    max: float


@dataclass(frozen=True)
class SettingSummary:
    """Counts and metric statistics of one setting.

    ``n_total`` counts the runs the sweep asked for; ``n_missing`` those not finished
    yet. Metric statistics cover the ``n_ok`` successful runs only; failed and
    timed-out runs are counted in ``n_failed`` / ``n_timeout`` and so in the rates,
    never silently dropped.
    """

    setting: Mapping[str, Any]
    n_total: int
    n_ok: int
    n_failed: int
    n_timeout: int
    metrics: Mapping[str, MetricSummary]

    @property
    def n_done(self) -> int:
        """Finished runs (ok, failed or timed out)."""
        return self.n_ok + self.n_failed + self.n_timeout

    @property
    def n_missing(self) -> int:
        """Runs not finished yet."""
        return self.n_total - self.n_done

    @property
    def failure_rate(self) -> float:
        """(failed + timeout) / finished; NaN when nothing finished."""
        return (self.n_failed + self.n_timeout) / self.n_done if self.n_done else math.nan

    def mean(self, metric: str) -> float:
        """Mean of ``metric`` over the ok runs; NaN when there are none."""
        s = self.metrics.get(metric)
        return s.mean if s is not None else math.nan

    def ok_fraction(self) -> str:
        """``"n_ok/n_total"``, to print beside every mean."""
        return f"{self.n_ok}/{self.n_total}"


def _stats(values: Sequence[float]) -> MetricSummary:
    n = len(values)
    mean = math.fsum(values) / n
    var = math.fsum((v - mean) ** 2 for v in values) / (n - 1) if n > 1 else 0.0
    return MetricSummary(n=n, mean=mean, std=math.sqrt(var), min=min(values), max=max(values))


def summarize(
    records: Iterable[RunRecord],
    settings: Sequence[Mapping[str, Any]],
    *,
    runs: int,
) -> list[SettingSummary]:
    """Summarise records per setting, in the order of ``settings``.

    Parameters
    ----------
    records
        Finished runs; for a key present more than once, the last one counts.
        Records of settings not in ``settings`` (or with run index ``>= runs``) are
        ignored.
    settings
        The settings of the sweep.
    runs
        Runs per setting that the sweep asked for (``n_total``).

    Returns
    -------
    list of SettingSummary
        Numeric metrics (int or float, not bool) get statistics over the ok runs.
    """
    by_id: dict[str, dict[int, RunRecord]] = {}
    for record in records:
        by_id.setdefault(setting_id(record.setting), {})[record.run] = record
    out = []
    for setting in settings:
        found = by_id.get(setting_id(setting), {})
        chosen = [found[r] for r in sorted(found) if r < runs]
        counts = {s: sum(1 for r in chosen if r.status == s) for s in STATUSES}
        values: dict[str, list[float]] = {}
        for record in chosen:
            if record.status != "ok":
                continue
            for name, value in record.metrics.items():
                if isinstance(value, bool) or not isinstance(value, int | float):
                    continue
                if math.isfinite(value):
                    values.setdefault(name, []).append(float(value))
        out.append(
            SettingSummary(
                setting=dict(setting),
                n_total=runs,
                n_ok=counts["ok"],
                n_failed=counts["failed"],
                n_timeout=counts["timeout"],
                metrics={name: _stats(v) for name, v in sorted(values.items())},
            )
        )
    return out


def iter_by(
    summaries: Sequence[SettingSummary], key: str
) -> Iterator[tuple[Any, list[SettingSummary]]]:
    """Group summaries by the value of one setting key, in first-seen order."""
    groups: dict[str, tuple[Any, list[SettingSummary]]] = {}
    for s in summaries:
        value = s.setting[key]
        groups.setdefault(canonical_json(value), (value, []))[1].append(s)
    yield from groups.values()


def markdown_table(
    header: Sequence[str],
    rows: Sequence[Sequence[Any]],
    *,
    title: str = "",
    notes: Sequence[str] = (),
) -> str:
    """One table as Markdown text (optional ``###`` title and note lines below it)."""
    if any(len(r) != len(header) for r in rows):
        raise InvalidInputError("every table row must have as many cells as the header")
    lines = []
    if title:
        lines += [f"### {title}", ""]
    lines.append("| " + " | ".join(header) + " |")
    lines.append("|" + "|".join("---" for _ in header) + "|")
    lines += ["| " + " | ".join(_cell(c) for c in r) + " |" for r in rows]
    if notes:
        lines.append("")
        lines += list(notes)
    return "\n".join(lines) + "\n"


def write_table(
    header: Sequence[str],
    rows: Sequence[Sequence[Any]],
    *,
    markdown: str | os.PathLike[str] | None = None,
    csv_path: str | os.PathLike[str] | None = None,
    title: str = "",
    notes: Sequence[str] = (),
) -> None:
    """Write one table as Markdown (:func:`markdown_table`) and/or as CSV."""
    text = markdown_table(header, rows, title=title, notes=notes)
    if markdown is not None:
        atomic_write(markdown, text)
    if csv_path is None:
        return
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([[_csv_cell(c) for c in r] for r in rows])
    atomic_write(csv_path, buf.getvalue())


@contextmanager
def saved_figure(
    path: str | os.PathLike[str], nrows: int = 1, ncols: int = 1, **subplots: Any
) -> Iterator[tuple[Any, Any]]:
    """``(figure, axes)`` of ``plt.subplots(nrows, ncols, **subplots)`` (Agg backend),
    laid out tight, saved to ``path`` at 120 dpi and closed when the block ends."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(nrows, ncols, **subplots)
    try:
        yield fig, axes
        fig.tight_layout()
        atomic_savefig(fig, path, dpi=120)
    finally:
        plt.close(fig)


def _cell(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        if math.isnan(value):
            return "—"
        return f"{value:.4g}"
    return str(value)


def _csv_cell(value: Any) -> Any:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return value
