"""The closed loop of a prepared scenario: plant FMU, wave exosystem FMU, observer, controller.

This is where the vehicle meets the generic master: :func:`build_components` turns a
:class:`~cosim.sim.prepare.Prepared` scenario into components and connections, and
:func:`run_prepared` runs them and names the recorded columns with contract names.
"""

from __future__ import annotations

import time as wallclock
from dataclasses import dataclass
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

__all__ = ["Outcome", "Prepared", "build_components", "prepare", "run_prepared", "run_scenario"]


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
    columns["controller.delta_s"] = FIN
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
        connections += [Connection(f"plant.{m.name}", f"controller.{m.contract}") for m in mapping.states]
        connections.append(Connection("controller.delta_s", f"plant.{mapping.fin.name}"))
        if feedforward and prepared.observer is not None:
            hat_names = [f"xi_hat[{i + 1}]" for i in range(n_design)]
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


@dataclass
class Outcome:
    """A finished run: the recorded rows under their CSV names (``time`` first) and the metadata."""

    result: RunResult
    metadata: dict[str, Any]

    @property
    def columns(self) -> list[str]:
        """The CSV columns, ``time`` first: the columns of ``result.data``."""
        return self.result.columns

    def to_frame(self) -> Any:
        """The rows as a pandas DataFrame under the CSV's column names."""
        return self.result.to_frame()


def run_prepared(prepared: Prepared) -> Outcome:
    """Run a prepared scenario through the master."""
    scenario = prepared.scenario
    components, connections, names = build_components(prepared)
    master = Master(
        components,
        connections,
        start=scenario.time.start,
        stop=scenario.time.stop,
        step=scenario.time.step,
        algorithm=scenario.master.algorithm,
        record_every=scenario.output.every,
        divergence_limit=scenario.master.divergence_limit,
    )
    began = wallclock.perf_counter()
    result = master.run()
    elapsed = wallclock.perf_counter() - began
    # CSV order: states, fin, forces, exosystem, estimate (the order of `names`).
    order = list(names)
    signals = result.signals
    keep = sorted((i for i, c in enumerate(signals) if c in names), key=lambda i: order.index(signals[i]))
    result.data = result.data[:, [0] + [1 + i for i in keep]]
    result.columns = ["time"] + [names[signals[i]] for i in keep]
    return Outcome(result, run_metadata(prepared, result, elapsed))


def run_scenario(scenario: Scenario) -> Outcome:
    """Prepare and run one scenario."""
    return run_prepared(prepare(scenario))
