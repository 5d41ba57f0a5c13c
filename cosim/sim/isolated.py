"""One run in a child process of its own, so that an FMU that crashes, hangs or misbehaves cannot
take the command down with it (``cosim run``).

The child runs the scenario as it would run in this process (:func:`cosim.sim.closed_loop.
run_to_files`: the CSV streamed to disk block by block) and leaves how it ended in a file of its
scratch folder. The parent watches it:

- **A child that dies** (a segfault or ``abort()`` inside an FMU): the rows the child had written
  are kept as the incomplete result (its partial CSV, cut after the last whole line, and the rows
  it had recorded but not yet written), and the reason names the signal, the component and the
  FMI call it died in, and the time. The component, the call and the pending rows are in memory
  the two processes share (anonymous, so no file descriptor of it exists for an FMU to close or
  write into); the compiled loop writes the progress record before every FMU call, the Python
  loop once per step.
- **A child that loses its channel**: the child holds the write end of a pipe on which it writes
  one thing, a random token of the parent's, once its result files and its outcome are written.
  A channel that closes without the token (something in the child, an FMU closing every
  descriptor it inherited, closed it) means a broken child: it is killed at once, its rows kept
  the same way. Other bytes on the channel (an FMU writing into inherited descriptors) are
  ignored.
- **A time limit** (``timeout``): the child stops itself between two steps and writes its
  incomplete result; a child stuck inside an FMU call is killed at
  :func:`~cosim.sim.time_limits.kill_deadline`, its rows kept the same way.
- **Ctrl-C, SIGTERM, SIGHUP**: the child stops between two steps and writes its incomplete result;
  one that has not within :data:`INTERRUPT_GRACE` seconds (stuck in an FMU call), or a second
  signal, is killed, its rows kept. :attr:`IsolatedOutcome.interrupted` tells the caller to stop
  too. The child dies with its parent (``PR_SET_PDEATHSIG``), so it never outlives the command.

The child's death is watched through a pidfd where the system has one (Linux), not through a
pipe the child could close: waiting never blocks on a child that closed its descriptors. The
child extracts its FMUs into a scratch folder the parent removes when the child ends, however it
ends. Where processes cannot be forked (Windows), the run happens in this process instead, with
the same files and without the protection.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import faulthandler
import mmap
import os
import pickle
import select
import shutil
import signal
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from cosim.errors import CosimError, OutputError, Stopped
from cosim.files import atomic_write
from cosim.native.codes import Phase
from cosim.sim.master import PROGRESS_FIELDS, RunResult
from cosim.sim.prepare import Prepared
from cosim.sim.result_files import header_line, metadata_text, partial_files, result_paths
from cosim.sim.time_limits import kill_deadline, killed_reason, signal_name

__all__ = ["INTERRUPT_GRACE", "IsolatedJob", "IsolatedOutcome", "ScenarioJob", "run_isolated", "where_in"]

#: Seconds an interrupted child has to write its incomplete result before it is killed.
INTERRUPT_GRACE = 5.0
#: The file in the child's scratch folder that says how the run ended (a pickle).
_OUTCOME_FILE = "outcome.pickle"
#: The kernel's flag of a task that is exiting (``/proc/PID/stat``, field 9).
_PF_EXITING = 0x4
#: Where the flag cannot be read: seconds a child whose channel closed has to be seen dead.
_EXIT_GRACE = 2.0
#: The signals that stop a run between two steps, as Ctrl-C does.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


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
    #: The signal that stopped the command (the caller should stop too): SIGINT, SIGTERM or SIGHUP.
    stopped_by: int | None = None


class IsolatedJob(Protocol):
    """A run that can go to a child process: a scenario (:class:`ScenarioJob`) or an SSP system
    (:class:`cosim.ssp.running.SystemJob`).

    ``csv`` is the result's path (its complete form) and ``columns`` its columns, ``time`` first;
    ``block_shape`` the master's row block, which the parent keeps in shared memory.
    """

    csv: Path
    columns: list[str]
    block_shape: tuple[int, int]

    def run(
        self,
        *,
        progress: np.ndarray | None,
        block: Callable[[int, int], np.ndarray] | None,
        timeout: float | None,
        loop_over: Callable[[], None],
    ) -> tuple[Any, dict[str, float]]:
        """In the child: the run, its files written; its :class:`cosim.sim.closed_loop.Outcome` and
        headline metrics. ``loop_over()`` is called once the loop has ended."""

    def result_rows(self, rows: np.ndarray) -> np.ndarray:
        """Rows of the master's block (``[t, outputs...]``) as rows of the result's columns."""

    def where(self, progress: np.ndarray) -> str:
        """Where the run was, from its progress record: the component, the call and the time."""

    def metadata(self, result: RunResult, elapsed: float) -> dict[str, Any]:
        """The metadata of a run that ended as ``result`` (a crashed child's, kept by the parent)."""


class ScenarioJob:
    """A prepared scenario as an :class:`IsolatedJob`; with ``headline``, a complete run's headline
    metrics come back too (summed in the child as the rows came)."""

    def __init__(self, prepared: Prepared, *, headline: bool = False) -> None:
        from cosim.sim.closed_loop import written_selection

        self.prepared = prepared
        self.headline = headline
        self.csv = prepared.scenario.output.csv
        self.columns = prepared.written_columns
        self.block_shape, self._selection = written_selection(prepared)

    def run(
        self,
        *,
        progress: np.ndarray | None,
        block: Callable[[int, int], np.ndarray] | None,
        timeout: float | None,
        loop_over: Callable[[], None],
    ) -> tuple[Any, dict[str, float]]:
        from cosim.sim.closed_loop import run_to_files

        found: dict[str, float] = {}

        def annotate(metadata: dict[str, Any], result: RunResult, headline: dict[str, float]) -> None:
            loop_over()
            if self.headline and result.status == "complete":
                found.update(headline)

        outcome = run_to_files(self.prepared, annotate=annotate, progress=progress, block=block, timeout=timeout)
        return outcome, found

    def result_rows(self, rows: np.ndarray) -> np.ndarray:
        return rows[:, self._selection]

    def where(self, progress: np.ndarray) -> str:
        from cosim.sim.loop import FmuBlock

        grid = self.prepared.scenario.time
        components = [
            (b.name, b.fmu.path, str(b.fmu.description.fmiVersion)) if isinstance(b, FmuBlock) else (b.name, None, "2.0")
            for b in self.prepared.loop.blocks
        ]
        return where_in(progress, start=grid.start, step=grid.step, components=components)

    def metadata(self, result: RunResult, elapsed: float) -> dict[str, Any]:
        from cosim.sim.metadata import run_metadata

        return run_metadata(self.prepared, result, elapsed, columns=self.columns)


def where_in(progress: np.ndarray, *, start: float, step: float, components: Sequence[tuple[str, Path | None, str]]) -> str:
    """Where a run was, from its progress record: the component (by the master's order: its name,
    its FMU file if it is one, the FMI version), the call and the time t = start + k step."""
    from cosim.fmu.api import value_function_names

    k, index, native = int(progress[0]), int(progress[1]), bool(progress[4])
    phase = Phase(int(progress[2])).word if int(progress[2]) in set(Phase) else "loop"
    at = f"t = {start + k * step:.6g} s"
    if not 0 <= index < len(components):
        return f"during the step from {at}" + ("" if native else " (the Python loop does not record the component)")
    name, path, version = components[index]
    who = name + (f" ({path.name})" if path is not None else "")
    get, put = value_function_names(version, "real")  # the compiled loop's ports are reals
    calls = {
        "get": get,
        "set": put,
        "step": f"fmi{version[0]}DoStep",
        "setup": "instantiation and initialisation",
        "terminate": "termination",
    }
    return f"in {who} during {calls.get(phase, 'the step')} {'from' if phase in ('step', 'set') else 'at'} {at}"


# ------------------------------------------------------------------------------ the child's side


def _max_descriptor() -> int:
    """One past the highest file descriptor this process may have."""
    try:
        return os.sysconf("SC_OPEN_MAX")
    except (OSError, ValueError):
        return 1 << 16


def _die_with_parent(parent: int) -> None:
    """Ask the kernel to kill this process when its parent dies (Linux); if it already has, go."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
    if os.getppid() != parent:
        os._exit(1)


def _say_done(channel: int, token: bytes) -> None:
    """Tell the parent the outcome is written: its token on the channel."""
    os.write(channel, token)


def _child(job: IsolatedJob, memory: _SharedMemory, scratch: str, timeout: float | None, done: Callable[[], None]) -> None:
    """The child's side: run, write the files, leave how it ended in the scratch folder."""
    # A crash is explained by the parent (signal, component, FMI call, time); Python's own dump
    # of it (pytest and PYTHONFAULTHANDLER turn it on) would only add a traceback of this file.
    faulthandler.disable()
    tempfile.tempdir = scratch

    def stop(signum: int, frame: object) -> None:
        for each in STOP_SIGNALS:  # once: the result is being written after it
            signal.signal(each, signal.SIG_IGN)
        raise KeyboardInterrupt if signum == signal.SIGINT else Stopped(signum)

    for each in STOP_SIGNALS:
        signal.signal(each, stop)

    def loop_over() -> None:
        for each in STOP_SIGNALS:  # the loop is over: writing is never cut short
            signal.signal(each, signal.SIG_IGN)

    message: tuple[str, Any]
    try:
        outcome, metrics = job.run(progress=memory.progress, block=memory.block, timeout=timeout, loop_over=loop_over)
        message = ("done", _finished(outcome, metrics))
    except CosimError as error:
        message = ("error", error)
    except KeyboardInterrupt:
        message = ("interrupted", None)
    atomic_write(Path(scratch) / _OUTCOME_FILE, pickle.dumps(message))
    done()


# ------------------------------------------------------------------------------ the parent's side


class _SharedMemory:
    """The progress record and the block of pending rows, in anonymous memory both processes map.

    Anonymous: no file descriptor refers to it, so an FMU in the child that writes into or closes
    its inherited descriptors cannot corrupt it.
    """

    def __init__(self, block_shape: tuple[int, int]) -> None:
        rows, columns = block_shape
        self._progress_memory = mmap.mmap(-1, PROGRESS_FIELDS * 8)
        self._block_memory = mmap.mmap(-1, max(1, rows * columns) * 8)
        self.progress = np.frombuffer(self._progress_memory, dtype=np.float64)
        self.block_shape = block_shape

    def block(self, rows: int, columns: int) -> np.ndarray:
        """The master's row block (``Master(block=...)``), of the shape it was made for."""
        if (rows, columns) != self.block_shape:
            raise OutputError(f"the run asked for a block of {rows} x {columns} rows, the shared one is {self.block_shape}")
        return np.frombuffer(self._block_memory, dtype=np.float64, count=rows * columns).reshape(rows, columns)


def run_isolated(job: IsolatedJob, *, timeout: float | None = None) -> IsolatedOutcome:
    """Run a job (a scenario: :class:`ScenarioJob`; an SSP system) in a child process, writing its
    result files; see the module notes."""
    if not hasattr(os, "fork"):
        return _run_here(job, timeout)
    block_shape = job.block_shape
    memory = _SharedMemory(block_shape)
    scratch = tempfile.mkdtemp(prefix="cosim-run-")
    channel, child_end = os.pipe()
    token = os.urandom(16)  # what the child writes on the channel when it is done, and nothing can guess
    parent = os.getpid()
    sys.stdout.flush()
    sys.stderr.flush()
    began = time.monotonic()
    pid = os.fork()
    if pid == 0:  # the child
        code = 1
        try:
            # No descriptor of the parent's goes with the run (the parent's files, a test runner's
            # captured output): an FMU that writes into or closes what it inherits reaches only
            # stdio and the channel.
            os.closerange(3, child_end)
            os.closerange(child_end + 1, _max_descriptor())
            _die_with_parent(parent)
            _child(job, memory, scratch, timeout, lambda: _say_done(child_end, token))
            code = 0
        finally:
            try:
                sys.stderr.flush()
            finally:
                os._exit(code)
    os.close(child_end)
    watch = _Child(pid, channel, token)
    interrupted = False
    stopped_by: int | None = None
    try:
        try:
            ended = watch.wait(None if timeout is None else began + kill_deadline(timeout))
        except KeyboardInterrupt as stop:
            interrupted = True
            stopped_by = stop.signum if isinstance(stop, Stopped) else signal.SIGINT
            watch.signal(stopped_by)  # it may not have had it from the terminal
            try:
                ended = watch.wait(time.monotonic() + INTERRUPT_GRACE)
            except KeyboardInterrupt:  # a second one: now
                ended = "killed"
        elapsed = time.monotonic() - began
        message = _message(Path(scratch)) if ended == "exited" and watch.exitcode == 0 else None
        if message is None:
            watch.kill()
            reason = _death_reason(job, watch, ended, memory.progress, timeout, interrupted)
            outcome = _kept_after_death(job, watch.pid, memory, reason, elapsed, interrupted)
        elif message[0] == "error":
            outcome = IsolatedOutcome("incomplete", str(message[1]), 0, elapsed, None, error=message[1])
        elif message[0] == "interrupted":
            outcome = IsolatedOutcome("incomplete", "interrupted before the run began", 0, elapsed, None, interrupted=True)
        else:
            outcome = message[1]
        outcome.interrupted = outcome.interrupted or interrupted
        if outcome.interrupted:
            outcome.stopped_by = stopped_by or signal.SIGINT
        return outcome
    finally:
        watch.kill()
        os.close(channel)
        shutil.rmtree(scratch, ignore_errors=True)


def _message(scratch: Path) -> tuple[str, Any] | None:
    """How the child said its run ended; None if it left nothing readable."""
    try:
        message = pickle.loads((scratch / _OUTCOME_FILE).read_bytes())
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError):
        return None
    return message if isinstance(message, tuple) and len(message) == 2 else None


class _Child:
    """A forked child, watched without relying on any descriptor the child holds.

    Its end is seen through a pidfd (Linux 5.3 and later; elsewhere by polling ``waitpid``), its
    channel (a pipe whose only write end the child holds) for closing before the child has
    written ``token`` on it.
    """

    def __init__(self, pid: int, channel: int, token: bytes) -> None:
        self.pid = pid
        self.exitcode: int | None = None
        self._channel: int | None = channel
        self._token = token
        self._heard = b""  # the channel's last bytes, where the token is looked for
        self.finished = False  # the child wrote the token: it is on its way out
        try:
            self._pidfd: int | None = os.pidfd_open(pid)
        except (AttributeError, OSError):
            self._pidfd = None

    def _reap(self, block: bool) -> bool:
        if self.exitcode is not None:
            return True
        try:
            pid, status = os.waitpid(self.pid, 0 if block else os.WNOHANG)
        except ChildProcessError:
            self.exitcode = -signal.SIGKILL
            return True
        if pid == 0:
            return False
        self.exitcode = os.waitstatus_to_exitcode(status)
        if self._pidfd is not None:
            os.close(self._pidfd)
            self._pidfd = None
        return True

    def wait(self, deadline: float | None) -> str:
        """Until the child ends (``exited``), its channel closes while it runs (``channel``) or the
        deadline passes (``deadline``; the child is then killed)."""
        while not self._reap(block=False):
            patience = None if deadline is None else max(0.0, deadline - time.monotonic())
            if self._pidfd is None:  # no pidfd: look again every 50 ms
                patience = 0.05 if patience is None else min(patience, 0.05)
            watched = [fd for fd in (self._pidfd, self._channel) if fd is not None]
            ready, _, _ = select.select(watched, [], [], patience)
            if self._channel is not None and self._channel in ready:
                heard = os.read(self._channel, 65536)
                self._heard = (self._heard + heard)[-4 * len(self._token) :]
                self.finished = self.finished or self._token in self._heard
                if not heard:
                    self._channel = None  # closed: by the child's exit, or by something in it
                    if not self.finished and not self._exiting():
                        self.kill()
                        return "channel"
            if deadline is not None and time.monotonic() >= deadline and not self._reap(block=False):
                self.kill()
                return "deadline"
        return "exited"

    def _exiting(self) -> bool:
        """Whether the child is dead or on its way out (its descriptors close before it can be
        reaped), as opposed to running with its channel closed; waits for its end if so."""
        if self._reap(block=False):
            return True
        try:
            stat = Path(f"/proc/{self.pid}/stat").read_text()
            flags = int(stat.rsplit(")", 1)[1].split()[6])
        except (OSError, IndexError, ValueError):  # no /proc: give a dying process its moment
            if self._pidfd is not None:
                select.select([self._pidfd], [], [], _EXIT_GRACE)
            else:
                time.sleep(_EXIT_GRACE)
            return self._reap(block=False)
        if flags & _PF_EXITING:
            return self._reap(block=True)
        return False

    def signal(self, signum: int) -> None:
        if self.exitcode is None:
            try:
                os.kill(self.pid, signum)
            except ProcessLookupError:
                pass

    def kill(self) -> None:
        """Kill the child if it still runs, and reap it."""
        if self.exitcode is None:
            self.signal(signal.SIGKILL)
            self._reap(block=True)


def _death_reason(job: IsolatedJob, watch: _Child, ended: str, progress: np.ndarray, timeout: float | None, interrupted: bool) -> str:
    """Why a child that left no outcome ended, and where the run was."""
    where = job.where(progress)
    if interrupted:
        return f"interrupted; the run did not stop within {INTERRUPT_GRACE:g} s ({where}), so its process was killed"
    if ended == "deadline" and timeout is not None:
        return f"{killed_reason(timeout, 'process', 'its rows so far were kept')} ({where})"
    if ended == "channel":
        return (
            f"the run's process closed the channel its parent watches it by (an FMU closing the descriptors it inherited?) {where}; "
            "it was killed and its rows so far were kept"
        )
    return f"the run's process died ({signal_name(watch.exitcode)}) {where}"


def _kept_after_death(job: IsolatedJob, pid: int, memory: _SharedMemory, reason: str, elapsed: float, interrupted: bool) -> IsolatedOutcome:
    """The incomplete result of a child that died or was killed: the rows it had written, and why."""
    progress = memory.progress.copy()
    steps = int(progress[0])
    partial, *half_written = partial_files(job.csv, pid)
    for leftover in half_written:  # it may have died writing its JSON
        leftover.unlink(missing_ok=True)
    rows = _cut_after_last_line(partial, header=header_line(job.columns))
    if rows is None:
        return IsolatedOutcome("incomplete", reason, steps, elapsed, None, interrupted=interrupted)
    rows += _append_pending_rows(job, partial, memory, int(progress[3]))
    columns = job.columns
    engine = "native" if progress[4] else "python"
    result = RunResult(columns, np.empty((0, len(columns))), "incomplete", reason, steps, engine=engine, rows=rows)
    metadata = job.metadata(result, elapsed)
    csv_file, json_file = result_paths(job.csv, complete=False)
    os.replace(partial, csv_file)
    atomic_write(json_file, metadata_text(metadata))
    return IsolatedOutcome("incomplete", reason, steps, elapsed, (csv_file, json_file), interrupted=interrupted)


def _append_pending_rows(job: IsolatedJob, partial: Path, memory: _SharedMemory, pending: int) -> int:
    """Append to the partial CSV the rows the child recorded but had not written; how many."""
    from cosim.sim.result_files import format_rows

    if pending <= 0:
        return 0
    capacity, width = memory.block_shape
    block = memory.block(capacity, width)
    rows = job.result_rows(np.array(block[: min(pending, capacity)]))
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


def _cut_after_last_line(partial: Path, header: bytes) -> int | None:
    """Drop a half-written last line of the partial CSV, putting ``header`` back if even that
    was cut; the number of rows in it (None: no file)."""
    try:
        with open(partial, "r+b") as handle:
            data = handle.read()
            end = data.rfind(b"\n") + 1
            handle.truncate(end)
            if end == 0:
                handle.seek(0)
                handle.write(header)
    except FileNotFoundError:
        return None
    return max(0, data.count(b"\n", 0, end) - 1)


def _run_here(job: IsolatedJob, timeout: float | None) -> IsolatedOutcome:
    """Where there is no fork: the run in this process."""
    began = time.monotonic()
    try:
        outcome, metrics = job.run(
            progress=None, block=None, timeout=timeout if hasattr(signal, "setitimer") else None, loop_over=lambda: None
        )
    except CosimError as error:
        return IsolatedOutcome("incomplete", str(error), 0, time.monotonic() - began, None, error=error)
    return _finished(outcome, metrics)


def _finished(outcome: Any, metrics: dict[str, float]) -> IsolatedOutcome:
    """The outcome of a run that wrote its files (:class:`cosim.sim.closed_loop.Outcome`)."""
    result = outcome.result
    return IsolatedOutcome(
        result.status, result.reason, result.steps, outcome.metadata["wall_time_s"], outcome.files, metrics, interrupted=result.interrupted
    )
