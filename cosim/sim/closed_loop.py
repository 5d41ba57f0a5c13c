"""The closed loop of a prepared scenario: plant FMU, wave exosystem FMU, observer, controller.

This is where the vehicle meets the generic master: :func:`build_components` turns a
:class:`~cosim.sim.prepare.Prepared` scenario into components and connections, and
:func:`run_prepared` runs them and names the recorded columns with contract names, in memory;
:func:`run_to_files` writes the result file as the rows come.
"""

from __future__ import annotations

import time as wallclock
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cosim.contract import DISTURBANCES, FIN, STATES
from cosim.control.blocks import DiscreteObserverBlock, StateFeedbackController
from cosim.fmu.slave import FmuSlave
from cosim.scenario.model import Scenario
from cosim.sim.gain import MatrixGain
from cosim.sim.master import Component, Connection, Master, RunResult
from cosim.sim.metadata import run_metadata
from cosim.sim.prepare import Prepared, prepare
from cosim.sim.recording import MemoryRows, SelectedColumns
from cosim.sim.result_files import ResultWriter
from cosim.sim.time_limits import time_limit

__all__ = ["KEPT_IN_MEMORY", "Outcome", "Prepared", "build_components", "prepare", "run_prepared", "run_scenario", "run_to_files"]


def _wave_parameters(G: np.ndarray, H: np.ndarray, xi0: np.ndarray) -> dict[str, Any]:
    """Start values of the WaveExosystem FMU for the leading n x n block.

    The FMU's defaults (paper case 1) are non-zero only in the first two states, so setting
    the leading max(n, 2) block overrides every default that matters and leaves the rest zero.
    """
    n = G.shape[0]
    m = max(n, 2)

    def pad(a: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
        return np.pad(a, [(0, s - d) for s, d in zip(shape, a.shape)])

    G, H, xi0 = pad(G, (m, m)), pad(H, (4, m)), pad(xi0, (m,))
    values: dict[str, Any] = {"n": n}
    values.update({f"G[{i + 1},{j + 1}]": float(G[i, j]) for i in range(m) for j in range(m)})
    values.update({f"H[{c + 1},{j + 1}]": float(H[c, j]) for c in range(4) for j in range(m)})
    values.update({f"xi0[{i + 1}]": float(xi0[i]) for i in range(m)})
    return values


def build_components(prepared: Prepared) -> tuple[list[Component], list[Connection], dict[str, str]]:
    """The components, their connections, and the CSV column name of each recorded signal."""
    scenario = prepared.scenario
    mapping = prepared.plant_map
    state_names = [m.name for m in mapping.states]
    plant_inputs = [mapping.fin.name] + [m.name for m in mapping.disturbances] + list(mapping.disturbance_matrix)
    plant = FmuSlave(
        prepared.plant.path,
        name="plant",
        inputs=plant_inputs,
        outputs=state_names,
        start_values=scenario.plant.parameters,
        scales=mapping.scales(),
        tolerance=scenario.plant.tolerance,
        description=prepared.plant.description,
    )
    components: list[Component] = [plant]
    connections: list[Connection] = []
    columns = {f"plant.{m.name}": m.contract for m in mapping.states}
    exo = prepared.exosystem
    nxi = 0 if exo is None else exo.G.shape[0]
    xi_names = [f"xi[{i + 1}]" for i in range(nxi)]
    if exo is not None:
        assert prepared.waves is not None
        waves = FmuSlave(
            prepared.waves.path,
            name="waves",
            outputs=list(DISTURBANCES) + xi_names,
            start_values=_wave_parameters(exo.G, exo.H, exo.xi0),
            tolerance=scenario.disturbance.tolerance if scenario.disturbance is not None else None,
            description=prepared.waves.description,
        )
        components.insert(0, waves)  # before the plant: with Gauss-Seidel the plant sees F at t_k+1
        connections += [Connection(f"waves.{m.contract}", f"plant.{m.name}") for m in mapping.disturbances]
        if mapping.disturbance_matrix:
            targets = list(mapping.disturbance_matrix)
            gain = MatrixGain(np.array(list(mapping.disturbance_matrix.values())), inputs=DISTURBANCES, outputs=targets, name="wave_map")
            components.append(gain)
            connections += [Connection(f"waves.{d}", f"wave_map.{d}") for d in DISTURBANCES]
            connections += [Connection(f"wave_map.{t}", f"plant.{t}") for t in targets]
        columns.update({f"waves.{d}": d for d in DISTURBANCES})
        columns.update({f"waves.{x}": x for x in xi_names})
    design = prepared.design
    controller = scenario.controller
    if design is not None:
        n_design = design.K_xi.shape[1] if controller.type != "lqr" else 0
        feedforward = [f"xi[{i + 1}]" for i in range(n_design)]
        gain_ff = design.K_xi if feedforward else np.zeros((1, 0))
        block = StateFeedbackController(design.K, gain_ff, state_inputs=STATES, feedforward_inputs=feedforward, limit=controller.fin_limit)
        components.append(block)
        columns["controller.delta_s"] = FIN
        connections += [Connection(f"plant.{m.name}", f"controller.{m.contract}") for m in mapping.states]
        connections.append(Connection("controller.delta_s", f"plant.{mapping.fin.name}"))
        if prepared.estimates:
            assert prepared.observer is not None
            hat_names = [f"xi_hat[{i + 1}]" for i in range(prepared.estimates)]
            initial = controller.observer.xi0 if controller.observer is not None else None
            observer = DiscreteObserverBlock(
                prepared.observer.Phi,
                prepared.observer.L,
                prepared.observer.H,
                inputs=DISTURBANCES,
                outputs=hat_names,
                initial=None if initial is None else np.array(initial),
            )
            # First in the Gauss-Seidel order: the discrete observer samples F_k, before the waves step.
            components.insert(0, observer)
            connections += [Connection(f"waves.{d}", f"observer.{d}") for d in DISTURBANCES]
            connections += [Connection(f"observer.{h}", f"controller.{x}") for h, x in zip(hat_names, feedforward)]
            columns.update({f"observer.{h}": h for h in hat_names})
        elif feedforward:  # ideal feedforward: the true exosystem state
            connections += [Connection(f"waves.{x}", f"controller.{x}") for x in xi_names]
    return components, connections, columns


#: The columns a streamed run also keeps in memory (those of them it writes): what the
#: headline metrics read, a few MB however long the run.
KEPT_IN_MEMORY = (*STATES, FIN)


@dataclass
class Outcome:
    """A finished run: its rows under the result's column names (``time`` first) and the metadata.

    A run written as it went (:func:`run_to_files`) keeps only the :data:`KEPT_IN_MEMORY`
    columns in ``result``; ``files`` are the CSV and JSON it wrote.
    """

    result: RunResult
    metadata: dict[str, Any]
    files: tuple[Path, Path] | None = None

    @property
    def columns(self) -> list[str]:
        """The columns of ``result.data``, ``time`` first."""
        return self.result.columns

    def to_frame(self) -> Any:
        """The rows as a pandas DataFrame under the result's column names."""
        return self.result.to_frame()


def _master(
    prepared: Prepared, progress: np.ndarray | None = None, block: Callable[[int, int], np.ndarray] | None = None
) -> tuple[Master, dict[str, str]]:
    scenario = prepared.scenario
    components, connections, names = build_components(prepared)
    assert sorted(names.values()) == sorted(prepared.columns), "Prepared.columns and build_components disagree"
    master = Master(
        components,
        connections,
        start=scenario.time.start,
        stop=scenario.time.stop,
        step=scenario.time.step,
        algorithm=scenario.master.algorithm,
        record_every=scenario.output.every,
        divergence_limit=scenario.master.divergence_limit,
        engine=scenario.master.engine,
        progress=progress,
        block=block,
    )
    return master, names


def written_selection(prepared: Prepared) -> tuple[tuple[int, int], list[int]]:
    """The shape of the master's row block and where the result's columns are in a row, for a
    process that must write rows the run recorded but did not hand on (a crashed child's)."""
    master, names = _master(prepared)
    return master.block_shape(), _selection(master, names, prepared.written_columns)


def _selection(master: Master, names: dict[str, str], wanted: list[str]) -> list[int]:
    """The positions in a recorded row (``[t, master columns...]``) of the ``wanted`` result columns."""
    position = {names[column]: 1 + i for i, column in enumerate(master.columns) if column in names}
    return [0 if name == "time" else position[name] for name in wanted]


def run_prepared(prepared: Prepared) -> Outcome:
    """Run a prepared scenario through the master, every written column kept in memory."""
    master, names = _master(prepared)
    columns = prepared.written_columns
    memory = MemoryRows()
    began = wallclock.perf_counter()
    result = master.run(SelectedColumns([(_selection(master, names, columns), memory)]))
    elapsed = wallclock.perf_counter() - began
    result.columns, result.data = columns, memory.array(len(columns))
    return Outcome(result, run_metadata(prepared, result, elapsed))


def run_to_files(
    prepared: Prepared,
    *,
    csv: Path | None = None,
    annotate: Callable[[dict[str, Any], RunResult], None] | None = None,
    progress: np.ndarray | None = None,
    block: Callable[[int, int], np.ndarray] | None = None,
    timeout: float | None = None,
) -> Outcome:
    """Run a prepared scenario, writing its result CSV as the rows come (to ``csv``, default
    the scenario's ``output.csv``).

    Memory stays bounded however long the run: the CSV is written block by block and only the
    :data:`KEPT_IN_MEMORY` columns stay in memory (for the headline metrics). A run that stops
    early still writes its rows, as the incomplete result; an exception leaves the result paths
    as they were. ``annotate(metadata, result)`` may add to the metadata before the JSON is
    written (a batch adds its run's place in the batch and the headline metrics). ``progress``
    and ``block`` go to the :class:`~cosim.sim.master.Master` (a watching process's record).
    ``timeout`` [s] limits the run itself (set-up, steps, termination), not the writing of its
    files: past it the run stops between two steps and is written as incomplete.
    """
    master, names = _master(prepared, progress, block)
    columns = prepared.written_columns
    kept = ["time", *(c for c in columns if c in KEPT_IN_MEMORY)]
    memory = MemoryRows()
    with ResultWriter(csv or prepared.scenario.output.csv, columns) as writer:
        sink = SelectedColumns([(_selection(master, names, columns), writer), (_selection(master, names, kept), memory)])
        began = wallclock.perf_counter()
        with time_limit(timeout):
            result = master.run(sink)
        elapsed = wallclock.perf_counter() - began
        result.columns, result.data = kept, memory.array(len(kept))
        metadata = run_metadata(prepared, result, elapsed, columns=columns)
        if annotate is not None:
            annotate(metadata, result)
        files = writer.finish(metadata)
    return Outcome(result, metadata, files)


def run_scenario(scenario: Scenario) -> Outcome:
    """Prepare and run one scenario."""
    return run_prepared(prepare(scenario))
