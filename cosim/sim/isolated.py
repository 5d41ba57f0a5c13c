"""One run in a child process of its own, so that an FMU that crashes or hangs cannot take the
command down with it (``cosim run``).

The child runs the scenario as it would run in this process (:func:`cosim.sim.closed_loop.
run_to_files`: the CSV streamed to disk block by block) and sends back how it ended. The parent
watches it:

- **A child that dies** (a segfault or ``abort()`` inside an FMU): the rows the child had written
  are kept as the incomplete result (its partial CSV, cut after the last whole line), and the
  reason names the signal, the component and the FMI call it died in, and the time. The
  component and the call come from the master's progress record, in memory the two processes
  share; the compiled loop writes it before every FMU call, the Python loop once per step.
- **A time limit** (``timeout``): the child stops itself between two steps and writes its
  incomplete result; a child stuck inside an FMU call is killed at
  :func:`~cosim.sim.time_limits.kill_deadline`, its rows kept the same way.
- **Ctrl-C**: the child stops between two steps and writes its incomplete result; one that has
  not within :data:`INTERRUPT_GRACE` seconds (stuck in an FMU call), or a second Ctrl-C, is
  killed, its rows kept. :attr:`IsolatedOutcome.interrupted` tells the caller to stop too.

The child extracts its FMUs into a scratch folder the parent removes when the child ends, however
it ends. Where processes cannot be forked (Windows), the run happens in this process instead,
with the same files and without the protection.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import shutil
import signal
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import CosimError
from cosim.sim.master import PHASES, PROGRESS_FIELDS, RunResult
from cosim.sim.prepare import Prepared
from cosim.sim.result_files import Result, atomic_write, metadata_text, partial_files, result_paths
from cosim.sim.time_limits import kill_deadline, killed_reason, signal_name, time_limit

__all__ = ["INTERRUPT_GRACE", "IsolatedOutcome", "run_isolated"]

#: Seconds an interrupted child has to write its incomplete result before it is killed.
INTERRUPT_GRACE = 5.0
#: The file in the child's scratch folder that holds its block of recorded rows.
_BLOCK_FILE = "rows.f64"


@dataclass
class IsolatedOutcome:
    """How an isolated run ended.

    ``status`` is ``complete`` or ``incomplete`` (rows kept, ``reason`` says why); ``files`` are
    the CSV and JSON written (None if the run ended before writing any); ``metrics`` the headline
    metrics of a complete run.
    """

    status: str
    reason: str | None
    steps: int
    wall_time_s: float
    files: tuple[Path, Path] | None
    metrics: dict[str, float] = field(default_factory=dict)
    interrupted: bool = False
    error: CosimError | None = None  # raised in the child before the run began (a run that could not start)


#: What a complete run's headline is made of: a function of its in-memory result (the columns the
#: run kept, :data:`cosim.sim.closed_loop.KEPT_IN_MEMORY`), e.g. the headline metrics.
Summary = Callable[[Result], dict[str, float]]


def _summary(summarize: Summary | None, result: RunResult, metadata: dict[str, Any], csv: Path) -> dict[str, float]:
    if summarize is None or result.status != "complete" or len(result.data) < 2:
        return {}
    return summarize(Result.from_arrays(result.columns, result.data, metadata, csv))


def _child(conn: Any, prepared: Prepared, shared: Any, scratch: str, timeout: float | None, summarize: Summary | None) -> None:
    """The child's side: run, write the files, send back how it ended."""
    from cosim.sim.closed_loop import run_to_files

    tempfile.tempdir = scratch

    def interrupt(signum: int, frame: object) -> None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # once: the result is being written after it
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, interrupt)
    found: dict[str, Any] = {}

    def block(rows: int, columns: int) -> np.ndarray:
        # Rows recorded but not yet in the CSV live in this file's pages: they outlive a crash.
        return np.memmap(Path(scratch) / _BLOCK_FILE, dtype=np.float64, mode="w+", shape=(rows, columns))

    with time_limit(timeout) as disarm:

        def annotate(metadata: dict[str, Any], result: RunResult) -> None:
            disarm()  # the loop is over: writing is never cut short
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            found["metrics"] = _summary(summarize, result, metadata, prepared.scenario.output.csv)

        try:
            outcome = run_to_files(prepared, annotate=annotate, progress=np.ctypeslib.as_array(shared), block=block)
        except CosimError as error:
            conn.send(("error", error))
            return
        except KeyboardInterrupt:
            conn.send(("interrupted", None))
            return
    conn.send(("done", _finished(outcome, found.get("metrics", {}))))


def run_isolated(prepared: Prepared, *, timeout: float | None = None, summarize: Summary | None = None) -> IsolatedOutcome:
    """Run a prepared scenario in a child process, writing its result files; see the module notes.

    ``summarize`` makes :attr:`IsolatedOutcome.metrics` of a complete run, in the child.
    """
    if "fork" not in multiprocessing.get_all_start_methods():
        return _run_here(prepared, summarize)
    context = multiprocessing.get_context("fork")  # the prepared loop is inherited, not pickled
    shared = context.RawArray(ctypes.c_double, PROGRESS_FIELDS)
    scratch = tempfile.mkdtemp(prefix="cosim-run-")
    receiver, sender = context.Pipe(duplex=False)
    process = context.Process(target=_child, args=(sender, prepared, shared, scratch, timeout, summarize), name="cosim-run", daemon=True)
    began = time.monotonic()
    process.start()
    sender.close()
    interrupted = False
    try:
        try:
            message = _wait(process, receiver, None if timeout is None else began + kill_deadline(timeout))
        except KeyboardInterrupt:
            interrupted = True
            if process.pid is not None:
                os.kill(process.pid, signal.SIGINT)  # it may not have had it from the terminal
            try:
                message = _wait(process, receiver, time.monotonic() + INTERRUPT_GRACE)
            except KeyboardInterrupt:  # a second Ctrl-C: now
                message = None
        elapsed = time.monotonic() - began
        if message is None or message[0] == "died":
            process.join(timeout=5)  # its exit code (the signal) is known once it is reaped
            progress = np.ctypeslib.as_array(shared).copy()
            return _kept_after_death(prepared, process, progress, Path(scratch) / _BLOCK_FILE, elapsed, timeout, interrupted)
        kind, payload = message
        if kind == "error":
            return IsolatedOutcome("incomplete", str(payload), 0, elapsed, None, error=payload)
        if kind == "interrupted":
            return IsolatedOutcome("incomplete", "interrupted (Ctrl-C) before the run began", 0, elapsed, None, interrupted=True)
        payload.interrupted = payload.interrupted or interrupted
        return payload
    finally:
        if process.is_alive():
            process.kill()
        process.join()
        receiver.close()
        shutil.rmtree(scratch, ignore_errors=True)


def _wait(process: Any, receiver: Any, deadline: float | None) -> tuple[str, Any] | None:
    """The child's message; ``("died", None)`` if it ended without one; None past ``deadline``
    (the child is then killed)."""
    while True:
        patience = None if deadline is None else max(0.0, deadline - time.monotonic())
        ready = wait([receiver, process.sentinel], timeout=patience)
        if receiver in ready:
            try:
                return receiver.recv()
            except (EOFError, OSError):
                return ("died", None)
        if process.sentinel in ready:
            return ("died", None)
        if deadline is not None and time.monotonic() >= deadline:
            process.kill()
            process.join()
            return None


def _where(prepared: Prepared, progress: np.ndarray) -> str:
    """Where the run was, from its progress record: the component, the call and the time."""
    from cosim.fmu.api import value_function_names
    from cosim.sim.closed_loop import build_components

    k, index, phase, native = int(progress[0]), int(progress[1]), PHASES.get(int(progress[2]), "loop"), bool(progress[4])
    time_grid = prepared.scenario.time
    at = f"t = {time_grid.start + k * time_grid.step:.6g} s"
    components = build_components(prepared)[0]
    if not 0 <= index < len(components):
        return f"during the step from {at}" + ("" if native else " (the Python loop does not record the component)")
    component = components[index]
    path = getattr(component, "path", None)
    who = component.name + (f" ({path.name})" if path is not None else "")
    version = str(getattr(component, "fmi_version", "2.0"))
    get, put = value_function_names(version, "real")  # the compiled loop's ports are reals
    calls = {
        "get": get,
        "set": put,
        "step": f"fmi{version[0]}DoStep",
        "setup": "instantiation and initialisation",
        "terminate": "termination",
    }
    return f"in {who} during {calls.get(phase, 'the step')} {'from' if phase in ('step', 'set') else 'at'} {at}"


def _kept_after_death(
    prepared: Prepared, process: Any, progress: np.ndarray, block_file: Path, elapsed: float, timeout: float | None, interrupted: bool
) -> IsolatedOutcome:
    """The incomplete result of a child that died or was killed: the rows it had written, and why."""
    from cosim.sim.metadata import run_metadata

    where = _where(prepared, progress)
    if interrupted:
        reason = f"interrupted (Ctrl-C); the run did not stop within {INTERRUPT_GRACE:g} s ({where}), so its process was killed"
    elif timeout is not None and elapsed >= kill_deadline(timeout):
        reason = f"{killed_reason(timeout, 'process', 'its rows so far were kept')} ({where})"
    else:
        reason = f"the run's process died ({signal_name(process.exitcode)}) {where}"
    csv = prepared.scenario.output.csv
    columns = prepared.written_columns
    steps = int(progress[0])
    partial, *half_written_metadata = partial_files(csv, process.pid)
    for leftover in half_written_metadata:  # it may have died writing its JSON
        leftover.unlink(missing_ok=True)
    rows = _cut_after_last_line(partial, header=",".join(columns))
    if rows is None:
        return IsolatedOutcome("incomplete", reason, steps, elapsed, None, interrupted=interrupted)
    rows += _append_pending_rows(prepared, partial, block_file, int(progress[3]))
    result = RunResult(
        columns, np.empty((0, len(columns))), "incomplete", reason, steps, engine="native" if progress[4] else "python", rows=rows
    )
    metadata = run_metadata(prepared, result, elapsed, columns=columns)
    csv_file, json_file = result_paths(csv, complete=False)
    os.replace(partial, csv_file)
    atomic_write(json_file, metadata_text(metadata))
    return IsolatedOutcome("incomplete", reason, steps, elapsed, (csv_file, json_file), interrupted=interrupted)


def _append_pending_rows(prepared: Prepared, partial: Path, block_file: Path, pending: int) -> int:
    """Append to the partial CSV the rows the child recorded but had not written; how many."""
    from cosim.sim.closed_loop import written_selection
    from cosim.sim.result_files import format_rows

    if pending <= 0 or not block_file.is_file():
        return 0
    (capacity, width), selection = written_selection(prepared)
    block = np.memmap(block_file, dtype=np.float64, mode="r", shape=(capacity, width))
    rows = np.array(block[: min(pending, capacity)])[:, selection]
    last = _last_time(partial)
    rows = rows[rows[:, 0] > last] if last is not None else rows  # a write cut short may hold some
    if len(rows):
        # Formatted by Python, not polars, this process forking the next run; the same bytes.
        with open(partial, "ab") as handle:
            handle.write(format_rows(rows))
    return len(rows)


def _last_time(partial: Path) -> float | None:
    """The time of the partial CSV's last row (None: it has only its header)."""
    with open(partial, "rb") as handle:
        size = handle.seek(0, os.SEEK_END)
        handle.seek(max(0, size - (1 << 16)))  # a row is far shorter
        last = handle.read().rstrip(b"\n").rsplit(b"\n", 1)[-1]
    try:
        return float(last.split(b",", 1)[0])
    except ValueError:
        return None  # the header: "time,..."


def _cut_after_last_line(partial: Path, header: str) -> int | None:
    """Drop a half-written last line of the partial CSV, putting ``header`` back if even that
    was cut; the number of rows in it (None: no file)."""
    try:
        with open(partial, "r+b") as handle:
            data = handle.read()
            end = data.rfind(b"\n") + 1
            handle.truncate(end)
            if end == 0:
                handle.seek(0)
                handle.write(header.encode() + b"\n")
    except FileNotFoundError:
        return None
    return max(0, data.count(b"\n", 0, end) - 1)


def _run_here(prepared: Prepared, summarize: Summary | None) -> IsolatedOutcome:
    """Where there is no fork: the run in this process (no time limit: there is no SIGALRM either)."""
    from cosim.sim.closed_loop import run_to_files

    found: dict[str, Any] = {}

    def annotate(metadata: dict[str, Any], result: RunResult) -> None:
        found["metrics"] = _summary(summarize, result, metadata, prepared.scenario.output.csv)

    began = time.monotonic()
    try:
        outcome = run_to_files(prepared, annotate=annotate)
    except CosimError as error:
        return IsolatedOutcome("incomplete", str(error), 0, time.monotonic() - began, None, error=error)
    return _finished(outcome, found.get("metrics", {}))


def _finished(outcome: Any, metrics: dict[str, float]) -> IsolatedOutcome:
    """The outcome of a run that wrote its files (:class:`cosim.sim.closed_loop.Outcome`)."""
    result = outcome.result
    return IsolatedOutcome(
        result.status, result.reason, result.steps, outcome.metadata["wall_time_s"], outcome.files, metrics, interrupted=result.interrupted
    )
