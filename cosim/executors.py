"""Executors: where the runs of a batch run, one process per run at a time.

Both executors take :class:`RunTask` (a run id and a prepared closed loop) and yield
:class:`RunRecord` (status, CSV text, metadata, headline metrics) in completion order. Every
run goes through :func:`run_task`, on either executor, so the same batch gives the same CSV
bytes on both; the caller (:func:`cosim.batch.run_batch`) writes the files.

:class:`LocalPool` (the default) keeps one persistent worker process per core, each fed one task
at a time over its own pipe. Start-up is paid once per worker, not per run (importing the
package and FMPy costs about as much as ten paper runs). A worker that dies, from a segfault or
an abort() inside an FMU, takes only its own run down: that run is recorded as failed with the
signal, the worker is replaced, the others go on. ``concurrent.futures.ProcessPoolExecutor``
cannot do this: one dead worker breaks the whole pool. Workers start from a ``forkserver`` that
has imported the package once (``spawn`` where there is none), so a replacement starts in
milliseconds, and no worker inherits the parent's threads or other workers' pipe ends (with
plain ``fork`` a worker would hold its siblings' pipes open and hide their deaths).

:class:`DaskExecutor` submits the same tasks to a ``dask.distributed`` cluster. Workers need no
shared filesystem: the client reads each distinct FMU file once and sends its bytes, keyed by
sha256, in a worker plugin (:mod:`cosim.dask_worker`), so that workers started later get them too;
a worker writes them into its cache (``<fmu cache>/by-sha256/<sha256>/<file>``) if absent and
points the prepared run at that copy. Results (CSV text and metadata) come back to the
client; the metadata names the client's FMU path, so it does not depend on where a run ran. A
worker killed by a crashing FMU is restarted by its nanny; the run is reported failed (on a
``--dask-local`` cluster after a second death, so that a run that only shared the dying worker
is retried and completes; on an existing cluster after the scheduler's ``allowed-failures``).
"""

from __future__ import annotations

import hashlib
import logging
import math
import multiprocessing
import os
import signal
import time
import uuid
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any, Protocol

import pandas as pd

# Imported at module level on purpose: the forkserver preloads this module, so every worker
# forked from it starts with the package, numpy, scipy and FMPy already imported.
from cosim.closed_loop import Prepared, run_prepared
from cosim.errors import CosimError
from cosim.metrics import headline_metrics
from cosim.recorder import csv_text
from cosim.results import Result

__all__ = ["DaskExecutor", "Executor", "LocalPool", "RunRecord", "RunTask", "death_reason", "default_workers", "run_task"]

logger = logging.getLogger(__name__)


@dataclass
class RunTask:
    """What an executor runs: a prepared scenario under its run id."""

    run_id: str
    prepared: Prepared


@dataclass
class RunRecord:
    """How a run ended.

    Parameters
    ----------
    run_id
        The run's id.
    status
        ``complete``; ``incomplete`` (the master stopped early: rows so far are kept); or
        ``failed`` (no rows: an exception, or the worker process died).
    error
        Why it is not complete; empty when complete.
    wall_time_s
        Time in the worker from start to CSV text, or until the worker died.
    csv_text, metadata
        The CSV and the metadata of the recorder, absent for failed runs.
    metrics
        :func:`cosim.metrics.headline_metrics` of the recorded rows.
    """

    run_id: str
    status: str
    error: str = ""
    wall_time_s: float = math.nan
    csv_text: str | None = None
    metadata: dict[str, Any] | None = None
    metrics: dict[str, float] | None = None


def _metrics(columns: list[str], data: Any, metadata: dict[str, Any]) -> dict[str, float]:
    if len(data) < 2:
        return {}
    frame = pd.DataFrame(data, columns=["time", *columns])
    csv = Path(metadata.get("scenario", {}).get("output", {}).get("csv", "<memory>"))
    try:
        return headline_metrics(Result(data=frame, metadata=metadata, path=csv))
    except Exception as error:  # noqa: BLE001 - a metric must not cost the run its rows
        logger.warning("%s: headline metrics failed: %s", metadata.get("name"), error)
        return {}


def run_task(task: RunTask) -> RunRecord:
    """Run one prepared scenario and return its record (never raises for a failing run)."""
    began = time.perf_counter()
    try:
        outcome = run_prepared(task.prepared)
        result = outcome.result
        text = csv_text(outcome.columns, result.data)
        metrics = _metrics(outcome.columns, result.data, outcome.metadata)
    except CosimError as error:
        return RunRecord(task.run_id, "failed", str(error), time.perf_counter() - began)
    except Exception as error:  # noqa: BLE001 - one run's bug must not stop the batch
        return RunRecord(task.run_id, "failed", f"{type(error).__name__}: {error}", time.perf_counter() - began)
    complete = result.status == "complete"
    return RunRecord(
        task.run_id,
        "complete" if complete else "incomplete",
        "" if complete else (result.reason or "stopped early"),
        time.perf_counter() - began,
        text,
        outcome.metadata,
        metrics,
    )


class Executor(Protocol):
    """What :func:`cosim.batch.run_batch` needs of an executor (used as a context manager)."""

    def describe(self) -> str: ...

    def map_unordered(self, tasks: Sequence[RunTask]) -> Iterator[RunRecord]: ...

    def __enter__(self) -> Executor: ...

    def __exit__(self, *exc: object) -> None: ...


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def death_reason(exitcode: int | None) -> str:
    """Why a worker process ended, from its exit code (negative: the signal that killed it)."""
    if exitcode is None:
        return "worker process died (exit status unknown)"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = str(-exitcode)
        return f"worker process died (signal {name})"
    return f"worker process died (exit code {exitcode})"


# --------------------------------------------------------------------------------- local pool


def _log_levels() -> dict[str, int]:
    names = ("", "cosim.fmu")
    return {name: logging.getLogger(name).getEffectiveLevel() for name in names}


def _worker_main(conn: Any, log_levels: dict[str, int]) -> None:
    """A worker's loop: receive a task, run it, send the record; None or a closed pipe ends it."""
    # Ctrl-C reaches the whole process group; the parent decides what an interrupt means.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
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
        except Exception as error:  # noqa: BLE001 - e.g. metadata that does not pickle
            conn.send(RunRecord(task.run_id, "failed", f"result could not be sent back: {error}", record.wall_time_s))


@dataclass(eq=False)
class _Worker:
    process: Any
    conn: Any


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

    def __init__(self, *, workers: int | None = None, start_method: str | None = None) -> None:
        if workers is not None and workers < 1:
            raise ValueError(f"workers: expected a number >= 1 but found {workers}")
        if start_method == "fork":
            raise ValueError("start_method: expected 'forkserver' or 'spawn'; 'fork' would hide worker deaths")
        self.workers = workers or default_workers()
        self._context = _context(start_method)
        self._idle: list[_Worker] = []
        self._all: list[_Worker] = []
        self.started = 0  # worker processes started, replacements included

    def describe(self) -> str:
        return f"local process pool, {self.workers} worker{'s' if self.workers > 1 else ''}"

    def _spawn(self) -> _Worker:
        parent_end, child_end = self._context.Pipe(duplex=True)
        process = self._context.Process(
            target=_worker_main, args=(child_end, _log_levels()), name="cosim-batch-worker", daemon=True
        )
        process.start()
        child_end.close()  # so that the worker's death reads as EOF here
        worker = _Worker(process, parent_end)
        self._all.append(worker)
        self.started += 1
        return worker

    def start(self, count: int | None = None) -> None:
        """Start ``count`` (default all) workers now rather than on first use."""
        while len(self._all) < min(count or self.workers, self.workers):
            self._idle.append(self._spawn())

    def _discard(self, worker: _Worker) -> None:
        worker.conn.close()
        if worker.process.is_alive():
            worker.process.kill()
        worker.process.join(timeout=5)
        self._all.remove(worker)
        if worker in self._idle:
            self._idle.remove(worker)

    def _collect(self, worker: _Worker, task: RunTask, began: float) -> RunRecord:
        try:
            if worker.conn.poll():
                record = worker.conn.recv()
                self._idle.append(worker)
                return record
        except (EOFError, OSError):
            pass
        worker.process.join(timeout=5)
        reason = death_reason(worker.process.exitcode)
        self._discard(worker)
        logger.info("run %s: %s", task.run_id, reason)
        return RunRecord(task.run_id, "failed", reason, time.perf_counter() - began)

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

    def map_unordered(self, tasks: Sequence[RunTask]) -> Iterator[RunRecord]:
        """Run the tasks, at most ``workers`` at a time, yielding records as they finish."""
        pending = deque(tasks)
        busy: dict[_Worker, tuple[RunTask, float]] = {}
        self._dispatch(pending, busy)
        while busy:
            ready = set(wait([w.conn for w in busy] + [w.process.sentinel for w in busy]))
            finished = []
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


# ------------------------------------------------------------------------------------ Dask


class DaskExecutor:
    """Runs on a ``dask.distributed`` cluster: an existing one, or a LocalCluster to try it out.

    Parameters
    ----------
    scheduler
        Address of an existing scheduler (``tcp://host:8786``).
    local_workers
        Otherwise, start a LocalCluster of this many worker processes, one thread each.
    """

    def __init__(self, *, scheduler: str | None = None, local_workers: int | None = None) -> None:
        if (scheduler is None) == (local_workers is None):
            raise ValueError("DaskExecutor: give exactly one of scheduler or local_workers")
        if local_workers is not None and local_workers < 1:
            raise ValueError(f"local_workers: expected a number >= 1 but found {local_workers}")
        self.scheduler = scheduler
        self.local_workers = local_workers
        self.client: Any = None
        self._cluster: Any = None
        self._digests: dict[str, str] = {}

    def describe(self) -> str:
        if self.client is None:
            return "Dask (not connected)"
        workers = len(self.client.scheduler_info().get("workers", {}))
        where = self.scheduler or "LocalCluster"
        return f"Dask {where}, {workers} worker{'s' if workers != 1 else ''}"

    def __enter__(self) -> DaskExecutor:
        try:
            import dask
            from distributed import Client, LocalCluster
        except ImportError:
            raise CosimError("the Dask executor needs dask.distributed: pip install 'auv-cosim[dask]'") from None
        # Dask logs every worker start and loss, and a task lost with a worker as an error; a
        # run's death is in its record, so Dask's lines show only on request (cosim -v).
        if logging.getLogger().getEffectiveLevel() > logging.INFO:
            logging.getLogger("distributed").setLevel(logging.CRITICAL)
        if self.scheduler is not None:
            try:
                self.client = Client(self.scheduler, timeout="15s")
            except (OSError, TimeoutError) as error:
                raise CosimError(f"--scheduler {self.scheduler}: cannot connect: {error}") from None
            return self
        # One task per worker thread, none queued behind it, and one death enough to call a
        # run failed: the run on a worker that died is then the one that killed it. Dask's
        # statistical profiler samples the task thread every 10 ms; off, a run is 15 % faster.
        settings = {
            "distributed.scheduler.allowed-failures": 0,
            "distributed.scheduler.worker-saturation": 1.0,
            "distributed.worker.profile.enabled": False,
        }
        with dask.config.set(settings):
            self._cluster = LocalCluster(
                n_workers=self.local_workers, threads_per_worker=1, processes=True,
                dashboard_address=None, silence_logs=logging.ERROR,
            )
        self.client = Client(self._cluster)
        return self

    def __exit__(self, *exc: object) -> None:
        if self.client is not None:
            self.client.close()
        if self._cluster is not None:
            self._cluster.close()
        self.client = self._cluster = None

    def _sha256(self, path: Path) -> str:
        key = str(path)
        if key not in self._digests:
            digest = hashlib.sha256()
            with open(path, "rb") as handle:
                for chunk in iter(lambda: handle.read(1 << 20), b""):
                    digest.update(chunk)
            self._digests[key] = digest.hexdigest()
        return self._digests[key]

    def _fmu_refs(self, tasks: Sequence[RunTask]) -> tuple[list[dict[str, tuple[str, str, str]]], dict[str, tuple[str, bytes]]]:
        """Each task's FMUs by (sha256, file name, client path), and the bytes of each distinct one."""
        refs, blobs = [], {}
        for task in tasks:
            fmus: dict[str, tuple[str, str, str]] = {}
            for role, path in (("plant", task.prepared.plant_fmu), ("disturbance", task.prepared.wave_fmu)):
                if path is None:
                    continue
                sha = self._sha256(Path(path))
                if sha not in blobs:  # each distinct FMU is read once
                    blobs[sha] = (Path(path).name, Path(path).read_bytes())
                fmus[role] = (sha, Path(path).name, str(path))
            refs.append(fmus)
        return refs, blobs

    def map_unordered(self, tasks: Sequence[RunTask]) -> Iterator[RunRecord]:
        """Submit every task, yielding records as they finish."""
        from distributed import as_completed
        from distributed.scheduler import KilledWorker

        from cosim.dask_worker import FmuCache, run_on_dask_worker

        client = self.client
        refs, blobs = self._fmu_refs(tasks)
        plugin = "cosim-fmus-" + hashlib.sha256("".join(sorted(blobs)).encode()).hexdigest()[:16]
        client.register_plugin(FmuCache(blobs), name=plugin)
        # On a LocalCluster a death fails every run on that worker at once; one retry clears a
        # run that merely shared the worker, while a run that crashes it fails again.
        retries = 1 if self._cluster is not None else 0

        def submit(task: RunTask, fmus: dict[str, tuple[str, str, str]]) -> Any:
            key = f"cosim-run-{task.run_id}-{uuid.uuid4().hex[:8]}"
            return client.submit(run_on_dask_worker, task, fmus, key=key)

        futures = {submit(t, f): (t, f, 0) for t, f in zip(tasks, refs)}
        completed = as_completed(list(futures))
        try:
            for future in completed:
                task, fmus, attempt = futures.pop(future)
                try:
                    record = future.result()
                except KilledWorker as error:
                    if attempt < retries:
                        again = submit(task, fmus)
                        futures[again] = (task, fmus, attempt + 1)
                        completed.add(again)
                        continue
                    where = getattr(error.last_worker, "address", "a Dask worker")
                    reason = f"worker process died (Dask worker {where} lost while running it; its log has the signal)"
                    record = RunRecord(task.run_id, "failed", reason)
                except Exception as error:  # noqa: BLE001 - the task itself never raises; this is Dask
                    record = RunRecord(task.run_id, "failed", f"{type(error).__name__}: {error}")
                future.release()
                yield record
        finally:
            if futures:
                client.cancel(list(futures))
            try:
                client.unregister_worker_plugin(plugin)
            except Exception:  # noqa: BLE001 - a closing cluster may already have forgotten it
                pass
