"""Executors: where the runs of a batch run, one process per run at a time.

Both executors take :class:`RunTask` (a run id and a prepared closed loop) and yield
:class:`RunRecord` (status, headline metrics, and the CSV text and metadata unless the worker
wrote the files itself) in completion order. Every run goes through :func:`run_task`, on either
executor, so the same batch gives the same CSV bytes on both. A local worker streams its run's
files to the output directory as the run goes (``RunTask.batch_info`` set); a Dask worker, which
may not share the disk, sends them back for :func:`cosim.batch.loop.run_batch` to write.

- :class:`cosim.batch.executors.local.LocalPool` (the default): persistent worker processes on
  this machine, each replaced when an FMU crashes it;
- :class:`cosim.batch.executors.dask.DaskExecutor`: a ``dask.distributed`` cluster, FMUs sent by
  content.
"""

from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from cosim.errors import CosimError
from cosim.post.metrics import headline_metrics
from cosim.sim.closed_loop import run_prepared, run_to_files
from cosim.sim.master import RunResult
from cosim.sim.prepare import Prepared
from cosim.sim.result_files import Result, csv_text
from cosim.sim.time_limits import kill_deadline, killed_reason, signal_name, timeout_reason

__all__ = [
    "Executor",
    "RunRecord",
    "RunTask",
    "death_reason",
    "default_workers",
    "kill_deadline",
    "killed_reason",
    "run_task",
    "timeout_reason",
]

logger = logging.getLogger(__name__)


@dataclass
class RunTask:
    """What an executor runs: a prepared scenario under its run id.

    ``timeout`` is the wall-clock limit of the run in seconds (None: none), enforced by the
    process that runs it (the master: :func:`run_task`) and by the executor (:func:`kill_deadline`).
    """

    run_id: str
    prepared: Prepared
    timeout: float | None = None
    #: Where the worker writes the run's CSV and JSON itself (None: it sends them back), and the
    #: ``batch`` entry of its metadata but for ``wall_time_s`` and ``metrics``.
    csv: Path | None = None
    batch_info: dict[str, Any] | None = None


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
        The CSV and the metadata of the recorder, absent for failed runs and for runs whose
        worker wrote them (``written``).
    metrics
        :func:`cosim.post.metrics.headline_metrics` of the recorded rows.
    written
        The worker wrote the run's files itself.
    """

    run_id: str
    status: str
    error: str = ""
    wall_time_s: float = math.nan
    csv_text: str | None = None
    metadata: dict[str, Any] | None = None
    metrics: dict[str, float] | None = None
    written: bool = False


def _metrics(columns: list[str], data: Any, metadata: dict[str, Any]) -> dict[str, float]:
    if len(data) < 2:
        return {}
    csv = Path(metadata.get("scenario", {}).get("output", {}).get("csv", "<memory>"))
    try:
        return headline_metrics(Result.from_arrays(list(columns), data, metadata, csv))
    except Exception as error:
        logger.warning("%s: headline metrics failed: %s", metadata.get("name"), error)
        return {}


def run_task(task: RunTask) -> RunRecord:
    """Run one prepared scenario and return its record (never raises for a failing run).

    The task's time limit is the master's (:meth:`cosim.sim.master.Master.run`): armed over the
    set-up and the steps only, so that a run past it stops between two steps and comes back
    incomplete with its rows, and writing its files is never cut short. (A run stuck inside an
    FMU call does not see the signal until the call returns; the executor kills such a run's
    process at :func:`kill_deadline`.)
    """
    began = time.perf_counter()
    found: dict[str, Any] = {}

    def annotate(metadata: dict[str, Any], result: RunResult, headline: dict[str, float]) -> None:
        # The worker writes the files: the metrics were summed as the rows went to them.
        found["metrics"] = headline
        found["wall_time_s"] = time.perf_counter() - began  # what the metadata and the summary say
        metadata["batch"] = {**(task.batch_info or {}), "wall_time_s": found["wall_time_s"], "metrics": found["metrics"]}

    try:
        if task.csv is not None:
            outcome = run_to_files(task.prepared, csv=task.csv, annotate=annotate, timeout=task.timeout)
            text, metadata, metrics = None, None, found["metrics"]
        else:
            outcome = run_prepared(task.prepared, timeout=task.timeout)
            text = csv_text(outcome.columns, outcome.result.data)
            metadata, metrics = outcome.metadata, _metrics(outcome.columns, outcome.result.data, outcome.metadata)
        result = outcome.result
    except CosimError as error:
        return RunRecord(task.run_id, "failed", str(error), time.perf_counter() - began)
    except Exception as error:
        return RunRecord(task.run_id, "failed", f"{type(error).__name__}: {error}", time.perf_counter() - began)
    complete = result.status == "complete"
    return RunRecord(
        task.run_id,
        "complete" if complete else "incomplete",
        "" if complete else (result.reason or "stopped early"),
        found.get("wall_time_s", time.perf_counter() - began),
        text,
        metadata,
        metrics,
        written=text is None,
    )


class Executor(Protocol):
    """What :func:`cosim.batch.run_batch` needs of an executor (used as a context manager)."""

    #: Its workers share this machine's disk: they write each run's files themselves.
    writes_files: bool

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
    return f"worker process died ({signal_name(exitcode)})"
