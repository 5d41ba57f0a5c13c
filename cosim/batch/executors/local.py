"""The local executor: persistent worker processes on this machine, replaced when one dies.

:class:`LocalPool` keeps one persistent worker process per core, each fed one task at a time over
its own pipe. Start-up is paid once per worker, not per run (importing the package and FMPy
costs about as much as ten paper runs). A worker that dies, from a segfault or an abort() inside
an FMU, takes only its own run down: that run is recorded as failed with the signal, the worker
is replaced, the others go on. ``concurrent.futures.ProcessPoolExecutor`` cannot do this: one
dead worker breaks the whole pool. A run with a time limit is stopped by its worker at the limit
(its rows kept, incomplete) and, if it does not answer by
:func:`~cosim.batch.executors.kill_deadline`, its worker is killed and replaced the same way. Workers start from a ``forkserver`` that has imported the
package once (``spawn`` where there is none), so a replacement starts in milliseconds, and no
worker inherits the parent's threads or other workers' pipe ends (with plain ``fork`` a worker
would hold its siblings' pipes open and hide their deaths).
"""

from __future__ import annotations

import contextlib
import faulthandler
import logging
import multiprocessing
import shutil
import signal
import tempfile
import time
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import wait
from typing import Any

# Imported at module level on purpose: the forkserver preloads this module, so every worker
# forked from it starts with the package, numpy, scipy and FMPy already imported.
from cosim.batch.executors import RunRecord, RunTask, death_reason, default_workers, kill_deadline, killed_reason, run_task
from cosim.fmu.slave import share_extractions
from cosim.sim.result_files import partial_files

__all__ = ["LocalPool"]

logger = logging.getLogger(__name__)


def _log_levels() -> dict[str, int]:
    names = ("", "cosim.fmu.slave")
    return {name: logging.getLogger(name).getEffectiveLevel() for name in names}


def _worker_main(conn: Any, log_levels: dict[str, int], scratch: str) -> None:
    """A worker's loop: receive a task, run it, send the record; None or a closed pipe ends it.

    Its FMUs are extracted once into ``scratch`` and shared by all its runs; the parent removes
    ``scratch`` when the worker ends, however it ends.
    """
    # Ctrl-C reaches the whole process group; the parent decides what an interrupt means.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # A crash is reported by the parent (the signal, the run); Python's own dump of it (pytest
    # and PYTHONFAULTHANDLER turn it on) would only add a traceback of the worker loop.
    faulthandler.disable()
    tempfile.tempdir = scratch
    share_extractions()
    logging.basicConfig(level=log_levels.get("", logging.WARNING), format="%(message)s")
    for name, level in log_levels.items():
        logging.getLogger(name).setLevel(level)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        record = run_task(task)
        try:
            conn.send(record)
        except (BrokenPipeError, EOFError, OSError):
            return  # the parent is gone
        except Exception as error:
            conn.send(RunRecord(task.run_id, "failed", f"result could not be sent back: {error}", record.wall_time_s))


@dataclass(eq=False)
class _Worker:
    process: Any
    conn: Any
    scratch: str  # its temporary folder (extracted FMUs), removed with it
    task: RunTask | None = None  # the run it is on


@contextlib.contextmanager
def _children_allowed() -> Iterator[None]:
    """Let a daemonic process (a Dask worker runs as one) start a worker process.

    multiprocessing refuses children to daemonic processes, since they would be orphaned when
    their parent is killed. A worker here ends by itself when its pipe closes, so the refusal is
    lifted while it starts (the flag is multiprocessing's private ``_config``).
    """
    config = getattr(multiprocessing.current_process(), "_config", {})
    daemonic = config.get("daemon")
    config["daemon"] = False
    try:
        yield
    finally:
        if daemonic is None:
            config.pop("daemon", None)
        else:
            config["daemon"] = daemonic


def _context(start_method: str | None) -> Any:
    methods = multiprocessing.get_all_start_methods()
    method = start_method or ("forkserver" if "forkserver" in methods else "spawn")
    context = multiprocessing.get_context(method)
    if method == "forkserver":
        context.set_forkserver_preload([__name__])
    return context


class LocalPool:
    """Persistent worker processes on this machine, replaced when one dies.

    Parameters
    ----------
    workers
        Number of processes; default all cores (:func:`default_workers`).
    start_method
        ``forkserver`` (default where available) or ``spawn``. Not ``fork``: see the module
        docstring.
    """

    writes_files = True  # a worker streams its run's CSV to the output directory

    def __init__(self, *, workers: int | None = None, start_method: str | None = None) -> None:
        if workers is not None and workers < 1:
            raise ValueError(f"workers: expected a number >= 1 but found {workers}")
        if start_method == "fork":
            raise ValueError("start_method: expected 'forkserver' or 'spawn'; 'fork' would hide worker deaths")
        self.workers = workers or default_workers()
        self._context = _context(start_method)
        self._idle: list[_Worker] = []
        self._all: list[_Worker] = []

    def describe(self) -> str:
        return f"local process pool, {self.workers} worker{'s' if self.workers > 1 else ''}"

    def _spawn(self) -> _Worker:
        parent_end, child_end = self._context.Pipe(duplex=True)
        scratch = tempfile.mkdtemp(prefix="cosim-worker-")
        process = self._context.Process(
            target=_worker_main, args=(child_end, _log_levels(), scratch), name="cosim-batch-worker", daemon=True
        )
        with _children_allowed():
            process.start()
        child_end.close()  # so that the worker's death reads as EOF here
        worker = _Worker(process, parent_end, scratch)
        self._all.append(worker)
        return worker

    def _discard(self, worker: _Worker) -> None:
        """Stop a worker and remove what it leaves: its scratch folder, and the half-written
        result of the run it was on (a failed run keeps no files)."""
        task = worker.task
        worker.conn.close()
        if worker.process.is_alive():
            worker.process.kill()
        worker.process.join(timeout=5)
        shutil.rmtree(worker.scratch, ignore_errors=True)
        if task is not None and task.csv is not None and worker.process.pid is not None:
            for partial in partial_files(task.csv, worker.process.pid):
                partial.unlink(missing_ok=True)
        self._all.remove(worker)
        if worker in self._idle:
            self._idle.remove(worker)

    def _collect(self, worker: _Worker, task: RunTask, began: float) -> RunRecord:
        try:
            if worker.conn.poll():
                record = worker.conn.recv()
                worker.task = None
                self._idle.append(worker)
                return record
        except (EOFError, OSError):
            pass
        worker.process.join(timeout=5)
        reason = death_reason(worker.process.exitcode)
        self._discard(worker)
        logger.info("run %s: %s", task.run_id, reason)
        return RunRecord(task.run_id, "failed", reason, time.perf_counter() - began)

    def _kill_overdue(self, busy: dict[_Worker, tuple[RunTask, float]], ready: set[Any]) -> list[RunRecord]:
        """Kill the workers whose run is past its :func:`kill_deadline` and has not answered."""
        now = time.perf_counter()
        records = []
        for worker, (task, began) in list(busy.items()):
            if task.timeout is None or worker.conn in ready or worker.process.sentinel in ready:
                continue
            if now - began >= kill_deadline(task.timeout):
                del busy[worker]
                self._discard(worker)
                logger.info("run %s: killed past its time limit", task.run_id)
                records.append(RunRecord(task.run_id, "failed", killed_reason(task.timeout), now - began))
        return records

    def _dispatch(self, pending: deque[RunTask], busy: dict[_Worker, tuple[RunTask, float]]) -> None:
        """Give pending tasks to idle workers (starting workers up to ``workers``)."""
        while pending and len(busy) < self.workers:
            worker = self._idle.pop() if self._idle else self._spawn()
            task = pending.popleft()
            try:
                worker.conn.send(task)
            except (BrokenPipeError, OSError):  # died while idle: its task goes to another
                self._discard(worker)
                pending.appendleft(task)
                continue
            busy[worker] = (task, time.perf_counter())
            worker.task = task

    def map_unordered(self, tasks: Sequence[RunTask]) -> Iterator[RunRecord]:
        """Run the tasks, at most ``workers`` at a time, yielding records as they finish."""
        pending = deque(tasks)
        busy: dict[_Worker, tuple[RunTask, float]] = {}
        self._dispatch(pending, busy)
        while busy:
            deadlines = [began + kill_deadline(t.timeout) for t, began in busy.values() if t.timeout is not None]
            patience = max(0.0, min(deadlines) - time.perf_counter()) if deadlines else None
            ready = set(wait([w.conn for w in busy] + [w.process.sentinel for w in busy], timeout=patience))
            finished = self._kill_overdue(busy, ready)
            for worker in [w for w in busy if w.conn in ready or w.process.sentinel in ready]:
                task, began = busy.pop(worker)
                finished.append(self._collect(worker, task, began))
            # Idle workers get their next task before the caller spends time writing results.
            self._dispatch(pending, busy)
            yield from finished

    def close(self) -> None:
        """Ask every worker to finish and wait for it; kill those that do not."""
        for worker in self._all:
            try:
                worker.conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        for worker in list(self._all):
            worker.process.join(timeout=5)
            self._discard(worker)

    def terminate(self) -> None:
        """Stop every worker now (an interrupted batch: their runs are not written)."""
        for worker in list(self._all):
            self._discard(worker)

    def __enter__(self) -> LocalPool:
        return self

    def __exit__(self, exc_type: object, *rest: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.terminate()
