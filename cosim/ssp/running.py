"""An SSP system run by the workbench's master (``docs/ssp.md``).

Each component is an :class:`~cosim.fmu.slave.FmuSlave` with the SSD's bound parameters as start
values, set before initialisation and never again; its inputs are the connected input connectors
only, so an unconnected input is never set during the run (as libcosim and FMPy leave it: an FMU
may consume an input's start value once, or refuse a set it does not expect). Each connection is
a :class:`~cosim.sim.master.Connection`, through a direct-feedthrough block
``y = factor u + offset`` when it carries an ``ssc:LinearTransformation``. The master steps
them with fixed-step Jacobi (every FMU steps over [t_k, t_k + h] with the outputs of t_k), the
algorithm libcosim's fixed-step execution also uses, so the two give the same results.

The result has ``time`` and one column ``component.connector`` per connector, in the SSD's order:
an output as the FMU gives it at t_k, an input as the value it is given over [t_k, t_k + h] (its
source's output at t_k, transformed, or its start value when unconnected), a parameter as its
bound (or start) value.
"""

from __future__ import annotations

import time as wallclock
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import InputError
from cosim.fmu.slave import FmuSlave
from cosim.sim.closed_loop import Outcome
from cosim.sim.gain import MatrixGain
from cosim.sim.master import Component as MasterComponent
from cosim.sim.master import Connection as MasterConnection
from cosim.sim.master import Master, RunResult
from cosim.sim.result_files import ResultWriter
from cosim.sim.result_size import size_problem
from cosim.ssp.model import Component, LinearTransformation, SystemStructure
from cosim.ssp.reading import OMS_ANNOTATION
from cosim.time_grid import step_count

__all__ = ["SSP_RESULT_FORMAT", "SystemJob", "TransformationBlock", "time_grid"]

#: The ``format`` field of an SSP run's metadata JSON.
SSP_RESULT_FORMAT = "auv-cosim-ssp-result/1"


class TransformationBlock(MatrixGain):
    """Direct-feedthrough block ``y = factor u + offset``: an ssc:LinearTransformation in the loop."""

    def __init__(self, transformation: LinearTransformation, *, name: str) -> None:
        offset = float(transformation.offset)
        factor = np.array([[transformation.factor]])
        super().__init__(factor, inputs=("u",), outputs=("y",), name=name, offset=[offset] if offset else None)


def time_grid(system: SystemStructure, *, stop: float | None, step: float | None) -> tuple[float, float, float]:
    """Start, stop and step of a run: the options, else the SSD's default experiment.

    Raises
    ------
    InputError
        No stop time or step size from either, or a stop time off the grid t_0 + k h.
    """
    experiment = system.experiment
    start = experiment.start
    stop = stop if stop is not None else experiment.stop
    step = step if step is not None else experiment.step
    problems = []
    if stop is None:
        problems.append(f"{system.source}: ssd:DefaultExperiment has no stopTime; give one with --stop T")
    if step is None:
        problems.append(
            f"{system.source}: no step size: give one with --step H, or in ssd:DefaultExperiment's "
            "com.opensimulationplatform annotation (osp:FixedStepAlgorithm baseStepSize)"
        )
    if problems:
        raise InputError(problems)
    assert stop is not None and step is not None
    try:
        step_count(start, stop, step)
    except InputError as error:
        raise InputError(f"{system.source}: start {start!r}, stop {stop!r}, step {step!r}: {error}") from None
    return start, stop, step


def _slave(component: Component, connected: set[str], tolerance: float | None) -> FmuSlave:
    """The FMU slave of a component, whose inputs are its connected input connectors.

    ``tolerance`` goes to the FMU's solver (None: the FMU's own DefaultExperiment tolerance)."""
    assert component.fmu is not None
    return FmuSlave(
        component.fmu,
        name=component.name,
        inputs=[c.name for c in component.connectors if c.kind == "input" and f"{component.name}.{c.name}" in connected],
        outputs=[c.name for c in component.connectors if c.kind == "output"],
        start_values=component.start_values,
        tolerance=tolerance,
        description=component.fmu.description,
    )


def _wiring(
    system: SystemStructure, tolerance: float | None
) -> tuple[list[MasterComponent], list[MasterConnection], dict[str, tuple[str, LinearTransformation | None]]]:
    """The master's components and connections, and the source of each connected input."""
    connected = {connection.target for connection in system.connections}
    components: list[MasterComponent] = [_slave(c, connected, tolerance) for c in system.components]
    connections: list[MasterConnection] = []
    sources: dict[str, tuple[str, LinearTransformation | None]] = {}
    for index, connection in enumerate(system.connections):
        sources[connection.target] = (connection.source, connection.transformation)
        if connection.transformation is None:
            connections.append(MasterConnection(connection.source, connection.target))
            continue
        block = TransformationBlock(connection.transformation, name=f"transformation {index + 1}")
        components.append(block)
        connections += [MasterConnection(connection.source, f"{block.name}.u"), MasterConnection(f"{block.name}.y", connection.target)]
    return components, connections, sources


def _result_plan(
    system: SystemStructure, layout: list[str], slaves: dict[str, FmuSlave], sources: dict[str, tuple[str, LinearTransformation | None]]
) -> tuple[list[str], np.ndarray, dict[int, tuple[float, float]], dict[int, float]]:
    """The result's columns (``time`` and one per connector) and how each comes from a recorded row
    (``[t, layout...]``): the row position it copies, the linear transformation applied to it (a
    connected input's), or the constant it holds (a parameter, an unconnected input)."""
    at = {port: 1 + i for i, port in enumerate(layout)}
    columns, positions = ["time"], [0]
    transformed: dict[int, tuple[float, float]] = {}
    constants: dict[int, float] = {}
    for component in system.components:
        slave = slaves[component.name]
        for connector in component.connectors:
            name = f"{component.name}.{connector.name}"
            j = len(columns)
            columns.append(name)
            if connector.kind == "output":
                positions.append(at[name])
            elif name in sources:
                source, transformation = sources[name]
                positions.append(at[source])
                if transformation is not None:
                    transformed[j] = (transformation.factor, transformation.offset)
            else:  # a parameter, or an unconnected input: its start value throughout
                positions.append(0)
                constants[j] = _start_value(slave, component, connector.name)
    return columns, np.array(positions, dtype=np.intp), transformed, constants


def _start_value(slave: FmuSlave, component: Component, name: str) -> float:
    """A variable's bound value, else the FMU's start value, as a number (NaN: none)."""
    value = component.start_values.get(name, slave.variables[name].start)
    if isinstance(value, str):
        text = value.strip().lower()
        return float(text in ("true", "1")) if text in ("true", "false") else float(text)
    return float(value) if value is not None else float("nan")


def _unconnected(system: SystemStructure, slaves: dict[str, FmuSlave], sources: dict[str, Any]) -> list[str]:
    """A warning for each input connector that no connection drives."""
    return [
        f"input {component.name}.{connector.name} is not connected: it keeps its start value "
        f"{_start_value(slaves[component.name], component, connector.name):g}, set before initialisation"
        for component in system.components
        for connector in component.connectors
        if connector.kind == "input" and f"{component.name}.{connector.name}" not in sources
    ]


def _metadata(
    system: SystemStructure,
    result: RunResult,
    grid: tuple[float, float, float],
    given: dict[str, bool],
    elapsed: float,
    warnings: list[str],
    slaves: dict[str, FmuSlave],
    tolerance: float | None,
) -> dict[str, Any]:
    from cosim.sim.metadata import package_versions

    if given["tolerance"]:
        tolerance_from = "--tolerance"
    elif tolerance is not None:
        tolerance_from = f"ssc:Annotation {OMS_ANNOTATION} relativeTolerance"
    else:
        tolerance_from = "each FMU's DefaultExperiment tolerance (system.components.*.tolerance)"

    components = {}
    units: dict[str, str] = {"time": "s"}
    for component in system.components:
        assert component.fmu is not None
        description = component.fmu.description
        components[component.name] = {
            "source": component.source,
            "path": str(component.fmu.path),
            "sha256": component.fmu.sha256,
            "fmi_version": description.fmiVersion,
            "model_name": description.modelName,
            "description": description.description,
            "generation_tool": description.generationTool,
            "parameters": {p.name: p.value for p in component.parameters},
            "tolerance": slaves[component.name].tolerance,
        }
        for connector in component.connectors:
            units[f"{component.name}.{connector.name}"] = connector.unit or ""
    start, stop, step = grid
    return {
        "format": SSP_RESULT_FORMAT,
        "name": system.name,
        "status": result.status,
        "reason": result.reason,
        "steps_completed": result.steps,
        "wall_time_s": elapsed,
        "source": system.source,
        "system": {
            "name": system.name,
            "description": system.description,
            "components": components,
            "connections": [
                {
                    "source": c.source,
                    "target": c.target,
                    **({"factor": c.transformation.factor, "offset": c.transformation.offset} if c.transformation else {}),
                }
                for c in system.connections
            ],
        },
        "experiment": {
            "start": start,
            "stop": stop,
            "step": step,
            "tolerance": tolerance,
            "stop_from": "--stop" if given["stop"] else "ssd:DefaultExperiment stopTime",
            "step_from": "--step" if given["step"] else "osp:FixedStepAlgorithm baseStepSize",
            "tolerance_from": tolerance_from,
        },
        "master": {"algorithm": "jacobi", "step": step},
        "units": units,
        "warnings": warnings + list(result.warnings),
        "versions": package_versions(),
    }


class SystemJob:
    """An SSP system made ready to run (:class:`cosim.sim.isolated.IsolatedJob`): its master's
    components and connections, its grid and tolerance, the result's columns and file.

    Parameters
    ----------
    system
        Read by :func:`cosim.ssp.reading.open_system`, its FMUs located.
    csv
        Where the result goes.
    stop, step
        Override the default experiment's stop time and the annotation's step size.
    tolerance
        The relative tolerance every FMU's solver is given, overriding the system's (OMSimulator's
        annotation); without either, each FMU's own DefaultExperiment tolerance.

    Raises
    ------
    InputError
        No stop time or step size, a grid that does not end at the stop time, or a result too
        big to hold. A run that starts and fails is not raised: its outcome says ``incomplete``.
    """

    def __init__(
        self, system: SystemStructure, *, csv: Path, stop: float | None = None, step: float | None = None, tolerance: float | None = None
    ) -> None:
        self.system = system
        self.name = system.name
        self.csv = csv
        self.grid = time_grid(system, stop=stop, step=step)
        self.given = {"stop": stop is not None, "step": step is not None, "tolerance": tolerance is not None}
        self.tolerance = tolerance if tolerance is not None else system.experiment.tolerance
        self._components, self._connections, self._sources = _wiring(system, self.tolerance)
        self._slaves = {c.name: c for c in self._components if isinstance(c, FmuSlave)}
        master = self._master()
        self.columns, self._positions, self._transformed, self._constants = _result_plan(
            system, master.columns, self._slaves, self._sources
        )
        too_big = size_problem(steps=master.steps, every=1, columns=len(self.columns))
        if too_big:  # also with --stop and --step: before anything runs
            raise InputError(f"{system.source}: {too_big}")
        self.block_shape = master.block_shape()

    def _master(self, progress: np.ndarray | None = None, block: Callable[[int, int], np.ndarray] | None = None) -> Master:
        start, stop, step = self.grid
        return Master(self._components, self._connections, start=start, stop=stop, step=step, progress=progress, block=block)

    def result_rows(self, rows: np.ndarray) -> np.ndarray:
        """Rows of the master's block as rows of the result's columns."""
        out = rows[:, self._positions]
        for j, (factor, offset) in self._transformed.items():
            out[:, j] = factor * out[:, j] + offset
        for j, value in self._constants.items():
            out[:, j] = value
        return out

    def run(
        self,
        *,
        progress: np.ndarray | None = None,
        block: Callable[[int, int], np.ndarray] | None = None,
        timeout: float | None = None,
        loop_over: Callable[[], None] = lambda: None,
    ) -> tuple[Outcome, dict[str, float]]:
        """Run the system, writing its result as the rows come; its outcome (no headline metrics:
        they are the AUV loop's)."""
        master = self._master(progress, block)
        with ResultWriter(self.csv, self.columns) as writer:
            began = wallclock.perf_counter()
            result = master.run(_Transformed(self, writer), timeout=timeout)
            loop_over()
            elapsed = wallclock.perf_counter() - began
            metadata = self.metadata(result, elapsed)
            files = writer.finish(metadata)
        return Outcome(result, metadata, files), {}

    def where(self, progress: np.ndarray) -> str:
        from cosim.sim.isolated import where_in

        start, _, step = self.grid
        components = [(c.name, c.path, str(c.fmi_version)) if isinstance(c, FmuSlave) else (c.name, None, "2.0") for c in self._components]
        return where_in(progress, start=start, step=step, components=components)

    def metadata(self, result: RunResult, elapsed: float) -> dict[str, Any]:
        warnings = _unconnected(self.system, self._slaves, self._sources)
        return _metadata(self.system, result, self.grid, self.given, elapsed, warnings, self._slaves, self.tolerance)


class _Transformed:
    """A row sink that hands the result's columns of every block to ``writer``."""

    def __init__(self, job: SystemJob, writer: ResultWriter) -> None:
        self._job, self._writer = job, writer

    def write(self, rows: np.ndarray) -> None:
        self._writer.write(self._job.result_rows(rows))
