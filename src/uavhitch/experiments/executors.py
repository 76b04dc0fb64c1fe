"""Executors: where the runs of a sweep execute, each under a hard time limit.

Two executors share one interface, ``run(tasks, on_result)``; ``on_result(row)`` is
called in the calling thread once per task, as the task finishes.

:class:`LocalExecutor` (the default)
    A pool of long-lived worker processes of the standard library's
    :mod:`multiprocessing` (``fork`` on POSIX, so workers inherit the parent's imports;
    ``spawn`` elsewhere), one task at a time per worker. The parent knows when each
    task started; when a task passes its time limit the parent kills that worker
    (``SIGKILL``), records the run as ``"timeout"`` and starts a fresh worker, so a
    runaway run (even one stuck in C code) cannot hold the sweep. A worker that dies
    (crash, out of memory) gives a ``"failed"`` row naming its exit code.
    (:class:`concurrent.futures.ProcessPoolExecutor` cannot kill the worker of one
    task without breaking the whole pool, hence this small pool.)

:class:`DaskExecutor`
    Sends every task to a Dask distributed cluster (``dask.distributed.Client``), which
    schedules them, and collects rows with ``as_completed``. Inside the Dask task the
    run executes in a child process that the task kills when the limit passes: a
    forked child (fast) when the worker process may have children, otherwise — Dask's
    nanny starts workers as *daemonic* processes, which :mod:`multiprocessing` does not
    let fork — a fresh Python interpreter (``subprocess``; about a second of start-up per
    run). Set ``distributed.worker.daemon: False`` in the workers' Dask config to get the
    fast path. Either way the Dask worker thread stays free of the runaway run, and the
    row says ``"timeout"``.

Neither executor drops a run: every task gives exactly one row.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import multiprocessing.connection
import os
import pickle
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from uavhitch.errors import DataUnavailableError, InvalidInputError
from uavhitch.experiments.runner import Task, execute_task, failure_row

__all__ = ["DaskExecutor", "LocalExecutor", "run_task_with_limit"]

logger = logging.getLogger(__name__)

Row = dict[str, Any]


def _timeout_message(limit: float) -> str:
    return f"time limit of {limit:g} s passed; the run's process was killed"


def _death_message(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"the run's process died ({name})"
    return f"the run's process died (exit code {exitcode})"


def _default_context() -> multiprocessing.context.BaseContext:
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    return multiprocessing.get_context(method)


# --------------------------------------------------------------------------- local


def _die_with_parent(parent_pid: int) -> None:
    """On Linux, have the kernel kill this worker when the sweep process dies.

    A killed sweep then leaves no worker computing on (nor holding the results
    file's lock, which forked workers share). Elsewhere a worker ends when it next
    finds its pipe closed.
    """
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # pragma: no cover - unusual libc
            pass
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(0)


def _worker_main(
    conn: multiprocessing.connection.Connection,
    parent_end: multiprocessing.connection.Connection,
    parent_pid: int,
) -> None:
    """A local worker: receive tasks, send rows, until told to stop."""
    # Close our copy of the parent's end, so that we see EOF when the parent goes.
    parent_end.close()
    _die_with_parent(parent_pid)
    # Ctrl-C goes to the whole process group; the parent handles it and stops us.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        row = execute_task(task)
        try:
            conn.send(row)
        except (BrokenPipeError, OSError):  # the parent has gone away
            return


@dataclass
class _Slot:
    process: multiprocessing.process.BaseProcess
    conn: multiprocessing.connection.Connection
    task: Task | None = None
    started: float = 0.0
    deadline: float = 0.0


class LocalExecutor:
    """Run tasks in a pool of local worker processes, killing any that pass the limit.

    Parameters
    ----------
    workers
        Worker processes; defaults to ``os.cpu_count()``.
    start_method
        A :mod:`multiprocessing` start method; defaults to ``fork`` where available,
        else ``spawn`` (the runner must then be importable by the workers).
    """

    def __init__(self, workers: int | None = None, *, start_method: str | None = None) -> None:
        if workers is None:
            workers = os.cpu_count() or 1
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise InvalidInputError(f"workers must be an integer >= 1, got {workers!r}")
        self.workers = workers
        self._ctx: Any
        if start_method is None:
            self._ctx = _default_context()
        else:
            try:
                self._ctx = multiprocessing.get_context(start_method)
            except ValueError as exc:
                raise InvalidInputError(f"unknown start method {start_method!r}") from exc

    def _start(self) -> _Slot:
        parent, child = self._ctx.Pipe(duplex=True)
        process = self._ctx.Process(
            target=_worker_main, args=(child, parent, os.getpid()), daemon=True
        )
        process.start()
        child.close()
        return _Slot(process=process, conn=parent)

    @staticmethod
    def _kill(slot: _Slot) -> None:
        with contextlib.suppress(OSError):
            slot.process.kill()
        slot.process.join(timeout=5.0)
        slot.conn.close()

    def run(self, tasks: Sequence[Task], on_result: Callable[[Row], None]) -> None:
        """Run every task; call ``on_result(row)`` in this thread as each finishes."""
        queue = deque(tasks)
        slots = [self._start() for _ in range(min(self.workers, len(queue)))]
        try:
            while True:
                for i, slot in enumerate(slots):
                    if slot.task is None and queue:
                        if not slot.process.is_alive():
                            self._kill(slot)
                            slot = slots[i] = self._start()
                        nxt = queue.popleft()
                        slot.task = nxt
                        slot.started = time.monotonic()
                        slot.deadline = slot.started + nxt.time_limit
                        slot.conn.send(nxt)
                busy = [s for s in slots if s.task is not None]
                if not busy:
                    break
                wait_for = max(0.0, min(s.deadline for s in busy) - time.monotonic())
                waitables: list[Any] = [s.conn for s in busy] + [s.process.sentinel for s in busy]
                multiprocessing.connection.wait(waitables, timeout=wait_for)
                now = time.monotonic()
                for i, slot in enumerate(slots):
                    task = slot.task
                    if task is None:
                        continue
                    row: Row | None = None
                    restart = False
                    if slot.conn.poll():
                        try:
                            row = slot.conn.recv()
                        except (EOFError, OSError):
                            slot.process.join(timeout=5.0)
                            msg = _death_message(slot.process.exitcode)
                            row = failure_row(task, "failed", msg, now - slot.started)
                            restart = True
                    elif not slot.process.is_alive():
                        slot.process.join(timeout=5.0)
                        msg = _death_message(slot.process.exitcode)
                        row = failure_row(task, "failed", msg, now - slot.started)
                        restart = True
                    elif now >= slot.deadline:
                        self._kill(slot)
                        msg = _timeout_message(task.time_limit)
                        row = failure_row(task, "timeout", msg, now - slot.started)
                        restart = True
                    if row is None:
                        continue
                    slot.task = None
                    if restart:
                        self._kill(slot)
                        slots[i] = self._start() if queue else slot
                    on_result(row)
        finally:
            for slot in slots:
                if slot.task is None and slot.process.is_alive():
                    with contextlib.suppress(OSError, BrokenPipeError):
                        slot.conn.send(None)
                    slot.process.join(timeout=2.0)
                self._kill(slot)


# --------------------------------------------------------------------------- dask


def _child_entry(task: Task, conn: multiprocessing.connection.Connection, parent_pid: int) -> None:
    _die_with_parent(parent_pid)
    conn.send(execute_task(task))
    conn.close()


def _can_fork_child() -> bool:
    return (
        "fork" in multiprocessing.get_all_start_methods()
        and not multiprocessing.current_process().daemon
    )


def _run_forked(task: Task) -> Row:
    ctx = multiprocessing.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    process = ctx.Process(target=_child_entry, args=(task, child, os.getpid()), daemon=False)
    start = time.monotonic()
    process.start()
    child.close()
    try:
        if parent.poll(task.time_limit):
            try:
                row: Row = parent.recv()
            except (EOFError, OSError):
                process.join(timeout=5.0)
                row = failure_row(
                    task, "failed", _death_message(process.exitcode), time.monotonic() - start
                )
        else:
            row = failure_row(
                task, "timeout", _timeout_message(task.time_limit), time.monotonic() - start
            )
    finally:
        if process.is_alive():
            process.kill()
        process.join(timeout=5.0)
        parent.close()
    return row


_SUBPROCESS_CODE = (
    "import sys; from uavhitch.experiments.executors import _subprocess_main; "
    "_subprocess_main(sys.argv[1], sys.argv[2])"
)


def _subprocess_main(task_path: str, row_path: str) -> None:
    """Entry point of a run in a fresh interpreter: read the task, write the row."""
    with open(task_path, "rb") as f:
        task = pickle.load(f)
    row = execute_task(task)
    with open(row_path, "wb") as f:
        pickle.dump(row, f)


def _run_subprocess(task: Task) -> Row:
    start = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="uavhitch-run-") as tmp:
        task_path = os.path.join(tmp, "task.pickle")
        row_path = os.path.join(tmp, "row.pickle")
        with open(task_path, "wb") as f:
            pickle.dump(task, f)
        # The child sees this process's import path (e.g. files a Dask client uploaded).
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
        try:
            proc = subprocess.run(
                [sys.executable, "-c", _SUBPROCESS_CODE, task_path, row_path],
                timeout=task.time_limit,
                capture_output=True,
                check=False,
                env=env,
            )
        except subprocess.TimeoutExpired:
            # subprocess.run has killed the child.
            return failure_row(
                task, "timeout", _timeout_message(task.time_limit), time.monotonic() - start
            )
        if proc.returncode != 0 or not os.path.exists(row_path):
            tail = proc.stderr.decode(errors="replace").strip().splitlines()[-1:] or [""]
            message = f"{_death_message(proc.returncode)}: {tail[0]}"
            return failure_row(task, "failed", message[:2000], time.monotonic() - start)
        with open(row_path, "rb") as f:
            row: Row = pickle.load(f)
        return row


def run_task_with_limit(task: Task) -> Row:
    """Run one task in a child process, killed when its time limit passes.

    The Dask task function; usable anywhere. Uses a forked child when this process may
    have children, else a fresh interpreter. Never raises for a failing run.
    """
    if _can_fork_child():
        return _run_forked(task)
    return _run_subprocess(task)


def _import_distributed() -> Any:
    try:
        import dask.distributed as distributed
    except ImportError as exc:
        raise DataUnavailableError(
            "running on a Dask cluster needs dask.distributed: pip install 'uavhitch[dask]'"
        ) from exc
    return distributed


class DaskExecutor:
    """Run tasks on a Dask distributed cluster.

    Parameters
    ----------
    scheduler
        A scheduler address (``"tcp://host:8786"``) or an existing
        ``dask.distributed.Client``. A client made here is closed after the run; a
        given one is left open.
    connect_timeout
        Seconds to wait for the scheduler.
    """

    def __init__(self, scheduler: Any, *, connect_timeout: float = 30.0) -> None:
        self._distributed = _import_distributed()
        if not isinstance(scheduler, str | self._distributed.Client):
            raise InvalidInputError(
                f"scheduler must be an address string or a Client, got {scheduler!r}"
            )
        if isinstance(scheduler, str) and not scheduler:
            raise InvalidInputError("scheduler address is empty")
        self.scheduler = scheduler
        self.connect_timeout = connect_timeout

    def _client(self) -> tuple[Any, bool]:
        if isinstance(self.scheduler, self._distributed.Client):
            return self.scheduler, False
        try:
            client = self._distributed.Client(self.scheduler, timeout=self.connect_timeout)
        except (OSError, TimeoutError) as exc:
            raise DataUnavailableError(
                f"cannot reach the Dask scheduler at {self.scheduler}: {exc}"
            ) from exc
        return client, True

    def run(self, tasks: Sequence[Task], on_result: Callable[[Row], None]) -> None:
        """Submit every task; call ``on_result(row)`` in this thread as each finishes."""
        client, owned = self._client()
        token = uuid.uuid4().hex[:8]
        by_key: dict[str, Task] = {}
        futures = []
        try:
            for i, task in enumerate(tasks):
                key = f"uavhitch-{task.experiment}-{token}-{i}"
                by_key[key] = task
                futures.append(client.submit(run_task_with_limit, task, key=key, pure=False))
            for future in self._distributed.as_completed(futures):
                task = by_key[future.key]
                try:
                    row = future.result()
                except Exception as exc:
                    message = f"Dask task failed: {type(exc).__name__}: {exc}"
                    row = failure_row(task, "failed", message[:2000], 0.0)
                future.release()
                on_result(row)
        finally:
            pending = [f for f in futures if not f.done()]
            if pending:
                with contextlib.suppress(Exception):
                    client.cancel(pending)
            if owned:
                client.close()
