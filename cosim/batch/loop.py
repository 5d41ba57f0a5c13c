"""The resumable run loop of a batch: skip what is complete on disk, run the rest, write as they finish."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.batch.executors import RunRecord, RunTask
from cosim.batch.lock import hold_output_dir
from cosim.batch.runs import Batch, Run
from cosim.batch.summary import write_summary
from cosim.files import atomic_write
from cosim.sim.result_files import metadata_text, result_paths

__all__ = ["BatchOutcome", "Progress", "batch_info", "existing_record", "run_batch", "write_record"]


def existing_record(run: Run, *, complete: bool = True) -> Any:
    """The record of a run on disk with the same run id, else None: complete (the default), or
    the incomplete one an earlier invocation left (its CSV and JSON both written)."""
    csv, meta = result_paths(run.csv, complete=complete)
    if not (csv.is_file() and meta.is_file()):
        return None
    try:
        metadata = json.loads(meta.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    info = metadata.get("batch") if isinstance(metadata, dict) else None
    status = "complete" if complete else "incomplete"
    if metadata.get("status") != status or not isinstance(info, dict) or info.get("run_id") != run.run_id:
        return None
    reason = "" if complete else str(metadata.get("reason") or "stopped early")
    return RunRecord(run.run_id, status, reason, float(info.get("wall_time_s", math.nan)), metrics=info.get("metrics") or {})


def batch_info(batch: Batch, run: Run) -> dict[str, Any]:
    """The ``batch`` entry of a run's metadata, but for ``wall_time_s`` and ``metrics``."""
    return {
        "run_id": run.run_id,
        "file": str(batch.path),
        "index": run.spec.index,
        "case": run.spec.case,
        "sample": run.spec.sample,
        "overrides": {k: v for k, v in run.spec.overrides},
    }


def write_record(batch: Batch, run: Run, record: Any) -> None:
    """Write a finished run's CSV, then its JSON (each atomically), unless its worker did."""
    if record.written or record.csv_text is None or record.metadata is None:
        return  # written by the worker, or the run died or failed before it had rows
    complete = record.status == "complete"
    metadata = dict(record.metadata)
    metadata["batch"] = {**batch_info(batch, run), "wall_time_s": record.wall_time_s, "metrics": record.metrics or {}}
    csv, meta = result_paths(run.csv, complete=complete)
    atomic_write(csv, record.csv_text)
    atomic_write(meta, metadata_text(metadata))
    if complete:  # an earlier failure of the same run is superseded
        for stale in result_paths(run.csv, complete=False):
            stale.unlink(missing_ok=True)


@dataclass
class Progress:
    """What a progress display is told after each run.

    Parameters
    ----------
    done, total
        Runs finished (including skipped) and in the batch.
    run, record
        The run just finished and how it ended.
    skipped
        True if it was complete on disk from an earlier invocation.
    """

    done: int
    total: int
    run: Run
    record: Any
    skipped: bool


@dataclass
class BatchOutcome:
    """How a batch ended: records by run id, and counts."""

    batch: Batch
    records: dict[str, Any]
    executed: int
    skipped: int
    summary_path: Path
    wall_time_s: float
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return all(r.status == "complete" for r in self.records.values()) and len(self.records) == len(self.batch.runs)


def _remove_stale_partials(directory: Path) -> None:
    # A killed writer leaves '.<name>.<pid>.partial' behind; they never look complete, but clutter.
    if directory.is_dir():
        for stale in directory.glob(".*.partial"):
            stale.unlink(missing_ok=True)


def run_batch(
    batch: Batch,
    executor: Any,
    *,
    force: bool = False,
    progress: Callable[[Progress], None] | None = None,
    timeout: float | None = None,
    summary_every: int = 10,
    summary_interval_s: float = 10.0,
) -> BatchOutcome:
    """Run the runs of a batch that are not complete yet, writing results as they arrive.

    The output directory is held locked (:mod:`cosim.batch.lock`) for the whole call. The
    summary is first rebuilt from the run files on disk (after a ``kill -9`` it lagged behind
    them), then rewritten atomically every ``summary_every`` runs (less often when it is so long
    that rewriting it would take more than ~5 % of the time) or ``summary_interval_s`` seconds,
    and at the end, also when interrupted (the runs not finished say ``pending``, or what an
    earlier invocation left of them).

    Parameters
    ----------
    batch
        From :func:`load_batch`.
    executor
        A :class:`cosim.batch.executors.Executor` (local pool or Dask), already entered.
    force
        Run every run again, even those complete on disk.
    progress
        Called after each run (skipped ones first).
    timeout
        Each run's wall-clock limit in seconds, instead of the batch file's ``timeout``; a run
        past it is stopped and recorded incomplete (or failed) with the reason.

    Raises
    ------
    InputError
        Another batch holds the output directory.
    """
    with hold_output_dir(batch.output_dir, what=f"{batch.path}: output.dir"):
        return _run_batch(
            batch, executor, force, progress, timeout if timeout is not None else batch.timeout, summary_every, summary_interval_s
        )


def _run_batch(
    batch: Batch,
    executor: Any,
    force: bool,
    progress: Callable[[Progress], None] | None,
    timeout: float | None,
    summary_every: int,
    summary_interval_s: float,
) -> BatchOutcome:
    began = time.perf_counter()
    _remove_stale_partials(batch.output_dir)
    records: dict[str, Any] = {}
    by_id = {run.run_id: run for run in batch.runs}
    todo: list[Run] = []
    done = 0
    for run in batch.runs:
        record = None if force else existing_record(run)
        if record is None:
            todo.append(run)
            earlier = None if force else existing_record(run, complete=False)
            if earlier is not None:  # shown in the summary until the run is redone
                records[run.run_id] = earlier
            continue
        records[run.run_id] = record
        done += 1
        if progress:
            progress(Progress(done, len(batch.runs), run, record, True))
    skipped = done
    write_summary(batch, records)
    last_write, since_write, cost = time.monotonic(), 0, 0.0
    local = getattr(executor, "writes_files", False)
    received: set[str] = set()
    try:
        tasks = [RunTask(run.run_id, run.prepared, timeout, run.csv if local else None, batch_info(batch, run)) for run in todo]
        for record in executor.map_unordered(tasks):
            run = by_id[record.run_id]
            write_record(batch, run, record)
            record.csv_text = None  # the text is on disk now; keep the batch's memory flat
            record.metadata = None
            records[run.run_id] = record
            received.add(run.run_id)
            done += 1
            since_write += 1
            if progress:
                progress(Progress(done, len(batch.runs), run, record, False))
            # Every few runs, but a summary of thousands of rows is not free: at most ~5 % of
            # the time goes into rewriting it, and at least every summary_interval_s.
            now = time.monotonic()
            if (since_write >= summary_every and now - last_write >= 20 * cost) or now - last_write >= summary_interval_s:
                write_summary(batch, records)
                last_write, since_write = time.monotonic(), 0
                cost = last_write - now
    except BaseException:
        # Interrupted: stop the workers first, so that none writes a run after the summary.
        stop = getattr(executor, "terminate", None)
        if stop is not None:
            stop()
        raise
    finally:
        if local:  # runs a worker wrote but whose record never arrived (an interrupt) count too
            for run in todo:
                if run.run_id not in received and (found := existing_record(run)) is not None:
                    records[run.run_id] = found
        write_summary(batch, records)
    counts: dict[str, int] = {}
    for record in records.values():
        counts[record.status] = counts.get(record.status, 0) + 1
    return BatchOutcome(batch, records, done - skipped, skipped, batch.summary_path, time.perf_counter() - began, counts)
