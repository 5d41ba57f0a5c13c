"""The ``cosim batch`` command: expand, validate and run a batch file, with progress.

Bad input raises the package's exceptions before anything is written (the CLI turns them into
one message and exit code 2); a batch in which some run did not complete exits with code 1,
after every other run finished. Imports of the batch machinery are deferred so that other
``cosim`` commands stay fast.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any, TextIO

from cosim.cli.arguments import add_command, positive_float_type, positive_int_type, timeout_type
from cosim.errors import EXIT_OK, EXIT_RUN_FAILED, InputError

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add the ``batch`` subcommand to the ``cosim`` parser's subparsers."""
    parser = add_command(subparsers, "batch", _cmd_batch, summary="run a batch: a base scenario by sweep, zip, cases and Monte Carlo")
    parser.add_argument("batch", metavar="BATCH.yaml", help="the batch file")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int_type, metavar="N", help="local worker processes (default: all cores)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing dask.distributed scheduler, e.g. tcp://host:8786")
    where.add_argument(
        "--dask-local", type=positive_int_type, metavar="N", help="run on a Dask LocalCluster of N worker processes (1 thread each)"
    )
    parser.add_argument(
        "--connect-timeout",
        type=positive_float_type,
        metavar="SECONDS",
        help="with --scheduler: how long the scheduler has to answer before the batch is refused (default 10)",
    )
    parser.add_argument(
        "--timeout",
        type=timeout_type,
        metavar="SECONDS",
        help="wall-clock limit of each run; a run past it is stopped and recorded incomplete (default: the batch file's timeout, else none)",
    )
    parser.add_argument("--force", action="store_true", help="run every run again, also those complete on disk")
    parser.add_argument("--dry-run", action="store_true", help="expand and validate, list the runs, run nothing")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar: plain log lines")


class _Display:
    """A tqdm bar on a terminal; otherwise (or quiet) one plain line per finished run."""

    def __init__(self, *, total: int, bar: bool, stream: TextIO) -> None:
        self.total = total
        self.use_bar = bar
        self.stream = stream
        self.skipped = 0
        self.executed = 0
        self.created = time.monotonic()  # the ETA counts worker start-up as part of the work
        self.began: float | None = None
        self.bar: Any = None

    def _start(self) -> None:
        if self.began is not None:
            return
        self.began = time.monotonic()
        if self.skipped:
            self._line(f"{self.skipped} of {self.total} runs complete from an earlier invocation: skipped")
        if self.use_bar:
            from tqdm import tqdm

            self.bar = tqdm(total=self.total, initial=self.skipped, unit="run", file=self.stream, dynamic_ncols=True)

    def _line(self, text: str) -> None:
        if self.bar is not None:
            self.bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def update(self, event: Any) -> None:
        if event.skipped:
            self.skipped += 1
            return
        self._start()
        self.executed += 1
        record = event.record
        problem = "" if record.status == "complete" else f": {record.error}"
        if self.bar is not None:
            self.bar.update(1)
            if problem:
                self._line(f"{event.run.name}: {record.status}{problem}")
            return
        left = self.total - event.done
        elapsed = time.monotonic() - self.created
        eta = _clock(elapsed / self.executed * left) if left else "0:00:00"
        took = "" if math.isnan(record.wall_time_s) else f" in {record.wall_time_s:.2f} s"
        self._line(f"[{event.done}/{self.total}] {event.run.name}: {record.status}{took}{problem}; {left} left, eta {eta}")

    def close(self) -> None:
        if self.began is None and self.skipped:
            self._line(f"all {self.total} runs complete from an earlier invocation: nothing to run")
        if self.bar is not None:
            self.bar.close()


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def _dry_run(batch: Any) -> int:
    from cosim.batch.loop import existing_record

    print(f"{batch.path}: {len(batch.runs)} runs valid, output in {batch.output_dir}")
    for run in batch.runs:
        done = "  (complete)" if existing_record(run) is not None else ""
        print(f"  {run.run_id}  {run.name}{done}")
    return EXIT_OK


def _executor(args: argparse.Namespace) -> Any:
    """The local pool, or a Dask executor (its package is an optional dependency)."""
    if args.connect_timeout is not None and args.scheduler is None:
        raise InputError("--connect-timeout: only used with --scheduler (the time an existing scheduler has to answer)")
    if args.scheduler is None and args.dask_local is None:
        from cosim.batch.executors.local import LocalPool

        return LocalPool(workers=args.workers)
    try:
        from cosim.batch.executors.dask import DaskExecutor
    except ImportError:
        option = "--scheduler" if args.scheduler is not None else "--dask-local"
        raise InputError(f"{option}: the Dask executor needs dask.distributed: pip install 'auv-cosim[dask]'") from None
    if args.scheduler is not None:
        if args.connect_timeout is None:
            return DaskExecutor(scheduler=args.scheduler)
        return DaskExecutor(scheduler=args.scheduler, connect_timeout=args.connect_timeout)
    return DaskExecutor(local_workers=args.dask_local)


def _cmd_batch(args: argparse.Namespace) -> int:
    """Expand a batch file into runs, validate every run, then run those not complete yet; write one
    CSV + JSON per run and summary.csv into the batch's output.dir."""
    from cosim.batch.lock import hold_output_dir, refuse_if_held
    from cosim.batch.loop import run_batch
    from cosim.batch.runs import load_batch

    batch = load_batch(args.batch)
    if args.dry_run:
        return _dry_run(batch)
    what = f"{batch.path}: output.dir"
    # A second batch on the output directory is refused at once, not after starting a cluster;
    # the directory and its lock are made only once the executor is up (a scheduler that never
    # answers leaves nothing behind), and still before any run starts.
    refuse_if_held(batch.output_dir, what=what)
    executor = _executor(args)
    display = _Display(total=len(batch.runs), bar=sys.stderr.isatty() and not args.quiet, stream=sys.stderr)
    try:
        with executor, hold_output_dir(batch.output_dir, what=what):
            print(f"{batch.path}: {len(batch.runs)} runs on {executor.describe()}", file=sys.stderr, flush=True)
            outcome = run_batch(batch, executor, force=args.force, progress=display.update, timeout=args.timeout)
    except KeyboardInterrupt:
        display.close()
        print(f"the runs finished so far are in {batch.summary_path}; run again to resume", file=sys.stderr)
        raise
    display.close()
    counts = ", ".join(f"{n} {status}" for status, n in sorted(outcome.counts.items()))
    print(
        f"{batch.path}: {len(batch.runs)} runs: {counts} ({outcome.executed} run, {outcome.skipped} skipped) in {outcome.wall_time_s:.1f} s"
    )
    print(f"  summary: {outcome.summary_path}")
    failed = [(run, outcome.records[run.run_id]) for run in batch.runs if outcome.records[run.run_id].status != "complete"]
    for run, record in failed:
        print(f"  {record.status}: {run.name}: {record.error}", file=sys.stderr)
    return EXIT_RUN_FAILED if failed else EXIT_OK
