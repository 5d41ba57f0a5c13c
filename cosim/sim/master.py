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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np

from cosim.errors import CosimError, SimulationError
from cosim.time_grid import step_count

Algorithm = Literal["jacobi", "gauss-seidel"]


class Component(Protocol):
    """What the master needs of a component (an FMU slave or a Python block)."""

    name: str
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    feedthrough: bool  # outputs at t_k depend on inputs at t_k (a controller), not only on state

    def setup(self, start_time: float, stop_time: float | None) -> None: ...

    def bind(self, *, inputs: np.ndarray, outputs: np.ndarray) -> None:
        """Receive the buffers the component reads its inputs from and writes its outputs to."""

    def read(self, time: float) -> None:
        """Make the outputs at ``time`` available in the output buffer."""

    def step(self, time: float, step_size: float) -> None:
        """Advance over [time, time + step_size] with the inputs in the input buffer.

        All inputs of a step are gathered before any component steps, so a component may
        update its output buffer here; the master reads it again before using it.
        """

    def terminate(self) -> None: ...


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
        ``"complete"`` or ``"incomplete"`` (stopped early, ``reason`` says why).
    steps
        Communication steps completed.
    """

    columns: list[str]
    data: np.ndarray
    status: Literal["complete", "incomplete"]
    reason: str | None = None
    steps: int = 0
    warnings: list[str] = field(default_factory=list)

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
        a value that is not finite, since what is large depends on the system.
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
        self.signals = np.zeros(len(self.columns))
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
                        default = getattr(component, "default_input", None)
                        value = float(default(port)) if default is not None else 0.0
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

    def run(self) -> RunResult:
        """Set up every component, run to the stop time and terminate, whatever happens."""
        rows = self.steps // self.record_every + 1 + (1 if self.steps % self.record_every else 0)
        data = np.empty((rows, 1 + len(self.columns)))
        started: list[Component] = []
        status: Literal["complete", "incomplete"] = "incomplete"
        reason: str | None = None
        row = k = 0
        self._progress = (0, 0)  # rows recorded, steps completed: what a failed run reports
        try:
            for component, _, _ in self._wiring:
                component.setup(self.start, self.stop)
                started.append(component)
            for component, _, buffer in self._wiring:
                offset = self._offsets[f"{component.name}.{component.output_names[0]}"] if component.output_names else 0
                component.bind(inputs=buffer, outputs=self.signals[offset : offset + len(component.output_names)])
            row, k = self._loop(data)
            status = "complete"
        except (CosimError, FloatingPointError) as error:
            reason = str(error)
            row, k = self._progress
        finally:
            for component in reversed(started):
                try:
                    component.terminate()
                except CosimError as error:
                    reason = reason or f"terminate failed: {error}"
        return RunResult(["time", *self.columns], data[:row], status, reason, k, list(self.warnings))

    def _loop(self, data: np.ndarray) -> tuple[int, int]:
        vector, row_values = self._vector, self._row
        take = vector.take  # mode="wrap" skips the bounds-check buffering of take(out=...)
        reads = [c.read for c, _, _ in self._stateful]
        feedthrough = [(c.read, index, buffer) for c, index, buffer in self._feedthrough]
        steps = [(c.step, c.read, index if len(index) else None, buffer) for c, index, buffer in self._stateful]
        step_calls = [c.step for c, _, _ in self._stateful]
        stateful_index, stateful_inputs = self._stateful_index, self._stateful_inputs
        start, h, n, every = self.start, self.step_size, self.steps, self.record_every
        gauss_seidel = self.algorithm == "gauss-seidel"
        row = k = recorded_k = 0
        last_checked = 0
        try:
            for k in range(n + 1):
                t = start + k * h  # from k, never accumulated
                for read in reads:
                    read(t)
                for read, index, buffer in feedthrough:
                    take(index, out=buffer, mode="wrap")
                    read(t)
                if every == 1 or k % every == 0 or k == n:
                    data[row] = row_values
                    row += 1
                    recorded_k = k
                    if row - last_checked >= 64 or k == n:
                        self._fill_times(data, last_checked, row, recorded_k)
                        self._check_divergence(data[last_checked:row])
                        last_checked = row
                if k == n:
                    break
                # The step to the next grid point, t_k+1 - t_k: the last one ends exactly at the stop
                # time (t_k + h can overshoot it by an ulp, which FMUs that check stopTime refuse).
                t_next = start + (k + 1) * h
                h_k = t_next - t
                if gauss_seidel:
                    # Each component steps with the outputs of those stepped before it at t_k+1.
                    for step, read, gather, buffer in steps:
                        if gather is not None:
                            take(gather, out=buffer, mode="wrap")
                        step(t, h_k)
                        read(t_next)
                else:
                    # Jacobi: every stateful component's inputs at t_k in one gather, then the steps.
                    take(stateful_index, out=stateful_inputs, mode="wrap")
                    for step in step_calls:
                        step(t, h_k)
        finally:
            # Rows recorded so far and steps completed, for a run that stops early.
            self._progress = (row, k)
            self._fill_times(data, 0, row, recorded_k)
        return row, n

    def _fill_times(self, data: np.ndarray, first: int, last: int, last_step: int) -> None:
        """Write t = start + k h into recorded rows [first, last), the last taken at step last_step.

        The loop leaves the time column alone (nothing reads the time from the signal vector)
        and fills it in blocks from the integer step index of each row: row r is step
        r * record_every, except the final row, which is the last step.
        """
        steps = np.arange(first, last) * self.record_every
        if last > first:
            steps[-1] = last_step
        data[first:last, 0] = self.start + steps * self.step_size

    def _check_divergence(self, rows: np.ndarray) -> None:
        values = rows[:, 1:]
        if not np.isfinite(values).all():
            bad_row, bad_column = np.argwhere(~np.isfinite(values))[0]
            raise SimulationError(f"diverged: {self.columns[bad_column]} is not finite at t = {float(rows[bad_row, 0])!r}")
        magnitude = np.abs(values)
        if (magnitude > self.divergence_limit).any():
            bad_row, bad_column = np.argwhere(magnitude > self.divergence_limit)[0]
            raise SimulationError(
                f"diverged: |{self.columns[bad_column]}| = {magnitude[bad_row, bad_column]:.6g} exceeds "
                f"the divergence limit {self.divergence_limit:.6g} at t = {float(rows[bad_row, 0])!r}"
            )
