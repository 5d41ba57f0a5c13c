"""The closed loop of a prepared scenario, described once: blocks, ports, connections, columns.

:func:`describe_loop` says what a run is made of, as plain data, without instantiating anything:
the blocks (the plant and wave FMUs, the gain that spreads the wave channels over a foreign
plant's inputs, the observer, the controller) with their ports, the connections between the
ports, and which port each column of the result records, under which name. Everything that
needs the loop's shape derives it from here:

- the master's components and connections (:meth:`ClosedLoop.components`,
  :attr:`ClosedLoop.connections`), in :mod:`cosim.sim.closed_loop`;
- the result's columns (:attr:`ClosedLoop.columns`) and where they sit in a recorded row
  (:meth:`ClosedLoop.row_positions`), also for a process that never builds the loop (the parent
  of a run's process, recovering a crashed child's rows);
- the SSP export (:mod:`cosim.ssp.export`), which asks the loop where each contract signal comes
  from (:meth:`ClosedLoop.source_of`) and goes to.

A controller of any kind (the built-in state feedback, a Python object, a controller FMU) is one
block with the contract signals as its ports.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.contract import DISTURBANCES, FIN, FIN_APPLIED, REFERENCE, STATES, estimates, exosystem_states
from cosim.control.bias_observer import BIAS_OUTPUTS
from cosim.control.law import LawSpec
from cosim.control.plugins import ControllerContext, FactoryRef
from cosim.control.reference import REFERENCE_OUTPUTS, ReferenceSchedule, prefilter_matrix
from cosim.errors import InputError
from cosim.fmu.ref import FmuRef
from cosim.sim.master import Component, Connection
from cosim.sim.recording import BLOCK_ROWS
from cosim.waves.wave_fmu import takes_blocks

if TYPE_CHECKING:
    from cosim.sim.prepare import Prepared

__all__ = [
    "Block",
    "ClosedLoop",
    "Column",
    "DepthLawSpec",
    "FmuBlock",
    "GainBlock",
    "LimiterBlock",
    "LinearStateSpec",
    "ObserverBlock",
    "PythonControllerSpec",
    "ScheduleSpec",
    "StateFeedbackBlock",
    "describe_loop",
    "wave_start_values",
]


@dataclass(frozen=True, eq=False)
class Block:
    """One block of the loop: its name and ports; :meth:`build` makes the master's component.

    ``inputs`` and ``outputs`` are the names the component knows its ports by (an FMU's own
    variable names); ``feedthrough`` whether its outputs at t_k depend on its inputs at t_k.
    """

    name: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]

    @property
    def feedthrough(self) -> bool:
        return False

    def build(self) -> Component:
        raise NotImplementedError(type(self).__name__)


@dataclass(frozen=True, eq=False)
class FmuBlock(Block):
    """An FMU instance (:class:`~cosim.fmu.slave.FmuSlave`): ports by the FMU's variable names,
    ``scales`` where the FMU's unit is not the loop's (FMU value = scale * loop value)."""

    fmu: FmuRef = field(kw_only=True)
    start_values: Mapping[str, Any] = field(kw_only=True, default_factory=dict)
    scales: Mapping[str, float] = field(kw_only=True, default_factory=dict)
    offsets: Mapping[str, float] = field(kw_only=True, default_factory=dict)  # FMU value = scale * loop value + offset
    tolerance: float | None = field(kw_only=True, default=None)

    def build(self) -> Component:
        from cosim.fmu.slave import FmuSlave

        return FmuSlave(
            self.fmu,
            name=self.name,
            inputs=self.inputs,
            outputs=self.outputs,
            start_values=self.start_values,
            scales=self.scales,
            offsets=self.offsets,
            tolerance=self.tolerance,
            description=self.fmu.description,
        )


@dataclass(frozen=True, eq=False)
class GainBlock(Block):
    """``y = M u``: the wave channels onto a foreign plant's force inputs."""

    matrix: np.ndarray = field(kw_only=True)

    @property
    def feedthrough(self) -> bool:
        return True

    def build(self) -> Component:
        from cosim.sim.gain import MatrixGain

        return MatrixGain(self.matrix, inputs=self.inputs, outputs=self.outputs, name=self.name)


@dataclass(frozen=True, eq=False)
class ObserverBlock(Block):
    """The discrete disturbance observer (:class:`~cosim.control.blocks.DiscreteObserverBlock`)."""

    Phi: np.ndarray = field(kw_only=True)
    L: np.ndarray = field(kw_only=True)
    H: np.ndarray = field(kw_only=True)
    initial: np.ndarray | None = field(kw_only=True, default=None)

    def build(self) -> Component:
        from cosim.control.blocks import DiscreteObserverBlock

        return DiscreteObserverBlock(
            self.Phi, self.L, self.H, inputs=self.inputs, outputs=self.outputs, initial=self.initial, name=self.name
        )


@dataclass(frozen=True, eq=False)
class StateFeedbackBlock(Block):
    """The built-in control law ``u = sat(-K x - K_xi xi)`` (:class:`~cosim.control.blocks.StateFeedbackController`)."""

    K: np.ndarray = field(kw_only=True)
    K_xi: np.ndarray = field(kw_only=True)
    limit: float | None = field(kw_only=True, default=None)

    @property
    def feedthrough(self) -> bool:
        return True

    def build(self) -> Component:
        from cosim.control.blocks import StateFeedbackController

        states, feedforward = self.inputs[: len(STATES)], self.inputs[len(STATES) :]
        return StateFeedbackController(
            self.K, self.K_xi, state_inputs=states, feedforward_inputs=feedforward, output=self.outputs[0], limit=self.limit, name=self.name
        )


@dataclass(frozen=True, eq=False)
class LimiterBlock(Block):
    """``y = sat(u)`` at ``|y| <= limit``, and with a ``rate`` [rad/s] moving at most ``rate h`` a
    step: the command of a controller of one's own limited to ``controller.fin_limit`` and
    ``fin_rate_limit``. The rate limit is the designed controllers' (the depth law of
    ``depth_law.h`` with the command as its one input), so that both engines give the same bits."""

    limit: float | None = field(kw_only=True)
    rate: float | None = field(kw_only=True, default=None)
    h: float = field(kw_only=True, default=0.0)

    @property
    def feedthrough(self) -> bool:
        return True

    def build(self) -> Component:
        if self.rate is None:
            from cosim.sim.gain import MatrixGain

            return MatrixGain(np.eye(1), inputs=self.inputs, outputs=self.outputs, name=self.name, limit=self.limit)
        from cosim.control.law import DepthLawController

        # u = sat(1 * command), the gain row -K = [1]; no integral, so no depth is read.
        spec = LawSpec(K=np.array([-1.0]), K_ff=np.zeros(0), limit=self.limit, rate=self.rate, h=self.h)
        return DepthLawController(spec, inputs=self.inputs, name=self.name)


@dataclass(frozen=True, eq=False)
class PythonControllerSpec(Block):
    """A controller of one's own (``type: python``): its object made from the factory in the run's
    process (:class:`~cosim.control.plugins.PythonControllerBlock`)."""

    factory: FactoryRef = field(kw_only=True)
    context: ControllerContext = field(kw_only=True)
    limit: float | None = field(kw_only=True, default=None)

    @property
    def feedthrough(self) -> bool:
        return True

    def build(self) -> Component:
        from cosim.control.plugins import PythonControllerBlock, load_controller

        return PythonControllerBlock(
            lambda: load_controller(self.factory, self.context),
            signals=self.outputs[1:],
            with_waves=DISTURBANCES[0] in self.inputs,
            with_reference=REFERENCE in self.inputs,
            limit=self.limit,
            where=self.factory.shown,
            name=self.name,
        )


@dataclass(frozen=True, eq=False)
class ScheduleSpec(Block):
    """The depth command as a source (:class:`~cosim.control.reference.ScheduleBlock`)."""

    schedule: ReferenceSchedule = field(kw_only=True)

    @property
    def feedthrough(self) -> bool:
        return True  # a function of t_k, read at every point

    def build(self) -> Component:
        from cosim.control.reference import ScheduleBlock

        return ScheduleBlock(self.schedule, name=self.name)


@dataclass(frozen=True, eq=False)
class LinearStateSpec(Block):
    """A discrete linear state block ``x[k+1] = M [x; u]`` (the prefilter, the bias observer)."""

    matrix: np.ndarray = field(kw_only=True)

    def build(self) -> Component:
        from cosim.control.blocks import LinearStateBlock

        return LinearStateBlock(self.matrix, inputs=self.inputs, outputs=self.outputs, name=self.name)


@dataclass(frozen=True, eq=False)
class DepthLawSpec(Block):
    """A designed controller whose law tracks, integrates or yields (:class:`~cosim.control.law.DepthLawController`)."""

    law: LawSpec = field(kw_only=True)

    @property
    def feedthrough(self) -> bool:
        return True

    def build(self) -> Component:
        from cosim.control.law import DepthLawController

        return DepthLawController(self.law, inputs=self.inputs, name=self.name)


@dataclass(frozen=True)
class Column:
    """One column of the result: the port it records (``block.port``) and its name."""

    source: str
    name: str


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """The blocks (in the master's Gauss-Seidel order), their connections and the recorded columns
    (in the result's standard order)."""

    blocks: tuple[Block, ...]
    connections: tuple[Connection, ...]
    recorded: tuple[Column, ...]

    @property
    def columns(self) -> list[str]:
        """The names of every recorded signal, in the result's standard order (no ``time``)."""
        return [column.name for column in self.recorded]

    def block(self, name: str) -> Block | None:
        return next((b for b in self.blocks if b.name == name), None)

    def components(self) -> list[Component]:
        """A fresh component per block, in the master's order."""
        return [block.build() for block in self.blocks]

    @property
    def row_layout(self) -> list[str]:
        """A recorded row after ``time``: every output of every block (``block.port``), in order;
        what :class:`~cosim.sim.master.Master` records."""
        return [f"{block.name}.{port}" for block in self.blocks for port in block.outputs]

    def row_positions(self, wanted: Sequence[str]) -> list[int]:
        """Where in a recorded row (``[t, row_layout...]``) each of the ``wanted`` result columns is."""
        at = {port: 1 + i for i, port in enumerate(self.row_layout)}
        by_name = {column.name: at[column.source] for column in self.recorded}
        return [0 if name == "time" else by_name[name] for name in wanted]

    def block_shape(self, *, steps: int, every: int) -> tuple[int, int]:
        """The rows and columns of the master's row block (:meth:`~cosim.sim.master.Master.block_shape`)."""
        return min(BLOCK_ROWS, steps // every + 2), 1 + len(self.row_layout)

    def source_of(self, name: str) -> str | None:
        """The port (``block.port``) that carries the recorded signal ``name``, or None."""
        return next((c.source for c in self.recorded if c.name == name), None)

    def driver_of(self, target: str) -> str | None:
        """The port (``block.port``) connected to the input ``target``, or None."""
        return next((c.source for c in self.connections if c.target == target), None)


def wave_start_values(G: np.ndarray, H: np.ndarray, xi0: np.ndarray, *, blocks: bool = False) -> dict[str, Any]:
    """Start values of the wave FMU for an exosystem of n states (``docs/contract.md``).

    Dense form (WaveExosystem, ``blocks=False``): ``n`` and the leading max(n, 2) block of
    ``G[i,j]``, ``H[c,j]`` and ``xi0[i]``. The FMU's defaults (paper case 1) are non-zero only in
    the first two states, so this overrides every default that matters and leaves the rest zero.

    Block form (WaveBlocks, ``blocks=True``): ``n``, the n / 2 diagonal blocks
    ``G_block[k,i,j] = G[2k-2+i, 2k-2+j]`` and the first n columns of ``H`` and entries of
    ``xi0`` (the first block and two states at least, for the same reason).

    Raises
    ------
    InputError
        For the block form, a G that is not block diagonal in 2x2 blocks.
    """
    n = G.shape[0]
    m = max(n, 2)

    def pad(a: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
        return np.pad(a, [(0, s - d) for s, d in zip(shape, a.shape)])

    G, H, xi0 = pad(G, (m, m)), pad(H, (4, m)), pad(xi0, (m,))
    values: dict[str, Any] = {"n": n}
    if blocks:
        from cosim.control.block_diagonal import diagonal_blocks

        diagonal = diagonal_blocks(G)
        if diagonal is None:
            raise InputError(
                f"disturbance.G: the wave FMU takes G by its 2x2 diagonal blocks (G_block[k,i,j]); expected G zero outside them, found {n} x {n}"
            )
        values.update(
            {f"G_block[{k + 1},{i + 1},{j + 1}]": float(diagonal[k, i, j]) for k in range(m // 2) for i in range(2) for j in range(2)}
        )
    else:
        values.update({f"G[{i + 1},{j + 1}]": float(G[i, j]) for i in range(m) for j in range(m)})
    values.update({f"H[{c + 1},{j + 1}]": float(H[c, j]) for c in range(4) for j in range(m)})
    values.update({f"xi0[{i + 1}]": float(xi0[i]) for i in range(m)})
    return values


def describe_loop(prepared: Prepared) -> ClosedLoop:
    """The closed loop of a prepared scenario: plant, waves, wave map, observer, controller.

    Blocks in the master's Gauss-Seidel order: the observer first (it samples F_k before the waves
    step), the waves before the plant (with Gauss-Seidel the plant sees F at t_k+1), then the
    feedthrough blocks. Columns in the result's standard order: the plant states, the fin (with
    a controller), the wave channels and the exosystem state (with waves), the estimate (when
    the control law reads one).
    """
    from cosim.sim.prepare import FmuController, PythonController

    scenario = prepared.scenario
    mapping = prepared.plant_map
    blocks: list[Block] = []
    connections: list[Connection] = []
    recorded = [Column(f"plant.{m.name}", m.contract) for m in mapping.states]
    # Beyond the contract: the fin the plant applies, and any variable output.signals names.
    state_names = {m.name for m in mapping.states}
    applied = prepared.applied_fin
    plant_extra = [name for name in fmu_signals(scenario.output.signals, "plant") if name not in state_names and name != applied]
    applied_recorded = [Column(f"plant.{applied}", FIN_APPLIED)] if applied is not None else []
    plant_inputs = (mapping.fin.name, *(m.name for m in mapping.disturbances), *mapping.disturbance_matrix)
    plant = FmuBlock(
        "plant",
        plant_inputs,
        (*(m.name for m in mapping.states), *((applied,) if applied is not None else ()), *plant_extra),
        fmu=prepared.plant,
        start_values=scenario.plant.parameters,
        scales=mapping.scales(),
        offsets=mapping.offsets(),
        tolerance=scenario.plant.tolerance,
    )
    exo = prepared.exosystem
    xi = exosystem_states(0 if exo is None else exo.G.shape[0])
    waves_recorded: list[Column] = []
    waves_extra: list[str] = []
    if exo is not None:
        assert prepared.waves is not None and scenario.disturbance is not None
        waves_extra = [name for name in fmu_signals(scenario.output.signals, "waves") if name not in (*DISTURBANCES, *xi)]
        blocks.append(
            FmuBlock(
                "waves",
                (),
                (*DISTURBANCES, *xi, *waves_extra),
                fmu=prepared.waves,
                start_values=wave_start_values(exo.G, exo.H, exo.xi0, blocks=takes_blocks(prepared.waves.description)),
                tolerance=scenario.disturbance.tolerance,
            )
        )
        connections += [Connection(f"waves.{m.contract}", f"plant.{m.name}") for m in mapping.disturbances]
        waves_recorded = [Column(f"waves.{name}", name) for name in (*DISTURBANCES, *xi)]
    blocks.append(plant)
    reference_recorded: list[Column] = []
    reference = scenario.reference
    if reference is not None:
        blocks.append(ScheduleSpec("reference", (), REFERENCE_OUTPUTS, schedule=reference))
        z_ref = "reference"
        if reference.prefilter is not None:
            matrix = prefilter_matrix(reference.prefilter, h=scenario.time.step)
            blocks.append(LinearStateSpec("prefilter", ("z_command",), REFERENCE_OUTPUTS, matrix=matrix))
            connections.append(Connection(f"reference.{REFERENCE}", "prefilter.z_command"))
            z_ref = "prefilter"
        reference_recorded = [Column(f"{z_ref}.{REFERENCE}", REFERENCE)]
    if exo is not None and mapping.disturbance_matrix:
        targets = tuple(mapping.disturbance_matrix)
        blocks.append(GainBlock("wave_map", DISTURBANCES, targets, matrix=np.array(list(mapping.disturbance_matrix.values()))))
        connections += [Connection(f"waves.{d}", f"wave_map.{d}") for d in DISTURBANCES]
        connections += [Connection(f"wave_map.{t}", f"plant.{t}") for t in targets]
    estimates_recorded: list[Column] = []
    controller_recorded: list[Column] = []
    design = prepared.design
    plugin = prepared.plugin

    def reference_to(block: str) -> None:
        # The command as the controllers see it: [z_ref, z_ref'] of the schedule or the prefilter.
        source = reference_recorded[0].source.split(".")[0]
        connections.extend(Connection(f"{source}.{name}", f"{block}.{name}") for name in REFERENCE_OUTPUTS)

    if isinstance(plugin, PythonController):
        inputs = (*STATES, *(DISTURBANCES if exo is not None else ()), *((REFERENCE,) if reference is not None else ()))
        signals = tuple(f"controller.{name}" for name in plugin.signals)
        limit = scenario.controller.fin_limit
        blocks.append(
            PythonControllerSpec("controller", inputs, (FIN, *plugin.signals), factory=plugin.factory, context=plugin.context, limit=limit)
        )
        connections += [Connection(f"plant.{m.name}", f"controller.{m.contract}") for m in mapping.states]
        connections += [Connection(f"waves.{d}", f"controller.{d}") for d in inputs if d in DISTURBANCES]
        if reference is not None:
            connections.append(Connection(reference_recorded[0].source, f"controller.{REFERENCE}"))
        command = f"controller.{FIN}"
        rate = scenario.controller.fin_rate_limit
        if rate is not None and scenario.controller.type == "python":  # the MPC plans with its rate limit itself
            blocks.append(LimiterBlock("limiter", (FIN,), (FIN, f"{FIN}_wanted"), limit=limit, rate=rate, h=scenario.time.step))
            connections.append(Connection(command, f"limiter.{FIN}"))
            command = f"limiter.{FIN}"
        connections.append(Connection(command, f"plant.{mapping.fin.name}"))
        controller_recorded = [Column(command, FIN)]
        controller_recorded += [Column(f"controller.{name}", column) for name, column in zip(plugin.signals, signals)]
    elif isinstance(plugin, FmuController):
        own = plugin.mapping
        blocks.append(
            FmuBlock(
                "controller",
                tuple(m.name for m in own.inputs),
                (own.fin.name,),
                fmu=plugin.fmu,
                start_values=scenario.controller.parameters,
                scales=own.scales(),
            )
        )
        sources = {column.name: column.source for column in recorded + waves_recorded + reference_recorded}
        connections += [Connection(sources[m.contract], f"controller.{m.name}") for m in own.inputs]
        command = f"controller.{own.fin.name}"
        rate = scenario.controller.fin_rate_limit
        if scenario.controller.fin_limit is not None or rate is not None:
            outputs = (FIN,) if rate is None else (FIN, f"{FIN}_wanted")
            blocks.append(LimiterBlock("limiter", (FIN,), outputs, limit=scenario.controller.fin_limit, rate=rate, h=scenario.time.step))
            connections.append(Connection(command, f"limiter.{FIN}"))
            command = f"limiter.{FIN}"
        connections.append(Connection(command, f"plant.{mapping.fin.name}"))
        controller_recorded = [Column(command, FIN)]
    elif design is not None:
        controller = scenario.controller
        feedforward = exosystem_states(design.K_xi.shape[1] if controller.type != "lqr" else 0)
        gain_ff = design.K_xi if feedforward else np.zeros((1, 0))
        law = prepared.law
        if law is None:
            blocks.append(
                StateFeedbackBlock("controller", (*STATES, *feedforward), (FIN,), K=design.K, K_xi=gain_ff, limit=controller.fin_limit)
            )
        else:
            tracking = (*(REFERENCE_OUTPUTS if law.reference is not None else ()), *(BIAS_OUTPUTS[4:] if law.bias is not None else ()))
            blocks.append(DepthLawSpec("controller", (*STATES, *feedforward, *tracking), (FIN, f"{FIN}_wanted"), law=law.spec))
            if law.reference is not None:
                reference_to("controller")
            if law.bias_observer is not None:
                observed = (*STATES, FIN, *(DISTURBANCES if law.bias_observer.with_waves else ()))
                blocks.insert(0, LinearStateSpec("bias", observed, BIAS_OUTPUTS, matrix=law.bias_observer.M))
                connections += [Connection(f"plant.{m.name}", f"bias.{m.contract}") for m in mapping.states]
                connections.append(Connection(f"controller.{FIN}", f"bias.{FIN}"))
                connections += [Connection(f"waves.{d}", f"bias.{d}") for d in observed if d in DISTURBANCES]
                connections += [Connection(f"bias.{d}", f"controller.{d}") for d in BIAS_OUTPUTS[4:]]
        controller_recorded = [Column(f"controller.{FIN}", FIN)]
        connections += [Connection(f"plant.{m.name}", f"controller.{m.contract}") for m in mapping.states]
        connections.append(Connection(f"controller.{FIN}", f"plant.{mapping.fin.name}"))
        if prepared.estimates:
            assert prepared.observer is not None
            hats = estimates(prepared.estimates)
            initial = controller.observer.xi0 if controller.observer is not None else None
            observer = prepared.observer
            blocks.insert(
                0,
                ObserverBlock(
                    "observer",
                    DISTURBANCES,
                    hats,
                    Phi=observer.Phi,
                    L=observer.L,
                    H=observer.H,
                    initial=None if initial is None else np.array(initial),
                ),
            )
            connections += [Connection(f"waves.{d}", f"observer.{d}") for d in DISTURBANCES]
            connections += [Connection(f"observer.{h}", f"controller.{x}") for h, x in zip(hats, feedforward)]
            estimates_recorded = [Column(f"observer.{h}", h) for h in hats]
        elif feedforward:  # ideal feedforward: the true exosystem state
            connections += [Connection(f"waves.{x}", f"controller.{x}") for x in xi]
    extra_recorded = [Column(f"plant.{name}", f"plant.{name}") for name in plant_extra]
    extra_recorded += [Column(f"waves.{name}", f"waves.{name}") for name in waves_extra]
    columns = recorded + controller_recorded + applied_recorded + reference_recorded + waves_recorded + estimates_recorded + extra_recorded
    return ClosedLoop(tuple(blocks), tuple(connections), tuple(columns))


def fmu_signals(signals: Sequence[str] | None, block: str) -> list[str]:
    """The FMU variables ``output.signals`` names as ``<block>.<variable>`` (``plant`` or ``waves``)."""
    prefix = f"{block}."
    return [name[len(prefix) :] for name in signals or () if name.startswith(prefix)]
