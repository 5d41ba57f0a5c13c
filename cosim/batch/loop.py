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
from cosim.batch.runs import Batch, Run
from cosim.batch.summary import write_summary
from cosim.sim.result_files import atomic_write, metadata_text, result_paths

__all__ = ["BatchOutcome", "Progress", "existing_record", "run_batch", "write_record"]


def existing_record(run: Run) -> Any:
    """The record of a run already complete on disk with the same run id, else None."""
    csv, meta = result_paths(run.csv, complete=True)
    if not (csv.is_file() and meta.is_file()):
        return None
    try:
        metadata = json.loads(meta.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    info = metadata.get("batch") if isinstance(metadata, dict) else None
    if metadata.get("status") != "complete" or not isinstance(info, dict) or info.get("run_id") != run.run_id:
        return None
    return RunRecord(run.run_id, "complete", "", float(info.get("wall_time_s", math.nan)), metrics=info.get("metrics") or {})


def write_record(batch: Batch, run: Run, record: Any) -> None:
    """Write a finished run's CSV, then its JSON (each atomically), as the recorder would."""
    if record.csv_text is None or record.metadata is None:
        return  # the run died or failed before it had rows: the summary holds the reason
    complete = record.status == "complete"
    metadata = dict(record.metadata)
    metadata["batch"] = {
        "run_id": run.run_id,
        "file": str(batch.path),
        "index": run.spec.index,
        "case": run.spec.case,
        "sample": run.spec.sample,
        "overrides": {k: v for k, v in run.spec.overrides},
        "wall_time_s": record.wall_time_s,
        "metrics": record.metrics or {},
    }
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
    summary_every: int = 10,
    summary_interval_s: float = 10.0,
) -> BatchOutcome:
    """Run the runs of a batch that are not complete yet, writing results as they arrive.

    The summary is rewritten atomically every ``summary_every`` runs (less often when it is so
    long that rewriting it would take more than ~5 % of the time) or ``summary_interval_s``
    seconds, and at the end, also when interrupted (the runs not finished say ``pending``).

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
    """
    began = time.perf_counter()
    batch.output_dir.mkdir(parents=True, exist_ok=True)
    _remove_stale_partials(batch.output_dir)
    records: dict[str, Any] = {}
    by_id = {run.run_id: run for run in batch.runs}
    todo: list[Run] = []
    done = 0
    for run in batch.runs:
        record = None if force else existing_record(run)
        if record is None:
            todo.append(run)
            continue
        records[run.run_id] = record
        done += 1
        if progress:
            progress(Progress(done, len(batch.runs), run, record, True))
    skipped = done
    write_summary(batch, records)
    last_write, since_write, cost = time.monotonic(), 0, 0.0
    try:
        for record in executor.map_unordered([RunTask(run.run_id, run.prepared) for run in todo]):
            run = by_id[record.run_id]
            write_record(batch, run, record)
            record.csv_text = None  # the text is on disk now; keep the batch's memory flat
            record.metadata = None
            records[run.run_id] = record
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
    finally:
        write_summary(batch, records)
    counts: dict[str, int] = {}
    for record in records.values():
        counts[record.status] = counts.get(record.status, 0) + 1
    return BatchOutcome(batch, records, done - skipped, skipped, batch.summary_path, time.perf_counter() - began, counts)
