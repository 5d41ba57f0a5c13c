"""The fixed-step co-simulation master: components, connections and the step loop.

The master knows components (FMUs and Python blocks with the same step interface) and
connections between their real ports, nothing about vehicles. Sampled-data semantics: at
t_k = t_0 + k h (computed from the integer k) it reads every component's outputs, evaluates
the direct-feedthrough blocks (a controller) in connection order, sets every input, records
row k, then steps every component over [t_k, t_k + h] (Jacobi), or steps them one after
another with the outputs of those already stepped (Gauss-Seidel).

All signals live in one preallocated vector: each component's outputs are a slice of it and
its inputs are gathered from it through an index array resolved once, so a step allocates
nothing. Rows are recorded into a preallocated array.
"""

from __future__ import annotations

import math
import signal
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from cosim.components import CompiledComponent, Component, HasStartValues, HasStatistics, SteppedComponent, Stepping
from cosim.errors import CosimError, Stopped
from cosim.native.codes import Phase
from cosim.sim.recording import BLOCK_ROWS, MemoryRows, RowSink, divergence
from cosim.sim.time_limits import TimeLimit
from cosim.time_grid import step_count

Algorithm = Literal["jacobi", "gauss-seidel"]

#: The fields of a progress record (``Master(progress=...)``), float64 each: the point k the loop
#: is at, the component (index in the master's order; -1: not known), the phase (a
#: :class:`~cosim.native.codes.Phase`), the rows recorded into the block but not yet handed to
#: the sink, and the engine (0 python, 1 native).
PROGRESS_FIELDS = 5


class SimulationEnded(CosimError):
    """Raised by a component's ``step`` that ends the simulation itself (an FMU requesting
    termination).

    The master finishes the step of every other component, records the point the step led to
    if the component got there (``time`` is how far it got), and stops. The run is complete,
    the message saying who ended it and when, unless ``failed``: the component ended it for an
    error it reported (the run is then incomplete, the message its reason).
    """

    def __init__(self, reason: str, *, time: float, failed: bool = False) -> None:
        super().__init__(reason)
        self.time = float(time)
        self.failed = failed


def reached(time: float, point: float, step: float) -> bool:
    """Whether a component that got to ``time`` reached the grid point ``point`` of a step of
    size ``step``, to the rounding of a clock that adds up steps (the compiled loop's test too)."""
    return time >= point - (1e-12 * max(1.0, abs(point)) + 1e-9 * step)


@dataclass(frozen=True)
class Connection:
    """Output ``source`` ("component.port") drives input ``target`` ("component.port")."""

    source: str
    target: str


@dataclass
class RunResult:
    """The recorded rows of a run and how it ended.

    Attributes
    ----------
    columns
        The names of the columns of ``data``: ``"time"`` first, then one per recorded signal
        (``"component.port"`` from the master; the closed loop renames them to contract names).
    data
        rows x len(columns), float64.
    status
        ``"complete"`` or ``"incomplete"`` (stopped early, ``reason`` says why). A run that a
        component ended itself (:class:`SimulationEnded`) is complete, with its ``reason``.
    steps
        Communication steps completed.
    """

    columns: list[str]
    data: np.ndarray
    status: Literal["complete", "incomplete"]
    reason: str | None = None
    steps: int = 0
    warnings: list[str] = field(default_factory=list)
    engine: str = "python"
    engine_reason: str = ""
    rows: int = 0  # rows recorded (all of them in data, unless they went to a sink)
    #: What components said about their run once it was over, by component name (HasStatistics).
    statistics: dict[str, dict[str, Any]] = field(default_factory=dict)
    interrupted: bool = False  # stopped by Ctrl-C or a stop signal (KeyboardInterrupt): the caller should stop too

    @property
    def signals(self) -> list[str]:
        """The recorded signals: every column but ``time``."""
        return self.columns[1:]

    @property
    def time(self) -> np.ndarray:
        return self.data[:, 0]

    def column(self, name: str) -> np.ndarray:
        """The samples of one column, by name."""
        return self.data[:, self.columns.index(name)]

    def to_frame(self) -> Any:
        """The rows as a pandas DataFrame with these column names (``time`` first)."""
        import pandas as pd

        return pd.DataFrame(self.data, columns=self.columns)


def _statistics(components: Sequence[Component]) -> dict[str, dict[str, Any]]:
    """What the components that keep a record of their run say (a failing record says nothing)."""
    found = {}
    for component in components:
        if isinstance(component, HasStatistics):
            try:
                found[component.name] = dict(component.statistics())
            except Exception as error:
                found[component.name] = {"error": f"{type(error).__name__}: {error}"}
    return found


def _defined_in(kind: type, name: str) -> type:
    """The class in ``kind``'s method resolution order that defines attribute ``name``."""
    return next(base for base in kind.__mro__ if name in vars(base))


class Master:
    """Fixed-step master over components and connections.

    Parameters
    ----------
    components
        The components; their order is the Gauss-Seidel order.
    connections
        Output-to-input connections. An input left unconnected keeps the value of
        ``input_values``, else the component's own start value (``default_input(port)``, as
        an FMU slave gives it), else 0.
    start, stop, step
        Experiment times; t_k = start + k step.
    algorithm
        ``"jacobi"`` (all components step from the values at t_k) or ``"gauss-seidel"``.
    record_every
        Record every m-th communication point (the last one always).
    divergence_limit
        A recorded signal beyond this magnitude stops the run; None (the default) stops only on
        a value that is not finite, since what is large depends on the system. The recorded rows
        end at the first row that diverged.
    engine
        ``"native"``: the compiled loop (:mod:`cosim.native.engine`), which runs FMUs and the
        project's linear blocks with the same semantics and bits as this one; ``"python"``: the
        loop here, which also runs any Python component; ``"auto"`` (default): native when every
        component allows it. :attr:`RunResult.engine` says which ran and why.
    progress
        A float64 array of :data:`PROGRESS_FIELDS` the master keeps up to date (in shared memory,
        a watching process learns where a run that crashed or hung was).
    block
        ``block(rows, columns)``: the array rows are recorded into before they are handed to the
        sink, :meth:`block_shape` of them (default ``np.empty``). A watching process gives one
        mapped from a file, so that the rows not yet handed on survive a crash.
    """

    def __init__(
        self,
        components: Sequence[Component],
        connections: Sequence[Connection],
        *,
        start: float,
        stop: float,
        step: float,
        algorithm: Algorithm = "jacobi",
        record_every: int = 1,
        divergence_limit: float | None = None,
        input_values: Mapping[str, float] | None = None,
        engine: Literal["native", "python", "auto"] = "auto",
        progress: np.ndarray | None = None,
        block: Callable[[int, int], np.ndarray] | None = None,
    ) -> None:
        if algorithm not in ("jacobi", "gauss-seidel"):
            raise CosimError(f"algorithm: expected 'jacobi' or 'gauss-seidel' but found {algorithm!r}")
        if record_every < 1:
            raise CosimError(f"record_every: expected an integer >= 1 but found {record_every}")
        self.components = list(components)
        self.connections = list(connections)
        self.start, self.stop, self.step_size = float(start), float(stop), float(step)
        self.steps = step_count(self.start, self.stop, self.step_size)
        self.algorithm = algorithm
        self.record_every = int(record_every)
        self.divergence_limit = math.inf if divergence_limit is None else float(divergence_limit)
        if engine not in ("native", "python", "auto"):
            raise CosimError(f"engine: expected 'native', 'python' or 'auto' but found {engine!r}")
        self.engine = engine
        self.progress = np.zeros(PROGRESS_FIELDS) if progress is None else progress
        if self.progress.dtype != np.float64 or self.progress.shape != (PROGRESS_FIELDS,) or not self.progress.flags.c_contiguous:
            raise CosimError(f"progress: expected a contiguous float64 array of {PROGRESS_FIELDS}")
        self._new_block = block or (lambda rows, columns: np.empty((rows, columns)))
        self.warnings: list[str] = []
        self._resolve(dict(input_values or {}))

    # ------------------------------------------------------------------ wiring

    def _resolve(self, input_values: dict[str, float]) -> None:
        names = [c.name for c in self.components]
        if len(set(names)) != len(names):
            raise CosimError(f"component names must be unique, found {names}")
        offsets: dict[str, int] = {}
        self.columns: list[str] = []
        for component in self.components:
            for port in component.output_names:
                offsets[f"{component.name}.{port}"] = len(self.columns)
                self.columns.append(f"{component.name}.{port}")
        by_target: dict[str, str] = {}
        inputs = {f"{c.name}.{p}" for c in self.components for p in c.input_names}
        for connection in self.connections:
            if connection.source not in offsets:
                raise CosimError(f"connection {connection.source} -> {connection.target}: no output {connection.source!r}")
            if connection.target not in inputs:
                raise CosimError(f"connection {connection.source} -> {connection.target}: no input {connection.target!r}")
            if connection.target in by_target:
                raise CosimError(f"input {connection.target!r} is connected twice")
            by_target[connection.target] = connection.source
        for target in input_values:
            if target not in inputs or target in by_target:
                raise CosimError(f"input_values: {target!r} is not an unconnected input")
        # The signal vector is [t, outputs..., constants...]: slot 0 is the time column's place so
        # that a row is recorded with one copy, and unconnected inputs read constants at the end.
        constants: list[float] = []
        indices: list[list[int]] = []
        for component in self.components:
            index = []
            for port in component.input_names:
                target = f"{component.name}.{port}"
                if target in by_target:
                    index.append(1 + offsets[by_target[target]])
                else:
                    index.append(1 + len(self.columns) + len(constants))
                    value = input_values.get(target)
                    if value is None:
                        value = float(component.default_input(port)) if isinstance(component, HasStartValues) else 0.0
                        self.warnings.append(f"input {target} is not connected; it keeps {value:g}")
                    constants.append(float(value))
            indices.append(index)
        # All input buffers are views of one array, so that the inputs of every stateful
        # component are gathered with one take per step (Jacobi).
        stateful = [not c.feedthrough for c in self.components]
        order = [i for i, s in enumerate(stateful) if s] + [i for i, s in enumerate(stateful) if not s]
        self._all_inputs = np.zeros(sum(len(i) for i in indices))
        self._stateful_index = np.array([j for i in order if stateful[i] for j in indices[i]], dtype=np.intp)
        buffers: dict[int, np.ndarray] = {}
        position = 0
        for i in order:
            buffers[i] = self._all_inputs[position : position + len(indices[i])]
            position += len(indices[i])
        self._stateful_inputs = self._all_inputs[: len(self._stateful_index)]
        self._wiring: list[tuple[Component, np.ndarray, np.ndarray]] = [
            (c, np.array(indices[i], dtype=np.intp), buffers[i]) for i, c in enumerate(self.components)
        ]
        self._offsets = offsets
        self._vector = np.concatenate([[self.start], np.zeros(len(self.columns)), constants])
        self._row = self._vector[: 1 + len(self.columns)]
        self.signals = self._vector[1 : 1 + len(self.columns)]
        self._feedthrough_order()

    def _feedthrough_order(self) -> None:
        """Order the feedthrough blocks so each is evaluated after the blocks that feed it."""
        feedthrough = [w for w in self._wiring if w[0].feedthrough]
        producers = {}
        for component, _, _ in feedthrough:
            for port in component.output_names:
                producers[self._offsets[f"{component.name}.{port}"]] = component.name
        ordered: list[tuple[Component, np.ndarray, np.ndarray]] = []
        done: set[str] = set()
        pending = list(feedthrough)
        while pending:
            ready = [w for w in pending if all(producers.get(i - 1, w[0].name) in done | {w[0].name} for i in w[1])]
            if not ready:
                raise CosimError(f"algebraic loop among feedthrough blocks {[w[0].name for w in pending]}")
            for w in ready:
                ordered.append(w)
                done.add(w[0].name)
                pending.remove(w)
        self._feedthrough = ordered
        self._stateful = [w for w in self._wiring if not w[0].feedthrough]

    # ------------------------------------------------------------------ running

    def native_reason(self) -> str | None:
        """Why the compiled loop cannot run these components, or None when it can."""
        for component in self.components:
            if not isinstance(component, CompiledComponent):
                return f"{component.name} is a Python component ({type(component).__name__}); the compiled loop runs FMUs and the project's linear blocks"
            # A subclass that changes what a step does, but not what the compiled loop is told,
            # would be run as its parent: it takes the Python loop.
            kind = type(component)
            describer = _defined_in(kind, "native_part")
            stepping = [m for m in ("bind", "read", "step") if any(m in vars(base) for base in kind.__mro__)]
            changed = [m for m in stepping if not issubclass(describer, _defined_in(kind, m))]
            if changed:
                return f"{component.name} ({kind.__name__}) overrides {', '.join(changed)} of {describer.__name__}, which only the Python loop runs"
            reason = component.native_unsupported()
            if reason:
                return reason
        return None

    def _engine(self) -> tuple[str, str]:
        """The engine that will run, and why."""
        if self.engine == "python":
            return "python", "asked for (engine: python)"
        reason = self.native_reason()
        if reason is None:
            return "native", "asked for (engine: native)" if self.engine == "native" else "every component runs in the compiled loop"
        if self.engine == "native":
            raise CosimError(f"engine: native is not possible: {reason}")
        return "python", reason

    def run(self, sink: RowSink | None = None, *, timeout: float | None = None) -> RunResult:
        """Set up every component, run to the stop time and terminate, whatever happens.

        Parameters
        ----------
        sink
            Where the recorded rows go, block by block; by default they are kept in memory and
            returned in :attr:`RunResult.data` (with a sink, ``data`` holds no rows).
        timeout
            Seconds the set-up and the steps may take (None: no limit): past it the run stops
            between two steps, incomplete with the reason (:class:`~cosim.sim.time_limits.TimeLimit`).
            The limit is armed only where its stop is caught, and ends with the loop, so that it
            never cuts short the termination of the components, or anything after the run.
        """
        memory = MemoryRows() if sink is None else None
        target: RowSink = sink if sink is not None else memory  # type: ignore[assignment]
        engine, why = self._engine()
        started: list[Component] = []
        status: Literal["complete", "incomplete"] = "incomplete"
        reason: str | None = None
        interrupted = False
        self._progress = (0, 0)  # rows recorded, steps completed: what a failed run reports
        self._ended: SimulationEnded | None = None  # the component that ended the simulation, if one did
        self._last_row = math.nan  # the time of the last row of a run a component ended
        progress = self.progress
        progress[:] = (0, -1, Phase.LOOP, 0, 1 if engine == "native" else 0)
        limit = TimeLimit(timeout)
        limit.arm()
        try:
            for index, (component, _, _) in enumerate(self._wiring):
                progress[1:3] = (index, Phase.SETUP)
                component.setup(self.start, self.stop)
                started.append(component)
            self._stepping = []
            for component, _, buffer in self._wiring:
                offset = self._offsets[f"{component.name}.{component.output_names[0]}"] if component.output_names else 0
                stepping = component.bind(inputs=buffer, outputs=self.signals[offset : offset + len(component.output_names)])
                if stepping is None:
                    if not isinstance(component, SteppedComponent):
                        raise CosimError(f"{component.name}: bind() returned no Stepping and the component has no read and step methods")
                    stepping = Stepping(component.read, component.step)
                self._stepping.append(stepping)
            loop = self._native_loop if engine == "native" else self._python_loop
            reason = loop(target)
            limit.disarm()
            status = "complete" if reason is None else "incomplete"
            ended = self._ended
            if reason is None and ended is not None:
                # A component ended the simulation: complete, unless it did so for an error.
                status = "incomplete" if ended.failed else "complete"
                reason = str(ended) if ended.failed else f"{ended}; the last row is t = {self._last_row!r}"
        except (CosimError, FloatingPointError) as error:
            reason = str(error)
        except KeyboardInterrupt as stop:
            # Ctrl-C, SIGTERM, SIGHUP: stop now and return what was recorded, so the caller can keep it.
            interrupted = True
            how = f"stopped by {signal.Signals(stop.signum).name}" if isinstance(stop, Stopped) else "interrupted (Ctrl-C)"
            reason = f"{how} after {self._progress[1]} steps"
        finally:
            limit.disarm()
            statistics = _statistics(started)
            for component in reversed(started):
                progress[1:3] = (self.components.index(component), Phase.TERMINATE)
                try:
                    component.terminate()
                except CosimError as error:
                    reason = reason or f"terminate failed: {error}"
        rows, steps = self._progress
        columns = ["time", *self.columns]
        data = memory.array(len(columns)) if memory is not None else np.empty((0, len(columns)))
        return RunResult(
            columns,
            data,
            status,
            reason,
            steps,
            list(self.warnings),
            engine=engine,
            engine_reason=why,
            rows=rows,
            interrupted=interrupted,
            statistics=statistics,
        )

    def block_shape(self) -> tuple[int, int]:
        """The rows and columns of the block rows are recorded into (``[t, outputs...]``)."""
        return min(BLOCK_ROWS, self.steps // self.record_every + 2), 1 + len(self.columns)

    def _divergence_message(self, row: np.ndarray, column: int) -> str:
        name, value, t = self.columns[column - 1], row[column], float(row[0])
        if not math.isfinite(value):
            return f"diverged: {name} is not finite at t = {t!r}"
        return f"diverged: |{name}| = {abs(value):.6g} exceeds the divergence limit {self.divergence_limit:.6g} at t = {t!r}"

    def _python_loop(self, sink: RowSink) -> str | None:
        """The loop in Python: None when it reaches the stop time, else why it stopped."""
        vector, row_values = self._vector, self._row
        take = vector.take  # mode="wrap" skips the bounds-check buffering of take(out=...)
        calls = {id(w[0]): stepping for w, stepping in zip(self._wiring, self._stepping)}
        reads = [calls[id(c)].read for c, _, _ in self._stateful]
        feedthrough = [(calls[id(c)].read, index, buffer) for c, index, buffer in self._feedthrough]
        steps = [(calls[id(c)].step, calls[id(c)].read, index if len(index) else None, buffer) for c, index, buffer in self._stateful]
        step_calls = [calls[id(c)].step for c, _, _ in self._stateful]
        stateful_index, stateful_inputs = self._stateful_index, self._stateful_inputs
        start, h, n, every, limit = self.start, self.step_size, self.steps, self.record_every, self.divergence_limit
        gauss_seidel = self.algorithm == "gauss-seidel"
        block = self._new_block(*self.block_shape())
        points = np.empty(block.shape[0], dtype=np.int64)  # the k of each row in the block
        progress = self.progress
        progress[1:3] = (-1, Phase.LOOP)  # the Python loop says where it is, not in which call
        count = checked = total = 0
        k = 0
        last = n  # the last point: earlier when a component ends the simulation
        ended: SimulationEnded | None = None

        def flush(upto: int) -> None:
            nonlocal count, checked, total
            if upto:
                sink.write(block[:upto])
            total += upto
            count = checked = 0
            progress[3] = 0

        def first_divergence() -> int | None:
            # Rows are checked in groups (vectorised); the first bad row ends the recording.
            nonlocal checked
            values = block[checked:count, 1:]
            bad = ~np.isfinite(values)
            if math.isfinite(limit):
                bad |= np.abs(values) > limit
            found = np.flatnonzero(bad.any(axis=1))
            first = None if not found.size else checked + int(found[0])
            checked = count
            return first

        try:
            for k in range(n + 1):
                progress[0] = k
                t = start + k * h  # from k, never accumulated
                for read in reads:
                    read(t)
                for read, index, buffer in feedthrough:
                    take(index, out=buffer, mode="wrap")
                    read(t)
                if every == 1 or k % every == 0 or k == last:
                    block[count] = row_values
                    block[count, 0] = t
                    points[count] = k
                    count += 1
                    progress[3] = count
                    if count - checked >= 64 or count == len(block) or k == last:
                        bad = first_divergence()
                        if bad is not None:
                            row = block[bad].copy()
                            k = int(points[bad])
                            flush(bad + 1)
                            return self._divergence_message(row, divergence(row, limit) or 1)
                        if count == len(block):
                            flush(count)
                if k == last:
                    break
                # The step to the next grid point, t_k+1 - t_k: the last one ends exactly at the stop
                # time (t_k + h can overshoot it by an ulp, which FMUs that check stopTime refuse).
                t_next = start + (k + 1) * h
                h_k = t_next - t
                # A component that ends the simulation ends its step; the others finish theirs.
                if gauss_seidel:
                    # Each component steps with the outputs of those stepped before it at t_k+1.
                    for step, read, gather, buffer in steps:
                        if gather is not None:
                            take(gather, out=buffer, mode="wrap")
                        try:
                            step(t, h_k)
                        except SimulationEnded as end:
                            ended = ended or end
                        read(t_next)
                else:
                    # Jacobi: every stateful component's inputs at t_k in one gather, then the steps.
                    take(stateful_index, out=stateful_inputs, mode="wrap")
                    for step in step_calls:
                        try:
                            step(t, h_k)
                        except SimulationEnded as end:
                            ended = ended or end
                if ended is not None and last == n:
                    # Its point t_k+1 is the last row if the component got there, else t_k was.
                    last = k + 1 if reached(ended.time, t_next, h_k) else k
                    self._ended, self._last_row = ended, t if last == k else t_next
                    if last == k:
                        break
            flush(count)
            k = last
            return None
        except BaseException as error:
            # The rows recorded so far are kept; the checked ones end at the first bad row. A row
            # that diverged came before the failure (an FMU refusing the NaN computed from it):
            # the divergence is the reason, as the compiled loop, which checks every row, says.
            bad = first_divergence()
            if bad is None:
                flush(count)
                raise
            row = block[bad].copy()
            k = int(points[bad])
            flush(bad + 1)
            if not isinstance(error, Exception):  # Ctrl-C: the caller must still stop
                raise
            return self._divergence_message(row, divergence(row, limit) or 1)
        finally:
            self._progress = (total, k)

    def _native_loop(self, sink: RowSink) -> str | None:
        """The loop in compiled code (cosim/native/engine.c): the same semantics, the same bits."""
        from cosim.native.engine import NativeLoop

        compiled = [component for component, _, _ in self._wiring if isinstance(component, CompiledComponent)]
        assert len(compiled) == len(self._wiring), "native_reason() lets only compiled components here"
        parts = [component.native_part() for component in compiled]
        position = {id(c): i for i, (c, _, _) in enumerate(self._wiring)}
        loop = NativeLoop(
            parts,
            out_offsets=[1 + self._offsets[f"{c.name}.{c.output_names[0]}"] if c.output_names else 0 for c, _, _ in self._wiring],
            in_indices=[index for _, index, _ in self._wiring],
            stateful=[position[id(c)] for c, _, _ in self._stateful],
            feedthrough=[position[id(c)] for c, _, _ in self._feedthrough],
            vector=self._vector,
            n_recorded=1 + len(self.columns),
            start=self.start,
            step=self.step_size,
            steps=self.steps,
            every=self.record_every,
            gauss_seidel=self.algorithm == "gauss-seidel",
            divergence_limit=self.divergence_limit,
            progress=self.progress[:4],
        )
        block = self._new_block(*self.block_shape())
        total = steps = 0
        try:
            while True:
                outcome = loop.run(block)
                if outcome.rows:
                    sink.write(block[: outcome.rows])
                    self.progress[3] = 0
                total += outcome.rows
                steps = outcome.last if outcome.state == "done" else outcome.k
                if outcome.state in ("full", "paused"):
                    continue
                if outcome.state == "done":
                    if outcome.ended_component >= 0:
                        component = self._wiring[outcome.ended_component][0]
                        self._ended = component.native_ended(outcome.ended_time)  # type: ignore[attr-defined]
                        self._last_row = self.start + outcome.last * self.step_size
                    return None
                if outcome.state == "diverged":
                    return self._divergence_message(block[outcome.rows - 1], outcome.column)
                raise compiled[outcome.component].native_failure(outcome.call, outcome.status)
        finally:
            self._progress = (total, steps)
